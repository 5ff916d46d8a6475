import numpy as np
import pytest

from nbvplan.errors import InputError
from nbvplan.outputs import write_plan
from nbvplan.pipeline import PlanConfig, run_plan
from nbvplan.policy import base_views, plan
from nbvplan.scoring import SCORERS, make_scorer

from .conftest import SMALL, fenced_block


@pytest.mark.parametrize("policy", tuple(SCORERS))
def test_plan_respects_max_views_and_never_revisits(house_scene, policy):
    result = plan(house_scene, make_scorer(policy), 7, seed=2)
    cands = [s.candidate for s in result.steps]
    assert len(cands) == 7 and len(set(cands)) == 7
    assert [s.step for s in result.steps] == list(range(1, 8))
    assert result.stop_reason == "max views reached"
    cov = [s.metrics.coverage for s in result.steps]
    assert all(b >= a for a, b in zip(cov, cov[1:]))
    travel = [s.travel for s in result.steps]
    assert travel[0] == 0 and all(b >= a for a, b in zip(travel, travel[1:]))


def test_base_views_are_a_random_view_and_its_nearest_neighbour(house_scene):
    pos = house_scene.candidates.positions
    firsts = set()
    for seed in range(6):
        a, b = base_views(house_scene, seed)
        d = np.linalg.norm(pos - pos[a], axis=1)
        d[a] = np.inf
        assert b == int(np.argmin(d))
        firsts.add(a)
    assert len(firsts) > 1


def test_oracle_picks_the_best_true_improvement(house_scene):
    result = plan(house_scene, make_scorer("oracle"), 4, seed=0)
    for prev, step in zip(result.steps[1:], result.steps[2:]):
        assert step.metrics.chamfer < prev.metrics.chamfer
        assert step.score == pytest.approx((prev.metrics.chamfer - step.metrics.chamfer) / prev.metrics.chamfer)


def test_max_views_out_of_range(house_scene):
    for bad in (1, len(house_scene.candidates) + 1):
        with pytest.raises(InputError, match="--max-views"):
            plan(house_scene, make_scorer("random"), bad)


def test_same_seed_gives_identical_poses_json(tmp_path):
    mesh = fenced_block()
    cfg = PlanConfig(policy="coverage", max_views=5, seed=4, scene=SMALL)
    a = write_plan(run_plan(mesh, cfg), tmp_path / "a")
    b = write_plan(run_plan(mesh, cfg), tmp_path / "b")
    assert (a / "poses.json").read_bytes() == (b / "poses.json").read_bytes()
    c = write_plan(run_plan(mesh, PlanConfig(policy="coverage", max_views=5, seed=5, scene=SMALL)), tmp_path / "c")
    assert (a / "poses.json").read_bytes() != (c / "poses.json").read_bytes()
