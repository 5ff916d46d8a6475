"""experiments/paired_weights.py and real_buildings.py --table over runs of several seeds."""

import json
import sys

import numpy as np
import pytest

from nbvplan.evaluation import EvaluateConfig, evaluate

from .conftest import SMALL, benchmark_module, box_mesh, rock


def _run(root, name, policies, seeds):
    """An evaluate run of two small meshes written as ``root/name/evaluate.json``."""
    meshes = root / "m"
    if not meshes.exists():
        meshes.mkdir()
        rock(0).to_trimesh().export(str(meshes / "rock0.ply"))
        box_mesh((0, 0, 0), (2, 1, 1)).to_trimesh().export(str(meshes / "box.ply"))
    doc = evaluate([meshes], EvaluateConfig(policies=policies, seeds=seeds, max_views=4, scene=SMALL), workers=1)
    out = root / name
    out.mkdir()
    (out / "evaluate.json").write_text(json.dumps(doc))
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("pt")
    return {
        "s0": _run(root, "s0", ("vin", "coverage", "uniform", "random", "oracle"), (0,)),
        "s1": _run(root, "s1", ("vin", "coverage", "uniform", "random", "oracle"), (1,)),
        "both": _run(root, "both", ("vin", "coverage", "uniform", "random", "oracle"), (0, 1)),
        "random": _run(root, "random", ("random",), (0, 1)),
    }


def test_pooled_runs_give_the_table_of_one_run_of_both_seeds(runs):
    """Plans are the same whichever run made them, so two one-seed runs pooled give the two-seed
    run's table, and each seed's table is its own run's."""
    mod = benchmark_module("real_buildings")
    steps = (3, 4)
    both = mod.table([runs["both"]], steps=steps)
    assert mod.table([runs["s0"], runs["s1"]], steps=steps) == both
    assert "2 meshes, seeds [0, 1], 4 plans per policy" in both
    assert mod.table([runs["both"]], steps=steps, seed=1) == mod.table([runs["s1"]], steps=steps)
    with pytest.raises(SystemExit, match="the same plan"):
        mod.table([runs["both"], runs["s0"]], steps=steps)


def test_paired_comparison_of_a_run_with_itself_and_with_another_policy(runs, capsys, monkeypatch):
    """A run against itself differs by exactly 0 on every plan; VIN against random is paired plan by
    plan and its differences are the per-plan differences of the two policies."""
    mod = benchmark_module("paired_weights")
    a = mod.plans(runs["both"], "vin")
    assert len(a) == 4 and all(k[2] is None for k in a)
    monkeypatch.setattr(sys, "argv", ["paired_weights.py", str(runs["both"]), str(runs["both"]), "--views", "3,4"])
    mod.main()
    out = capsys.readouterr().out
    assert out.count("+0.00 [+0.00, +0.00] | 0 / 0 | no difference shown") == 2
    b = mod.plans(runs["random"], "random")
    keys = sorted(a, key=str)
    x = np.array([a[k][2] for k in keys])
    y = np.array([b[k][2] for k in keys])
    mean, lo, hi = mod.compare(x, y)
    assert mean == pytest.approx(float((y - x).mean()))
    assert min(y - x) - 1e-12 <= lo <= mean <= hi <= max(y - x) + 1e-12


def test_paired_comparison_refuses_runs_of_other_plans(runs, monkeypatch):
    mod = benchmark_module("paired_weights")
    monkeypatch.setattr(sys, "argv", ["paired_weights.py", str(runs["s0"]), str(runs["both"])])
    with pytest.raises(SystemExit, match="in common"):
        mod.main()


def test_paired_comparison_tells_the_budget_modes_apart(runs, capsys, monkeypatch):
    """In a sweep of leg and tour budgets each (mesh, seed, budget, mode) is its own plan, and the
    table has a row per budget and mode, each pairing that mode's plans only."""
    root = runs["both"].parent
    doc = evaluate([root / "m"], EvaluateConfig(policies=("coverage",), seeds=(0,), time_budgets=(4.0,), budget_modes=("leg", "tour"), scene=SMALL), workers=1)
    out = root / "sweep"
    out.mkdir()
    (out / "evaluate.json").write_text(json.dumps(doc))
    mod = benchmark_module("paired_weights")
    p = mod.plans(out, "coverage")
    assert len(p) == 4 and {k[2][3] for k in p} == {"leg", "tour"}
    monkeypatch.setattr(sys, "argv", ["paired_weights.py", str(out), str(out), "--policy", "coverage"])
    mod.main()
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| 4 (")]
    assert [r.split(" | ")[0:2] for r in rows] == [["| 4 (leg)", "2"], ["| 4 (tour)", "2"]]
