"""Plans stay the same bit for bit: poses.json of every policy on the example and a generated house.

``tests/data/poses_sha256.json`` holds the SHA-256 of each ``poses.json``; a change to the code
that moves one view, one score or one leg changes a digest. Regenerate it only when a plan is
meant to change, and say so in the commit.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from nbvplan.cli import app
from nbvplan.scoring import SCORERS

DATA = Path(__file__).parent / "data" / "poses_sha256.json"
EXAMPLE = Path(__file__).parent.parent / "examples" / "house.obj"
SMALL = ["--max-views", "5", "--candidates", "36", "--width", "96", "--height", "96", "--seed", "1", "--quiet", "--no-html", "--order", "greedy"]


@pytest.fixture(scope="module")
def generated_house(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("houses")
    res = CliRunner().invoke(app, ["generate", "houses", "--count", "1", "--seed", "7", "--out", str(out / "h")])
    assert res.exit_code == 0, res.output
    return out / "h" / "house_0007.obj"


def test_every_policy_has_a_recorded_plan():
    recorded = json.loads(DATA.read_text())
    assert {key.split("/")[1] for key in recorded} == set(SCORERS)


@pytest.mark.parametrize("policy", sorted({key.split("/")[1] for key in json.loads(DATA.read_text())}))
@pytest.mark.parametrize("which", ["example", "generated"])
def test_poses_json_is_unchanged_bit_for_bit(policy, which, generated_house, tmp_path):
    mesh = EXAMPLE if which == "example" else generated_house
    out = tmp_path / "plan"
    res = CliRunner().invoke(app, ["plan", str(mesh), "--policy", policy, "--out", str(out), *SMALL])
    assert res.exit_code == 0, res.output
    digest = hashlib.sha256((out / "poses.json").read_bytes()).hexdigest()
    assert digest == json.loads(DATA.read_text())[f"{mesh.stem}/{policy}"]
