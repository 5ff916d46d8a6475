"""experiments/decision_quality.py: shares of the best oracle RRI, on the driving policy's own plan."""

import numpy as np

from nbvplan.policy import plan
from nbvplan.scoring.coverage import CoverageScorer

from .conftest import benchmark_module


def test_shares_follow_the_driving_policys_plan(block_scene):
    scene, seed = block_scene, 2
    mod = benchmark_module("decision_quality")
    ds = mod.decisions(scene, "coverage", 6, seed)
    assert [d["stage"] for d in ds] == [2, 3, 4, 5]
    steps = plan(scene, CoverageScorer(), 6, seed).steps
    for d, before, after in zip(ds, steps[1:], steps[2:]):
        gain = (before.metrics.chamfer - after.metrics.chamfer) / before.metrics.chamfer  # RRI of coverage's pick
        assert np.isclose(d["share"]["coverage"] * d["best_rri"], max(gain, 0.0), rtol=1e-9, atol=1e-12)
        assert d["share"]["oracle"] == 1.0 and 0.0 <= d["share"]["vin"] <= 1.0 and 0.0 <= d["random"] <= 1.0


def test_table_means_per_stage_and_group():
    mod = benchmark_module("decision_quality")
    d = lambda st, v, c: {"stage": st, "best_rri": 0.5, "share": {"vin": v, "coverage": c}, "random": 0.1}  # noqa: E731
    rows = [{"category": "a", "decisions": [d(2, 1.0, 0.5), d(3, 0.4, 0.2)]}, {"category": "b", "decisions": [d(2, 0.0, 0.5)]}]
    t = mod.table(rows, "vin")
    assert t["overall"][2] == {"vin": 0.5, "coverage": 0.5, "random": 0.1, "n": 2} and t["a"][3]["vin"] == 0.4 and t["b"][2]["n"] == 1
    assert mod.share(np.array([-np.inf, 0.2, -0.1, 0.4]), 2) == 0.0 and mod.share(np.array([-0.3, -0.1]), 0) == 1.0
