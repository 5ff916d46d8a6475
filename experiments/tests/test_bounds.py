"""experiments/chamfer_bounds.py: its best 4-view plan is the best of every pair, checked by brute force;
its lookahead oracle over every candidate finds that plan."""

import itertools

import numpy as np

from nbvplan.metrics import cloud_metrics
from nbvplan.policy import PlanState, base_views, plan
from nbvplan.scoring.oracle import OracleScorer

from .conftest import benchmark_module


def test_bounds_match_brute_force_and_the_oracle_plan(block_scene):
    scene, seed = block_scene, 3
    b = benchmark_module("chamfer_bounds").scene_bounds(scene, seed)
    base = base_views(scene, seed)
    rest = [i for i in range(len(scene.candidates)) if i not in base]
    pairs = [PlanState.start(scene, (*base, i, j)).tracker.metrics().chamfer for i, j in itertools.combinations(rest, 2)]
    assert np.isclose(b["best4"], min(pairs), rtol=1e-9, atol=0)
    oracle4 = plan(scene, OracleScorer(), 4, seed).steps[-1].metrics.chamfer
    assert np.isclose(b["greedy4"], oracle4, rtol=1e-9, atol=0) and b["best4"] <= b["greedy4"] + 1e-12
    everything = PlanState.start(scene, range(len(scene.candidates)))
    m = cloud_metrics(everything.recon.points, scene.gt, scene.tau)
    assert np.isclose(b["all"], m.chamfer) and np.isclose(b["all_accuracy"], m.accuracy) and np.isclose(b["all_completeness"], m.completeness)


def test_lookahead_over_every_candidate_finds_the_best_4_view_plan(block_scene):
    scene, seed = block_scene, 3
    mod = benchmark_module("chamfer_bounds")
    b = mod.scene_bounds(scene, seed)
    full = mod.lookahead_curves(scene, seed, 4, len(scene.candidates))
    assert np.isclose(full["lookahead"][-1], b["best4"], rtol=1e-9, atol=0)
    greedy = [s.metrics.chamfer for s in plan(scene, OracleScorer(), 6, seed).steps[2:]]
    top2 = mod.lookahead_curves(scene, seed, 6, 2)
    assert np.allclose(top2["greedy"], greedy, rtol=1e-9, atol=0) and len(top2["lookahead"]) == 4
    # K = 1 is the greedy oracle itself
    assert np.allclose(mod.lookahead_curves(scene, seed, 6, 1)["lookahead"], greedy, rtol=1e-9, atol=0)
