"""Plans stay the same: poses.json of every policy on the example and a generated house.

``tests/data/poses_sha256.json`` holds the SHA-256 of each ``poses.json`` in a canonical form
(:func:`plan_digest`: every float to 9 significant digits, a view's score to 6, 0 below 1e-9); a change to the code that moves one
view, one score or one leg by more than that changes a digest. The rounding keeps the digests the
same on other CPUs and library builds, whose vector units and ray-casting kernels may differ in a
float's last bits; that a plan is the same bit for bit on one machine is tested in
``test_policy.py`` and ``test_cli.py``. Regenerate the digests (``python
tests/test_plans_unchanged.py``) only when a plan is meant to change, and say so in the commit.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from nbvplan.cli import app
from nbvplan.scoring import SCORERS

DATA = Path(__file__).parent / "data" / "poses_sha256.json"
EXAMPLE = Path(__file__).parent.parent / "examples" / "house.obj"
SMALL = ["--max-views", "5", "--candidates", "36", "--width", "96", "--height", "96", "--seed", "1", "--quiet", "--no-html", "--order", "greedy"]


def _rounded(value, digits: int = 9):
    if isinstance(value, float):  # 0 within 1e-9 (a rotation's 6e-17 on one CPU, -1e-17 on another)
        return 0.0 if abs(value) < 1e-9 else float(f"{value:.{digits}g}")
    if isinstance(value, list):
        return [_rounded(v, digits) for v in value]
    if isinstance(value, dict):
        return {k: _rounded(v, SCORE_DIGITS if k == "score" else digits) for k, v in value.items()}
    return value


SCORE_DIGITS = 6
"""A view's score to 6 significant digits: VIN's comes from a float32 network, whose last bits
depend on the CPU's vector units (VIN's digests recorded to 9 digits on a CPU with AVX-512 did
not match on one without it, while the plans' Chamfer distances on four paired evaluation sets
did, to the digit); a float32 carries about 7."""


def plan_digest(poses_json: Path) -> str:
    """SHA-256 of ``poses_json`` with every float rounded to 9 significant digits (0 where it is
    below 1e-9 in size) and the keys sorted."""
    canonical = json.dumps(_rounded(json.loads(poses_json.read_text())), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def _plan(mesh: Path, policy: str, out: Path) -> Path:
    res = CliRunner().invoke(app, ["plan", str(mesh), "--policy", policy, "--out", str(out), *SMALL])
    assert res.exit_code == 0, res.output
    return out / "poses.json"


def _generate_house(folder: Path) -> Path:
    """The generated house the digests are recorded on (seed 7), written into ``folder``."""
    res = CliRunner().invoke(app, ["generate", "houses", "--count", "1", "--seed", "7", "--out", str(folder)])
    assert res.exit_code == 0, res.output
    return folder / "house_0007.obj"


@pytest.fixture(scope="module")
def generated_house(tmp_path_factory) -> Path:
    return _generate_house(tmp_path_factory.mktemp("houses") / "h")


def test_every_policy_has_a_recorded_plan():
    recorded = json.loads(DATA.read_text())
    assert {key.split("/")[1] for key in recorded} == set(SCORERS)


@pytest.mark.parametrize("policy", sorted({key.split("/")[1] for key in json.loads(DATA.read_text())}))
@pytest.mark.parametrize("which", ["example", "generated"])
def test_poses_json_is_unchanged(policy, which, generated_house, tmp_path):
    mesh = EXAMPLE if which == "example" else generated_house
    digest = plan_digest(_plan(mesh, policy, tmp_path / "plan"))
    assert digest == json.loads(DATA.read_text())[f"{mesh.stem}/{policy}"]


def test_the_digest_ignores_the_last_bits_and_not_a_change(tmp_path):
    plan = {"views": [{"score": 0.1 + 0.2, "position": [1.0, 2.0]}]}
    a, b, c = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"
    a.write_text(json.dumps(plan))
    plan["views"][0]["score"] = 0.3  # 0.30000000000000004 before: the last bit
    b.write_text(json.dumps(plan, indent=2))
    plan["views"][0]["position"][1] = 2.0001
    c.write_text(json.dumps(plan))
    assert plan_digest(a) == plan_digest(b) != plan_digest(c)


if __name__ == "__main__":  # re-record every digest: python tests/test_plans_unchanged.py
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        house = _generate_house(Path(tmp) / "h")
        digests = {f"{m.stem}/{p}": plan_digest(_plan(m, p, Path(tmp) / f"{m.stem}_{p}")) for m in (EXAMPLE, house) for p in sorted(SCORERS)}
    DATA.write_text(json.dumps(dict(sorted(digests.items())), indent=1) + "\n")
    print(f"{len(digests)} digests -> {DATA}", file=sys.stderr)
