"""A new policy is one scorer class and one line in ``SCORERS``: plans and evaluations take it as they are."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from nbvplan.cli import app
from nbvplan.mesh import MeshOptions
from nbvplan.pipeline import PlanConfig, run_plan
from nbvplan.scoring import SCORERS, Scorer, make_scorer

from .conftest import SMALL, fenced_block


class NearestScorer(Scorer):
    """A throw-away policy: the unvisited candidate nearest to the camera."""

    name = "nearest"

    def score(self, state) -> np.ndarray:
        return -np.linalg.norm(state.scene.candidates.positions - state.position, axis=1)


@pytest.fixture
def registered(monkeypatch):
    monkeypatch.setitem(SCORERS, "nearest", NearestScorer)
    return "nearest"


def test_a_registered_scorer_plans_and_is_evaluated(registered, tmp_path):
    assert isinstance(make_scorer(registered), NearestScorer)
    outcome = run_plan(fenced_block(), PlanConfig(policy=registered, max_views=5, scene=SMALL, mesh=MeshOptions()))
    steps = outcome.result.steps
    assert outcome.result.policy == registered and len(steps) == 5
    legs = [s.leg["length_m"] for s in steps[2:]]
    pos = outcome.scene.candidates.positions
    for k, s in enumerate(steps[2:], start=2):  # each step went to the nearest candidate not yet captured
        seen = {t.candidate for t in steps[:k]}
        d = np.linalg.norm(pos - pos[steps[k - 1].candidate], axis=1)
        d[list(seen)] = np.inf
        assert s.candidate == int(np.argmin(d)) and legs[k - 2] == pytest.approx(d.min())
    mesh = tmp_path / "block.ply"
    _write_ply(fenced_block(), mesh)
    out = tmp_path / "ev"
    small = ["--width", "96", "--height", "96", "--candidates", "24"]
    r = CliRunner().invoke(app, ["evaluate", str(mesh), "--policies", f"coverage,{registered}", "--max-views", "4", "--out", str(out), "--no-html", "-q", *small])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "evaluate.json").read_text())
    assert list(doc["summary"]) == ["coverage", registered] and doc["settings"]["policies"] == ["coverage", registered]


def test_the_policy_list_is_read_from_scorers(registered):
    from nbvplan.evaluation import EvaluateConfig, parse_policies
    from nbvplan.scoring import policy_names

    assert parse_policies(f"vin,{registered}") == ("vin", registered)
    assert registered in policy_names(ground_truth=False) and "oracle" not in policy_names(ground_truth=False)
    assert EvaluateConfig().policies == ("vin", "coverage", "volumetric", "random", "uniform", "oracle")  # the shipped list


def _write_ply(mesh, path) -> None:
    import trimesh

    trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(path)
