"""experiments/vin_target.py: the per-seed figures are the evaluation's own summaries of each seed's runs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nbvplan.evaluation import EvaluateConfig, evaluate

from .conftest import SMALL, benchmark_module, box_mesh, rock

SCRIPT = Path(__file__).resolve().parents[1] / "vin_target.py"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("vt")
    (root / "m" / "rocks").mkdir(parents=True)
    (root / "m" / "blocks").mkdir()
    rock(0).to_trimesh().export(str(root / "m" / "rocks" / "rock0.ply"))
    box_mesh((0, 0, 0), (2, 1, 1)).to_trimesh().export(str(root / "m" / "blocks" / "box.ply"))
    cfg = EvaluateConfig(policies=("vin", "coverage", "random"), seeds=(0, 1), max_views=20, scene=SMALL)
    doc = evaluate([root / "m"], cfg, workers=1)
    out = root / "run"
    out.mkdir()
    (out / "evaluate.json").write_text(json.dumps(doc))
    return out


def test_seed_means_average_to_the_overall_mean(run_dir):
    doc = json.loads((run_dir / "evaluate.json").read_text())
    mod = benchmark_module("vin_target")
    seeds = [mod.per_seed(doc, s) for s in (0, 1)]
    for group in ("overall", *doc["by_category"]):
        whole = doc["summary"] if group == "overall" else doc["by_category"][group]
        for p in ("vin", "coverage", "random"):
            mean = np.mean([np.asarray(s[group][p]["chamfer_cm"]) for s in seeds], axis=0)
            assert np.allclose(mean, whole[p]["chamfer_cm"], rtol=1e-12, atol=0)
            assert all(s[group][p]["runs"] * 2 == whole[p]["runs"] for s in seeds)


def test_script_prints_a_row_per_seed_and_group(run_dir):
    r = subprocess.run([sys.executable, str(SCRIPT), str(run_dir)], capture_output=True, text=True, check=True)
    rows = [line for line in r.stdout.splitlines() if line.startswith(("| overall |", "| blocks |", "| rocks |"))]
    assert len(rows) == 6 and "for each seed alone" in r.stdout
    assert "Target:" in r.stdout


def test_bounds_are_set_against_their_own_seed(run_dir, capsys):
    doc = json.loads((run_dir / "evaluate.json").read_text())
    mod = benchmark_module("vin_target")
    bounds = {"seed": 1, "lookahead": 2, "summary": {"overall": {"meshes": 2, "greedy_cm": [1.0, 2.0], "lookahead_cm": [0.5, 1.5]}}}
    mod.print_bounds(doc, bounds, Path("b.json"))
    out = capsys.readouterr().out
    cov = mod.per_seed(doc, 1)["overall"]
    assert "seed 1 alone" in out and f"3: {1.0 / mod.at(cov, 'coverage', 3):.2f} / {0.5 / mod.at(cov, 'coverage', 3):.2f}" in out
    with pytest.raises(SystemExit, match="seed 5"):
        mod.print_bounds(doc, bounds | {"seed": 5}, Path("b.json"))


def test_vin_from_another_run_replaces_only_vins_plans(run_dir):
    doc = json.loads((run_dir / "evaluate.json").read_text())
    mod = benchmark_module("vin_target")
    same = mod.with_vin_from(doc, doc, Path("self"))
    for group in ("overall", *doc["by_category"]):
        a = doc["summary"] if group == "overall" else doc["by_category"][group]
        b = same["summary"] if group == "overall" else same["by_category"][group]
        for p in ("vin", "coverage", "random"):
            assert np.array_equal(np.asarray(a[p]["chamfer_cm"]), np.asarray(b[p]["chamfer_cm"]))
    # VIN plans to 6 views that are 10 % worse: VIN's means follow, the others' stay, views stop at 6.
    short = doc | {"settings": doc["settings"] | {"max_views": 6}, "runs": [
        r | {"steps": [s | {"chamfer_cm": s["chamfer_cm"] * 1.1} for s in r["steps"][:6]]} for r in doc["runs"] if r["policy"] == "vin"]}
    mixed = mod.with_vin_from(doc, short, Path("short"))
    s = mixed["summary"]
    assert s["vin"]["views"] == [2, 3, 4, 5, 6]
    assert np.allclose(s["vin"]["chamfer_cm"], 1.1 * np.asarray(doc["summary"]["vin"]["chamfer_cm"][:5]), rtol=1e-12)
    assert np.array_equal(s["coverage"]["chamfer_cm"], np.asarray(doc["summary"]["coverage"]["chamfer_cm"][:5]))
    one_seed = short | {"runs": [r for r in short["runs"] if r["seed"] == 0]}
    with pytest.raises(SystemExit, match="other meshes or seeds"):
        mod.with_vin_from(doc, one_seed, Path("one"))


def test_category_parts_of_the_gap_add_up_to_the_overall_one(run_dir, capsys):
    doc = json.loads((run_dir / "evaluate.json").read_text())
    mod = benchmark_module("vin_target")
    mod.print_gap({"overall": doc["summary"], **doc["by_category"]})
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("- ")]
    assert [line.split(" views")[0] for line in lines] == ["- 4", "- 5", "- 6"]
    for line, v in zip(lines, (4, 5, 6)):
        parts = dict(p.rsplit(" ", 1) for p in line.split(": ", 1)[1].split(", "))
        s = doc["summary"]
        assert float(parts["overall"]) == pytest.approx(mod.at(s, "vin", v) - 0.8 * mod.at(s, "coverage", v), abs=1e-3)
        assert float(parts["overall"]) == pytest.approx(sum(float(parts[c]) for c in doc["by_category"]), abs=2e-3)


def test_a_run_without_random_plans_gives_the_near_targets_only(run_dir, tmp_path):
    doc = json.loads((run_dir / "evaluate.json").read_text())
    keep = ("vin", "coverage")
    slim = doc | {
        "runs": [r for r in doc["runs"] if r["policy"] in keep],
        "summary": {p: doc["summary"][p] for p in keep},
        "by_category": {c: {p: s[p] for p in keep} for c, s in doc["by_category"].items()},
    }
    (tmp_path / "evaluate.json").write_text(json.dumps(slim))
    r = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True, text=True, check=True)
    assert "- 6 views, overall: vin / coverage" in r.stdout and "best(coverage, random)" not in r.stdout
    assert "- 10 and 20 views: the run has no random plans" in r.stdout
    assert "- 10 views, overall: vin / best(coverage, random)" in subprocess.run(
        [sys.executable, str(SCRIPT), str(run_dir)], capture_output=True, text=True, check=True).stdout


def _bounds_doc(run_dir, seed: int) -> dict:
    """chamfer_bounds.py's JSON for the fixture's meshes and scene, one seed."""
    from nbvplan.mesh import load_mesh
    from nbvplan.scene import Scene

    mod = benchmark_module("chamfer_bounds")
    rows = []
    for path in sorted((run_dir.parent / "m").glob("*/*.ply")):
        b = mod.scene_bounds(Scene(load_mesh(path), SMALL), seed)
        rows.append({"mesh": str(path), "category": path.parent.name, **{f"{k}_cm": 100 * v for k, v in b.items()}})
    return {"seed": seed, "lookahead": 0, "views": 6, "summary": mod.summarize(rows), "meshes": rows}


def test_bounds_over_all_seeds_hold_for_every_policy(run_dir, tmp_path):
    doc = json.loads((run_dir / "evaluate.json").read_text())
    mod = benchmark_module("vin_target")
    docs = [_bounds_doc(run_dir, s) for s in (0, 1)]
    got = mod.bounds_over_seeds(doc, docs)
    assert set(got) == {"overall", "rocks", "blocks"}
    for name, g in got.items():
        s = doc["summary"] if name == "overall" else doc["by_category"][name]
        # the mean of the best 4-view plans is a floor for every policy's 4-view mean over the seeds
        for p in ("vin", "coverage", "random"):
            assert g["best4"] <= mod.at(s, p, 4) + 1e-9
        assert g["need"][5] == pytest.approx(0.8 * mod.at(s, "coverage", 5), rel=1e-12)
        assert g["best4"] <= g["greedy4"] + 1e-9
    with pytest.raises(SystemExit, match="seeds"):
        mod.bounds_over_seeds(doc, docs[:1])
    one_mesh = docs[0] | {"summary": docs[0]["summary"] | {"rocks": docs[0]["summary"]["rocks"] | {"meshes": 2}}}
    with pytest.raises(SystemExit, match="other meshes"):
        mod.bounds_over_seeds(doc, [one_mesh, docs[1]])
    paths = []
    for d in docs:
        paths += ["--bounds", str(tmp_path / f"b{d['seed']}.json")]
        (tmp_path / f"b{d['seed']}.json").write_text(json.dumps(d))
    r = subprocess.run([sys.executable, str(SCRIPT), str(run_dir), *paths], capture_output=True, text=True, check=True)
    assert "on the means over seeds 0, 1" in r.stdout and r.stdout.count("| rocks |") >= 2


def _ratio_doc(ratios: dict[str, tuple[str, float, float]], seeds=(0, 1)) -> dict:
    """A run of VIN and coverage to 6 views: mesh -> (category, VIN / coverage, coverage's scale);
    coverage's distance after v views is scale * (10 - v) (+ the seed), VIN's that times the ratio."""
    runs = []
    for mesh, (cat, ratio, scale) in ratios.items():
        for sd in seeds:
            cov = [scale * (10 - v) + sd for v in range(1, 7)]
            for policy, series in (("coverage", cov), ("vin", [ratio * c for c in cov])):
                runs.append({"policy": policy, "mesh": mesh, "seed": sd, "category": cat,
                             "steps": [{"step": k, "chamfer_cm": x} for k, x in enumerate(series, 1)]})
    return {"runs": runs}


def test_bootstrap_interval_holds_the_run_ratio_within_the_meshes_range():
    mod = benchmark_module("vin_target")
    doc = _ratio_doc({"a0": ("a", 0.6, 1.0), "a1": ("a", 0.9, 3.0), "a2": ("a", 0.75, 0.5), "a3": ("a", 1.1, 2.0),
                      "b0": ("b", 0.7, 1.0), "b1": ("b", 0.85, 4.0)})
    got = mod.bootstrap_ratios(doc, 2000, seed=3)
    assert set(got) == {"overall", "a", "b"}
    for name, g in got.items():
        keep = [r for r in doc["runs"] if name == "overall" or r["category"] == name]
        mean = lambda p: np.mean([[s["chamfer_cm"] for s in r["steps"]][3:6] for r in keep if r["policy"] == p], axis=0)  # noqa: E731
        assert np.allclose(g["ratio"], mean("vin") / mean("coverage"), rtol=1e-12)
        lo, hi = (0.6, 1.1) if name in ("overall", "a") else (0.7, 0.85)
        assert np.all(lo - 1e-12 <= g["low"]) and np.all(g["low"] <= g["ratio"]) and np.all(g["ratio"] <= g["high"])
        assert np.all(g["high"] <= hi + 1e-12) and np.all(g["low"] < g["high"])
        assert np.all((0 < g["met"]) & (g["met"] < 1))
    again = mod.bootstrap_ratios(doc, 2000, seed=3)
    assert all(np.array_equal(got[k]["low"], again[k]["low"]) for k in got)
    assert not np.array_equal(mod.bootstrap_ratios(doc, 2000, seed=4)["overall"]["met"], got["overall"]["met"])
    same = mod.bootstrap_ratios(doc, 100, policy="coverage")["overall"]  # coverage over itself
    assert np.allclose(same["low"], 1.0) and np.allclose(same["high"], 1.0) and np.all(same["met"] == 0)


def test_bootstrap_keeps_each_categorys_share_of_the_overall_mean():
    mod = benchmark_module("vin_target")
    # one ratio per category, every mesh the same scale: any draw within the categories has the
    # run's overall ratio, so the interval is a point; a draw over all meshes at once would not be
    doc = _ratio_doc({f"a{i}": ("a", 0.5, 1.0) for i in range(4)} | {f"b{i}": ("b", 1.0, 1.0) for i in range(3)})
    got = mod.bootstrap_ratios(doc, 500)
    for g in got.values():
        assert np.allclose(g["low"], g["ratio"], rtol=1e-12) and np.allclose(g["high"], g["ratio"], rtol=1e-12)
    assert np.allclose(got["a"]["met"], 1.0) and np.allclose(got["b"]["met"], 0.0)


def test_script_prints_the_bootstrap_table(run_dir):
    r = subprocess.run([sys.executable, str(SCRIPT), str(run_dir), "--bootstrap", "200"], capture_output=True, text=True, check=True)
    assert "Over coverage with a 95 % interval over the draw of meshes (200 resamples, seed 0" in r.stdout
    rows = [line for line in r.stdout.splitlines() if line.startswith(("| overall (2) | vin |", "| rocks (1) | vin |", "| blocks (1) | vin |"))]
    assert len(rows) == 3 and all(line.count(" to ") == 3 for line in rows)


def _half(doc: dict, mod, category: str) -> dict:
    """``doc`` cut down to the meshes of one category, as an evaluate run of those meshes alone."""
    runs = [r for r in doc["runs"] if r["category"] == category]
    summary = mod.summaries(runs, tuple(doc["summary"]), (), doc["settings"]["max_views"])["overall"]
    return doc | {"runs": runs, "meshes": 1, "summary": summary, "by_category": {}}


def test_merging_two_runs_of_other_meshes_gives_the_run_of_all(run_dir, tmp_path):
    doc = json.loads((run_dir / "evaluate.json").read_text())
    mod = benchmark_module("vin_target")
    rocks, blocks = _half(doc, mod, "rocks"), _half(doc, mod, "blocks")
    both = mod.merged(rocks, blocks, Path("b"))
    assert both["meshes"] == 2 and sorted(both["by_category"]) == ["blocks", "rocks"]
    for p in ("vin", "coverage", "random"):
        assert np.allclose(both["summary"][p]["chamfer_cm"], doc["summary"][p]["chamfer_cm"], rtol=1e-12, atol=0)
        for c in ("blocks", "rocks"):
            assert np.allclose(both["by_category"][c][p]["chamfer_cm"], doc["by_category"][c][p]["chamfer_cm"], rtol=1e-12, atol=0)
    # only the policies and views both runs have
    slim = blocks | {"runs": [r for r in blocks["runs"] if r["policy"] != "random"],
                     "summary": {p: s for p, s in blocks["summary"].items() if p != "random"},
                     "settings": blocks["settings"] | {"max_views": 6}}
    part = mod.merged(rocks, slim, Path("b"))
    assert list(part["summary"]) == ["vin", "coverage"] and part["summary"]["vin"]["views"][-1] == 6
    with pytest.raises(SystemExit, match="of the run's meshes"):
        mod.merged(rocks, rocks, Path("b"))
    with pytest.raises(SystemExit, match="seeds"):
        mod.merged(rocks, blocks | {"runs": [r for r in blocks["runs"] if r["seed"] == 0]}, Path("b"))
    for name, d in (("r", rocks), ("b", blocks)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "evaluate.json").write_text(json.dumps(d, default=lambda a: a.tolist()))
    r = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "r"), "--merge", str(tmp_path / "b")], capture_output=True, text=True, check=True)
    assert "(with the plans of" in r.stdout and "2 meshes" in r.stdout and "| blocks (1) |" in r.stdout


def test_categories_renamed_alike_count_as_one(run_dir, tmp_path):
    doc = json.loads((run_dir / "evaluate.json").read_text())
    mod = benchmark_module("vin_target")
    one = mod.renamed(doc, {"rocks": "all", "blocks": "all"})
    assert one["by_category"] == {} and {r["category"] for r in one["runs"]} == {"all"}
    assert np.allclose(one["summary"]["vin"]["chamfer_cm"], doc["summary"]["vin"]["chamfer_cm"], rtol=1e-12, atol=0)
    same = mod.renamed(doc, {"rocks": "stones"})
    assert sorted(same["by_category"]) == ["blocks", "stones"]
    assert np.allclose(same["by_category"]["stones"]["coverage"]["chamfer_cm"], doc["by_category"]["rocks"]["coverage"]["chamfer_cm"], rtol=1e-12, atol=0)
    r = subprocess.run([sys.executable, str(SCRIPT), str(run_dir), "--category", "rocks"], capture_output=True, text=True)
    assert r.returncode != 0 and "OLD=NEW" in r.stderr


def test_vin_from_several_runs_replaces_the_merged_runs_plans(run_dir):
    """VIN plans taken from two runs together (each half of the meshes) give the figures of the
    one run that holds them all; a source that misses a mesh is refused."""
    doc = json.loads((run_dir / "evaluate.json").read_text())
    mod = benchmark_module("vin_target")
    meshes = sorted({r["mesh"] for r in doc["runs"]})
    assert len(meshes) >= 2
    worse = [r | {"steps": [s | {"chamfer_cm": s["chamfer_cm"] * 1.2} for s in r["steps"]]} for r in doc["runs"] if r["policy"] == "vin"]
    halves = [doc | {"runs": [r for r in worse if (r["mesh"] in meshes[:1]) == first]} for first in (True, False)]
    whole = mod.with_vin_from(doc, doc | {"runs": worse}, Path("whole"))
    parts = mod.with_vin_from(doc, mod.pooled(halves), Path("parts"))
    for p in ("vin", "coverage", "random"):
        assert np.array_equal(np.asarray(parts["summary"][p]["chamfer_cm"]), np.asarray(whole["summary"][p]["chamfer_cm"]))
    assert np.allclose(parts["summary"]["vin"]["chamfer_cm"], 1.2 * np.asarray(doc["summary"]["vin"]["chamfer_cm"]), rtol=1e-12)
    with pytest.raises(SystemExit, match="other meshes or seeds"):
        mod.with_vin_from(doc, mod.pooled(halves[:1]), Path("half"))


def test_only_and_skip_keep_the_named_meshes_plans(run_dir, tmp_path):
    """--only keeps the plans of the listed meshes, --skip drops them: each gives the figures of
    a run of the other meshes alone; a list that leaves nothing, or no list, is refused."""
    doc = json.loads((run_dir / "evaluate.json").read_text())
    mod = benchmark_module("vin_target")
    rock = next(r["mesh"] for r in doc["runs"] if r["category"] == "rocks")
    listing = tmp_path / "rock.txt"
    listing.write_text(f"{rock}\n")
    names = mod.path_list([listing])
    kept, dropped = mod.selected(doc, names, set()), mod.selected(doc, None, names)
    for part, cat in ((kept, "rocks"), (dropped, "blocks")):
        alone = _half(doc, mod, cat)
        assert part["meshes"] == 1 and {r["category"] for r in part["runs"]} == {cat}
        for p in ("vin", "coverage", "random"):
            assert np.array_equal(np.asarray(part["summary"][p]["chamfer_cm"]), np.asarray(alone["summary"][p]["chamfer_cm"]))
    with pytest.raises(SystemExit, match="leave no mesh"):
        mod.selected(doc, names, names)
    r = subprocess.run([sys.executable, str(SCRIPT), str(run_dir), "--only", str(listing)], capture_output=True, text=True, check=True)
    assert "(1 of the 2 meshes kept" in r.stdout and "1 meshes" in r.stdout
    r = subprocess.run([sys.executable, str(SCRIPT), str(run_dir), "--skip", str(tmp_path / "none.txt")], capture_output=True, text=True)
    assert r.returncode != 0 and "not a file" in r.stderr and "Traceback" not in r.stderr
