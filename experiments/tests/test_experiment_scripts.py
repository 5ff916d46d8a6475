"""Tests of the experiment scripts that read VIN datasets (not run by CI)."""

import dataclasses
import json
import re

import numpy as np
import pytest

from nbvplan.errors import InputError
from nbvplan.dataset import build_dataset, load_split, read_manifest, stored_configs
from nbvplan.training import TrainAllConfig, channel_stats, fit, train_all


QUICK = TrainAllConfig(quick=True, workers=1)


def test_refeatured_dataset_replays_the_stored_states_and_fits_at_the_new_sizes(quick, tmp_path, monkeypatch):
    """experiments/refeature_dataset.py: the replay at the stored sizes gives the stored features bit
    for bit; at other sizes the labels are copied, the features are new, and a fit records them."""
    import sys

    from nbvplan.training import FitConfig

    from .conftest import benchmark_module

    mod = benchmark_module("refeature_dataset")
    out, _ = quick
    manifest = read_manifest(out / "dataset")
    key = sorted(manifest["meshes"])[0]
    shard = out / "dataset" / manifest["meshes"][key]["shard"]
    same, _ = mod.replay((key, shard, manifest["settings"], 128, 32))
    stored = dict(np.load(shard))
    assert all(np.array_equal(same[k], stored[k]) for k in stored)
    monkeypatch.setattr(sys, "argv", ["refeature_dataset.py", str(out / "dataset"), "--out", str(tmp_path / "r"), "--raster", "64", "--grid", "16", "--workers", "1"])
    mod.main()
    copy = read_manifest(tmp_path / "r")
    assert copy["settings"]["data"]["features"] == {"raster": 64, "grid": 16}
    assert copy["meshes"] == manifest["meshes"]
    new = dict(np.load(tmp_path / "r" / manifest["meshes"][key]["shard"]))
    assert new["grid"].shape == (len(stored["rri"]), 11, 16, 16)
    for k in ("rri", "group", "base", "candidate"):
        assert np.array_equal(new[k], stored[k])
    bundle = fit(tmp_path / "r", config=FitConfig(epochs=1))
    assert (bundle.features.raster, bundle.features.grid) == (64, 16)
    monkeypatch.setattr(sys, "argv", ["refeature_dataset.py", str(out / "dataset"), "--out", str(tmp_path / "r"), "--raster", "128", "--grid", "32", "--workers", "1"])
    with pytest.raises(SystemExit, match="holds a copy of another dataset or at other sizes"):
        mod.main()


def _sub_dataset(src, dst, keep=lambda key, entry: True, edit=lambda manifest: None):
    """A copy of dataset ``src`` at ``dst`` with only the meshes ``keep`` passes; ``edit`` may change
    the copy's manifest in place."""
    import shutil

    manifest = read_manifest(src)
    manifest["meshes"] = {k: e for k, e in manifest["meshes"].items() if keep(k, e)}
    (dst / "shards").mkdir(parents=True)
    for e in manifest["meshes"].values():
        shutil.copy(src / e["shard"], dst / e["shard"])
    edit(manifest)
    (dst / "manifest.json").write_text(json.dumps(manifest))
    return dst


def test_rebuild_compares_a_shard_with_f_pose_without_it(quick, tmp_path, monkeypatch, capsys):
    """experiments/rebuild_dataset.py: a shard stored with F_pose (which the data step no longer
    stores) counts as identical when every array the rebuild has is, and is reported as such; a
    changed array is still caught."""
    import shutil
    import sys

    from .conftest import benchmark_module

    mod = benchmark_module("rebuild_dataset")
    out, _ = quick
    old = tmp_path / "old"
    shutil.copytree(out / "dataset", old)
    manifest = read_manifest(old)
    key = sorted(manifest["meshes"])[0]
    shard = old / manifest["meshes"][key]["shard"]
    data = dict(np.load(shard))
    data["pose"] = np.zeros((len(data["rri"]), 7), np.float32)
    np.savez_compressed(shard, **data)
    monkeypatch.setattr(sys, "argv", ["rebuild_dataset.py", str(old), "--out", str(tmp_path / "a"), "--workers", "1", key])
    mod.main()
    assert "identical shards 1/1 (1 stored with F_pose, compared without it)" in capsys.readouterr().out
    data["rri"] = data["rri"] + 1.0
    np.savez_compressed(shard, **data)
    monkeypatch.setattr(sys, "argv", ["rebuild_dataset.py", str(old), "--out", str(tmp_path / "b"), "--workers", "1", key])
    mod.main()
    assert "identical shards 0/1" in capsys.readouterr().out


def test_subset_keeps_every_nth_training_mesh_per_category_and_all_validation_meshes():
    from .conftest import benchmark_module

    sub = benchmark_module("subset_dataset")
    meshes = {f"{c}/{i:02d}": {"category": c, "split": "val" if i % 5 == 4 else "train"} for c in ("a", "b") for i in range(10)}
    kept = sub.subset_meshes(meshes, 2)
    for c in ("a", "b"):
        train = sorted(k for k, e in meshes.items() if e["category"] == c and e["split"] == "train")
        assert sorted(k for k in kept if k in train) == train[::2]
    assert all(k in kept for k, e in meshes.items() if e["split"] == "val")
    assert sub.subset_meshes(meshes, 1) == meshes
    with pytest.raises(ValueError):
        sub.subset_meshes(meshes, 0)


def test_a_subset_dataset_reads_as_its_kept_meshes_of_the_source(quick, tmp_path):
    from .conftest import benchmark_module

    out, _ = quick
    source = out / "dataset"
    sub = benchmark_module("subset_dataset")
    manifest = read_manifest(source)
    written = sub.write_subset(source, tmp_path / "sub", 1)
    assert written["meshes"] == manifest["meshes"] and written["settings"] == manifest["settings"]
    for split in ("train", "val"):
        a, b = load_split(source, manifest, split), load_split(tmp_path / "sub", read_manifest(tmp_path / "sub"), split)
        assert len(a) == len(b) > 0
        assert all(np.array_equal(x["rri"], y["rri"]) and np.array_equal(x["grid"], y["grid"]) for x, y in zip(a, b))
    assert sub.main([str(source), "--out", str(tmp_path / "sub"), "--keep-every", "2"]) == 2  # exists, no --force
    assert sub.main([str(source), "--out", str(tmp_path / "sub"), "--keep-every", "0", "--force"]) == 2
    assert sub.main([str(tmp_path / "none"), "--out", str(tmp_path / "other"), "--keep-every", "2"]) == 2
    assert not (tmp_path / "other").exists()
    (tmp_path / "real" / "shards").mkdir(parents=True)
    assert sub.main([str(source), "--out", str(tmp_path / "real"), "--keep-every", "2"]) == 2  # shards not a link
    assert not (tmp_path / "real" / "manifest.json").exists()


def test_a_train_on_val_dataset_fits_exactly_the_validation_decisions(quick, tmp_path):
    """``subset_dataset.py --train-on-val``: the training split is the validation split, shard for
    shard, so a fit of it is scored in sample; neither or both of the two modes is refused."""
    from .conftest import benchmark_module
    from nbvplan.training import FitConfig

    out, _ = quick
    source = out / "dataset"
    sub = benchmark_module("subset_dataset")
    assert sub.main([str(source), "--out", str(tmp_path / "ins"), "--train-on-val"]) == 0
    manifest = read_manifest(tmp_path / "ins")
    val = load_split(source, read_manifest(source), "val")
    assert len(val) > 0
    for split in ("train", "val"):
        groups = load_split(tmp_path / "ins", manifest, split)
        assert len(groups) == len(val)
        assert all(np.array_equal(a["rri"], b["rri"]) and np.array_equal(a["grid"], b["grid"]) for a, b in zip(groups, val))
    bundle = fit(tmp_path / "ins", config=FitConfig(epochs=1))
    n_val = sum(e["split"] == "val" for e in read_manifest(source)["meshes"].values())
    assert bundle.meta["data"]["train_meshes"] == bundle.meta["data"]["val_meshes"] == n_val
    assert sub.main([str(source), "--out", str(tmp_path / "both"), "--keep-every", "2", "--train-on-val"]) == 2
    assert sub.main([str(source), "--out", str(tmp_path / "neither")]) == 2
    assert not (tmp_path / "both").exists() and not (tmp_path / "neither").exists()


def test_a_stage_cut_keeps_exactly_the_decisions_of_those_stages(quick, tmp_path, capsys):
    """``subset_dataset.py --stages``: real shards holding only the groups at the views named, row
    for row the source's; a stage with no decisions and a malformed list exit 2 with one line."""
    from .conftest import benchmark_module

    out, _ = quick
    source = out / "dataset"
    sub = benchmark_module("subset_dataset")
    src = read_manifest(source)
    stages = sorted({int(g["base"][0]) for g in load_split(source, src, "train")})
    assert len(stages) >= 2
    keep = stages[1]
    assert sub.main([str(source), "--out", str(tmp_path / "cut"), "--train-on-val", "--stages", str(keep)]) == 0
    assert not (tmp_path / "cut" / "shards").is_symlink()
    manifest = read_manifest(tmp_path / "cut")
    want = [g for g in load_split(source, src, "val") if int(g["base"][0]) == keep]
    for split in ("train", "val"):
        got = load_split(tmp_path / "cut", manifest, split)
        assert len(got) == len(want) > 0
        for a, b in zip(got, want):
            assert all(np.array_equal(a[k], b[k]) for k in ("grid", "empty", "base", "rri"))
    assert sum(e["samples"] for e in manifest["meshes"].values()) == 2 * sum(len(g["rri"]) for g in want)
    assert manifest["stages_kept"] == [keep]
    capsys.readouterr()
    assert sub.main([str(source), "--out", str(tmp_path / "none"), "--keep-every", "1", "--stages", "99"]) == 2
    assert "no decisions at stages [99]" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()
    assert sub.main([str(source), "--out", str(tmp_path / "bad"), "--keep-every", "1", "--stages", "3,x"]) == 2
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("carve", ["exact", "grid"])
def test_free_space_is_all_unknown_before_any_capture_and_known_along_a_captured_view(block_scene, carve):
    """``experiments/free_space.py``: with nothing captured every ray through the ball is unknown all
    along; a candidate that was captured sees no unknown space in front of the surface (it looked
    through all of it; with the carved grid, up to the cells its surface cuts), others do; the maps
    are shares in [0, 1] with unknown <= visible."""
    from .conftest import benchmark_module
    from nbvplan.state import PlanState

    fs = benchmark_module("free_space")
    scene = block_scene
    cs = scene.candidates
    cfg = fs.FreeSpaceConfig(rays=8, samples=16, depth_raster=32, carve=carve, cells=64)
    tol = 1e-3 if carve == "exact" else 0.05

    def rays(points, captured):
        return fs.free_space_rays(points, scene.score_voxel_size, captured, cs.poses, cs.intrinsics, scene.center, scene.radius, cfg)

    feats, maps = rays(np.zeros((0, 3)), np.zeros((0, 4, 4)))
    assert feats.shape == (len(cs), fs.FREE_FEATURES) and feats.dtype == np.float32
    assert maps.shape == (len(cs), 2, 8, 8) and maps.dtype == np.float32
    assert np.allclose(feats[:, 1], 1.0) and np.allclose(feats[:, 2], 1.0) and np.allclose(feats[:, 3], 0.0)
    assert np.array_equal(maps[:, 0], maps[:, 1])
    state = PlanState.start(scene, [0, 1], track_metrics=False)
    pts, captured = state.score_recon.points, cs.poses[state.order]
    feats, maps = rays(pts, captured)
    assert np.all(feats[[0, 1], 0] < tol * feats[:, 0].max()), feats[[0, 1], 0] / feats[:, 0].max()
    assert feats[:, 0].max() > 0 and np.all(feats[:, 3] >= 0)
    assert np.all((maps >= 0) & (maps <= 1)) and np.all(maps[:, 0] <= maps[:, 1] + 1e-6)
    same = fs.free_space_features(pts, scene.score_voxel_size, captured, cs.poses, cs.intrinsics, scene.center, scene.radius, cfg)
    assert np.array_equal(same, feats)


def test_the_carved_grid_carves_each_view_once_and_follows_the_exact_maps(block_scene):
    """``experiments/free_space.py``'s :class:`CarvedSpace`: a view is carved once (an update with
    no new view changes nothing), carving only adds free space, the grid carved view by view with
    one cloud equals one carved with all views at once, and its maps follow the exact method's."""
    from .conftest import benchmark_module
    from nbvplan.state import PlanState

    fs = benchmark_module("free_space")
    scene = block_scene
    cs = scene.candidates
    state = PlanState.start(scene, [0, 1, 7, 15], track_metrics=False)
    pts, captured, vox = state.score_recon.points, cs.poses[state.order], scene.score_voxel_size
    step = fs.CarvedSpace(scene.center, scene.radius, cells=48)
    assert not step.grid.any()
    before = step.grid.clone()
    for v in range(1, len(captured) + 1):
        assert step.update(pts, vox, captured[:v], cs.intrinsics) == 1
        assert bool((step.grid | before).eq(step.grid).all()) and int(step.grid.sum()) > int(before.sum())
        before = step.grid.clone()
    assert step.update(pts, vox, captured, cs.intrinsics) == 0 and bool(step.grid.eq(before).all())
    once = fs.CarvedSpace(scene.center, scene.radius, cells=48)
    assert once.update(pts, vox, captured, cs.intrinsics) == len(captured)
    assert bool(once.grid.eq(step.grid).all())
    far = np.asarray(scene.center, dtype=np.float32) + 3 * scene.radius
    import torch

    assert not bool(once.free(torch.as_tensor(far[None])).any())  # outside the cube: not free
    exact = fs.free_space_maps(pts, vox, captured, cs.poses, cs.intrinsics, scene.center, scene.radius,
                               fs.FreeSpaceConfig(rays=8, samples=16, depth_raster=64))
    grid = fs.free_space_maps(pts, vox, captured, cs.poses, cs.intrinsics, scene.center, scene.radius,
                              fs.FreeSpaceConfig(rays=8, samples=16, depth_raster=64, carve="grid", cells=96))
    assert np.array_equal(exact[:, 1], grid[:, 1])  # the visible share does not depend on the carving
    err = np.abs(exact[:, 0] - grid[:, 0])
    assert err.mean() < 0.02 and np.corrcoef(exact[:, 0].ravel(), grid[:, 0].ravel())[0, 1] > 0.98, (err.mean(), err.max())
    # the rays stopped at the image features' own surface (no second z-buffer): the same maps but
    # for the cells where the two z-buffers' footprints differ; without that depth it is refused
    from lab import cell_depth

    from nbvplan.features import FeatureConfig

    hit = cell_depth(state, FeatureConfig(raster=32, grid=8))
    at = fs.FreeSpaceConfig(rays=8, samples=16, depth_raster=64, carve="grid", cells=96, surface="features")
    fast = fs.free_space_maps(pts, vox, captured, cs.poses, cs.intrinsics, scene.center, scene.radius, at, hit=hit)
    assert fast.shape == grid.shape and np.all((fast >= 0) & (fast <= 1)) and np.all(fast[:, 0] <= fast[:, 1] + 1e-6)
    for ch in (0, 1):
        assert np.abs(fast[:, ch] - grid[:, ch]).mean() < 0.02 and np.corrcoef(fast[:, ch].ravel(), grid[:, ch].ravel())[0, 1] > 0.98
    with pytest.raises(ValueError, match="needs hit"):
        fs.free_space_maps(pts, vox, captured, cs.poses, cs.intrinsics, scene.center, scene.radius, at)


def test_free_space_ab_datasets_hold_the_same_rows_with_and_without_the_maps(quick, tmp_path, capsys):
    """``experiments/free_space.py``: both arms hold the source's rows at the stages named, the
    second with 2 more grid channels in [0, 1]; a rerun resumes; ``--epochs`` fits both and prints
    a row each; a bad ``--stages``, ``--rays`` or ``--out`` exits 2 with one line."""
    from .conftest import benchmark_module

    out, _ = quick
    source = out / "dataset"
    fs = benchmark_module("free_space")
    src = read_manifest(source)
    grid = src["settings"]["data"]["features"]["grid"]
    stage = sorted({int(g["base"][0]) for g in load_split(source, src, "train")})[1]
    argv = [str(source), "--out", str(tmp_path / "ab"), "--stages", str(stage), "--rays", str(grid), "--workers", "1"]
    assert fs.main(argv + ["--epochs", "1"]) == 0
    printed = capsys.readouterr().out
    assert "shipped input" in printed and "free-space maps" in printed
    for split in ("train", "val"):
        want = [g for g in load_split(source, src, split) if int(g["base"][0]) == stage]
        plain = load_split(tmp_path / "ab" / "without", read_manifest(tmp_path / "ab" / "without"), split)
        extra = load_split(tmp_path / "ab" / "with", read_manifest(tmp_path / "ab" / "with"), split)
        assert len(want) == len(plain) == len(extra) > 0
        for w, p, e in zip(want, plain, extra):
            assert all(np.array_equal(w[k], p[k]) and np.array_equal(w[k], e[k]) for k in ("empty", "base", "rri"))
            assert np.array_equal(w["grid"], p["grid"]) and np.array_equal(e["grid"][:, :11], w["grid"])
            assert e["grid"].shape[1] == 13 and np.all((e["grid"][:, 11:] >= 0) & (e["grid"][:, 11:] <= 1))
    assert fs.main(argv) == 0
    assert "0 meshes replayed" in capsys.readouterr().out

    # the product fits and plans 11-channel VINs only: the 13-channel dataset is refused by train
    # fit, and a 13-channel VIN (fitted here through the library) loads with the lab's loader alone
    from lab import load_any_weights
    from typer.testing import CliRunner

    from nbvplan.cli import app
    from nbvplan.model import VINConfig, load_weights, save_weights
    from nbvplan.training import FitConfig

    with_manifest = read_manifest(tmp_path / "ab" / "with")
    first = next(iter(with_manifest["meshes"].values()))["shard"]
    assert np.load(tmp_path / "ab" / "with" / first)["grid"].shape[1] == 13
    runner = CliRunner()
    w13 = tmp_path / "w13.safetensors"
    r = runner.invoke(app, ["train", "fit", str(tmp_path / "ab" / "with"), "--epochs", "1", "--out", str(w13)])
    assert r.exit_code == 2 and "13 feature channels, the VIN reads 11" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    save_weights(fit(tmp_path / "ab" / "with", VINConfig(in_channels=13), FitConfig(epochs=1)), w13)
    assert load_any_weights(w13).config.in_channels == 13
    with pytest.raises(InputError, match="expect 13 feature channels"):
        load_weights(w13)
    with pytest.raises(InputError, match="13 feature channels, the VIN reads 11"):
        fit(tmp_path / "ab" / "with", config=FitConfig(epochs=1))
    capsys.readouterr()
    assert fs.main(argv + ["--epochs", "1"]) == 2  # the seed-0 weights exist
    assert "exists" in capsys.readouterr().err
    assert fs.main(argv[:-4] + ["--stages", "9", "--rays", str(grid)]) == 2  # other settings, same --out
    assert fs.main([str(source), "--out", str(tmp_path / "r"), "--rays", str(grid + 1)]) == 2
    assert fs.main([str(source), "--out", str(tmp_path / "s"), "--stages", "x"]) == 2
    assert fs.main([str(tmp_path / "nothing"), "--out", str(tmp_path / "n")]) == 2
    assert not any((tmp_path / d).exists() for d in ("r", "s", "n"))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(line.startswith("error: ") for line in err)

    # plan: an evaluate run's VIN plans again, the same plans with the same 11-channel weights, and
    # plans of the 13-channel fit with the maps computed at every step
    from nbvplan.evaluation import EvaluateConfig, evaluate

    from .conftest import SMALL, rock

    (tmp_path / "m").mkdir()
    rock(1).to_trimesh().export(str(tmp_path / "m" / "rock1.ply"))
    cfg = EvaluateConfig(policies=("vin", "coverage"), seeds=(0, 1), max_views=4, scene=SMALL, weights=str(out / "vin.safetensors"))
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "evaluate.json").write_text(json.dumps(evaluate([tmp_path / "m"], cfg, workers=1)))
    assert fs.main(["plan", str(tmp_path / "run"), str(out / "vin.safetensors"), "--out", str(tmp_path / "again"), "--workers", "1"]) == 0
    key = lambda r: (r["mesh"], r["seed"])  # noqa: E731
    ref = sorted((r for r in json.loads((tmp_path / "run" / "evaluate.json").read_text())["runs"] if r["policy"] == "vin"), key=key)
    again = sorted(json.loads((tmp_path / "again" / "evaluate.json").read_text())["runs"], key=key)
    assert len(ref) == len(again) == 2
    assert [[st["candidate"] for st in r["steps"]] for r in again] == [[st["candidate"] for st in r["steps"]] for r in ref]
    assert [[st["chamfer"] for st in r["steps"]] for r in again] == [[st["chamfer"] for st in r["steps"]] for r in ref]
    # to fewer views: the first steps of the same plans
    assert fs.main(["plan", str(tmp_path / "run"), str(out / "vin.safetensors"), "--out", str(tmp_path / "short"), "--max-views", "3", "--workers", "1"]) == 0
    short = json.loads((tmp_path / "short" / "evaluate.json").read_text())
    assert short["settings"]["max_views"] == 3
    assert [[st["candidate"] for st in r["steps"]] for r in sorted(short["runs"], key=key)] == [[st["candidate"] for st in r["steps"]][:3] for r in ref]
    weights13 = tmp_path / "ab" / "weights" / "with-seed0.safetensors"
    assert load_any_weights(weights13).config.in_channels == 13
    # 13-channel VINs stack among themselves (experiments/stack_weights.py), not with 11-channel ones
    stack = benchmark_module("stack_weights")
    assert stack.stack([weights13, w13], tmp_path / "s13.safetensors") == 2
    assert load_any_weights(tmp_path / "s13.safetensors").config.in_channels == 13
    with pytest.raises(InputError, match="other network sizes"):
        stack.stack([weights13, out / "vin.safetensors"], tmp_path / "mixed.safetensors")
    assert fs.main(["plan", str(tmp_path / "run"), str(weights13), "--out", str(tmp_path / "maps"), "--workers", "1"]) == 0
    maps = json.loads((tmp_path / "maps" / "evaluate.json").read_text())["runs"]
    assert len(maps) == 2 and all(len(r["steps"]) == 4 and np.isfinite(r["steps"][-1]["chamfer"]) for r in maps)
    # several weights files plan as one ensemble: the same file twice gives its own plans, and an
    # 11-channel VIN averages with a 13-channel one (which no single weights file can hold)
    assert fs.main(["plan", str(tmp_path / "run"), str(out / "vin.safetensors"), str(out / "vin.safetensors"), "--out", str(tmp_path / "twice"), "--workers", "1"]) == 0
    twice = sorted(json.loads((tmp_path / "twice" / "evaluate.json").read_text())["runs"], key=key)
    assert [[st["candidate"] for st in r["steps"]] for r in twice] == [[st["candidate"] for st in r["steps"]] for r in ref]
    assert fs.main(["plan", str(tmp_path / "run"), str(out / "vin.safetensors"), str(weights13), "--out", str(tmp_path / "mix"), "--workers", "1"]) == 0
    mix = json.loads((tmp_path / "mix" / "evaluate.json").read_text())
    assert len(mix["runs"]) == 2 and mix["settings"]["weights"] == f"{out / 'vin.safetensors'},{weights13}"
    from nbvplan.state import PlanState
    from nbvplan.scene import Scene

    scorer = fs.MapsVINScorer([load_weights(out / "vin.safetensors"), load_any_weights(weights13)])
    assert scorer.reads_maps == [False, True] and scorer.maps
    state = PlanState.start(Scene(rock(1), SMALL), views=(0, 5))
    scorer.reset(state.scene, 0)
    both = scorer.score(state)
    alone = [fs.MapsVINScorer(b) for b in scorer.bundles]
    for s in alone:
        s.reset(state.scene, 0)
    r11, r13 = (s.score(state) for s in alone)
    n11, n13 = scorer.sizes
    assert np.allclose(both, (n11 * r11 + n13 * r13) / (n11 + n13))
    # the maps from a grid carved once per view: the same rows, the visible share unchanged, the
    # unknown share close to the exact one; the settings are recorded, and plans run with them
    assert fs.main(argv[:2] + [str(tmp_path / "abg")] + argv[3:] + ["--carve", "grid"]) == 0
    assert read_manifest(tmp_path / "abg" / "with")["free_space"]["carve"] == "grid"
    assert "carve" not in read_manifest(tmp_path / "ab" / "with")["free_space"]  # exact: as before the grid
    for split in ("train", "val"):
        exact = load_split(tmp_path / "ab" / "with", read_manifest(tmp_path / "ab" / "with"), split)
        grid = load_split(tmp_path / "abg" / "with", read_manifest(tmp_path / "abg" / "with"), split)
        for e, g in zip(exact, grid, strict=True):
            assert np.array_equal(e["grid"][:, :11], g["grid"][:, :11]) and np.array_equal(e["grid"][:, 12], g["grid"][:, 12])
            assert np.abs(e["grid"][:, 11].astype(np.float32) - g["grid"][:, 11]).mean() < 0.05
    assert fs.main(["plan", str(tmp_path / "run"), str(weights13), "--out", str(tmp_path / "gmaps"), "--workers", "1", "--carve", "grid"]) == 0
    gdoc = json.loads((tmp_path / "gmaps" / "evaluate.json").read_text())
    assert gdoc["settings"]["carve"] == "grid" and len(gdoc["runs"]) == 2
    assert fs.main(["plan", str(tmp_path / "run"), str(weights13), "--out", str(tmp_path / "fmaps"), "--workers", "1", "--carve", "grid",
                    "--samples", "16", "--surface", "features"]) == 0
    fdoc = json.loads((tmp_path / "fmaps" / "evaluate.json").read_text())
    assert (fdoc["settings"]["samples"], fdoc["settings"]["surface"]) == (16, "features") and len(fdoc["runs"]) == 2
    capsys.readouterr()
    assert fs.main(["plan", str(tmp_path / "run"), str(weights13), "--out", str(tmp_path / "maps"), "--workers", "1"]) == 2  # exists
    assert fs.main(["plan", str(tmp_path / "nothing"), str(weights13), "--out", str(tmp_path / "x"), "--workers", "1"]) == 2
    assert fs.main(["plan", str(tmp_path / "run"), str(tmp_path / "none.safetensors"), "--out", str(tmp_path / "y"), "--workers", "1"]) == 2
    assert fs.main(["plan", str(tmp_path / "run"), str(weights13), "--out", str(tmp_path / "z"), "--max-views", "9", "--workers", "1"]) == 2
    assert fs.main(["plan", str(tmp_path / "run"), str(weights13), "--out", str(tmp_path / "w"), "--samples", "0", "--workers", "1"]) == 2
    assert not any((tmp_path / d).exists() for d in ("x", "y", "z", "w"))
    assert len(capsys.readouterr().err.strip().splitlines()) == 5


def test_head_probe_scores_every_head_on_the_validation_decisions(quick, tmp_path, capsys):
    """``experiments/head_probe.py``: a row per input of the head, each stage's share of the best RRI
    in [0, 1]; the first row is the weights' own; bad input exits 2 with one line each."""
    from .conftest import benchmark_module

    out, _ = quick
    probe = benchmark_module("head_probe")
    args = [str(out / "dataset"), "--weights", str(out / "vin.safetensors"), "--epochs", "1"]
    assert probe.main(args) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ") and not line.startswith("| input of the head")]
    assert [r.split(" | ")[0][2:] for r in rows] == [
        "the weights themselves", "V_view", "V_view + decision context", "pre-pool map", "input pooled to 8x8",
        "V_view, fitted on the validation split"]
    for row in rows:
        shares = [float(x) for x in row.strip("| ").split(" | ")[1:]]
        assert shares and all(0.0 <= s <= 1.0 for s in shares)
    # The shares of a hand-made decision: the top score's RRI over the best, per stage and overall.
    groups = [{"rri": np.array([0.5, 1.0, 0.2]), "base": np.full(3, 3)}, {"rri": np.array([2.0, 1.0]), "base": np.full(2, 4)}]
    assert probe.best_share(lambda g: -np.arange(len(g["rri"])), groups) == {3: 0.5, 4: 1.0, -1: 0.75}
    assert probe.main([str(tmp_path / "none"), "--weights", str(out / "vin.safetensors")]) == 2
    assert probe.main([str(out / "dataset"), "--weights", str(tmp_path / "none.safetensors")]) == 2
    assert probe.main([*args, "--stage-weight", "3"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 3


def test_label_ceiling_is_the_mean_gain_of_the_top_class_over_the_best():
    from .conftest import benchmark_module
    from nbvplan.dataset import LabelBinning

    ceiling = benchmark_module("label_ceiling")
    # One decision at one stage: its candidates cut into K equal-frequency classes.
    rri = np.array([1.0, 0.5, 0.2, 0.1, 0.0, -0.1])
    two = LabelBinning.fit(rri, np.full(6, 3), 3)  # top class: the 2 best of 6
    table = ceiling.top_class_share([(rri, 3)], two)
    assert table == {3: (0.75, 2.0)}  # (1.0 + 0.5) / 2 over 1.0
    six = LabelBinning.fit(rri, np.full(6, 3), 6)  # every candidate its own class
    assert ceiling.top_class_share([(rri, 3)], six) == {3: (1.0, 1.0)}
    # A decision without a positive gain has no share to take and is left out.
    assert ceiling.top_class_share([(rri - 2.0, 5)], six) == {}


def test_label_ceiling_reads_a_dataset_and_refuses_bad_input(quick, tmp_path, capsys):
    from .conftest import benchmark_module

    out, _ = quick
    ceiling = benchmark_module("label_ceiling")
    assert ceiling.main([str(out / "dataset"), "--classes", "2,4"]) == 0
    lines = capsys.readouterr().out.splitlines()
    k2, k4 = (float(line.rsplit(" ", 1)[1]) for line in lines[2:])
    # The edges of 2 classes are among those of 4, so each decision's top class under 4 is an
    # upper part of its top class under 2: its mean gain is never lower.
    assert 0 < k2 <= k4 <= 1.0
    assert ceiling.main([str(out / "dataset"), "--classes", "1"]) == 2
    assert ceiling.main([str(out / "dataset"), "--classes", "x"]) == 2
    assert ceiling.main([str(tmp_path / "none")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 3


def test_split_share_matches_the_fit_log_on_the_validation_split(quick, tmp_path, capsys):
    """``experiments/split_share.py``: pooled over categories, its validation shares are the fit's
    logged ``top1_rri_share_by_stage``; a row per split and category; bad input exits 2 with one line."""
    from .conftest import benchmark_module

    out, _ = quick
    ss = benchmark_module("split_share")
    logged = json.loads((out / "vin.json").read_text())["validation"]["top1_rri_share_by_stage"]
    stages = {int(s) for s in logged}
    got = ss.shares([out / "dataset"], out / "vin.safetensors", stages)
    for s in stages:
        pooled = [x for (split, _, st), v in got.items() if split == "val" and st == s for x in v]
        assert np.mean(pooled) == pytest.approx(logged[str(s)], abs=1e-6)
    assert {k[0] for k in got} == {"train", "val"} and all(0.0 <= x <= 1.0 for v in got.values() for x in v)
    assert ss.main([str(out / "dataset"), "--weights", str(out / "vin.safetensors"), "--stages", ",".join(map(str, sorted(stages)))]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| train") or line.startswith("| val")]
    assert len(rows) == len({(k[0], k[1]) for k in got})
    assert ss.main([str(tmp_path / "none"), "--weights", str(out / "vin.safetensors")]) == 2
    assert ss.main([str(out / "dataset"), "--weights", str(tmp_path / "none.safetensors")]) == 2
    assert ss.main([str(out / "dataset"), "--stages", "0"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 3


def test_merged_datasets_read_as_the_union_of_their_meshes_and_refuse_overlap_or_other_settings(quick, tmp_path, capsys):
    """experiments/merge_datasets.py: two datasets of different meshes merge into one whose splits
    hold every group of both, shard for shard; a mesh in both, other settings or an existing --out
    without --force is one error line and exit 2."""
    import json

    from .conftest import benchmark_module

    out, _ = quick
    source = out / "dataset"
    mod = benchmark_module("merge_datasets")
    manifest = read_manifest(source)
    keys = sorted(manifest["meshes"])
    halves = []
    for i, part in enumerate((keys[::2], keys[1::2])):
        d = tmp_path / f"half{i}"
        (d / "shards").mkdir(parents=True)
        for k in part:
            shard = manifest["meshes"][k]["shard"]
            (d / shard).symlink_to((source / shard).resolve())
        (d / "manifest.json").write_text(json.dumps(dict(manifest, meshes={k: manifest["meshes"][k] for k in part})))
        halves.append(d)
    assert mod.main([str(halves[0]), str(halves[1]), "--out", str(tmp_path / "m")]) == 0
    merged = read_manifest(tmp_path / "m")
    assert sorted(merged["meshes"]) == keys and merged["settings"] == manifest["settings"]
    for split in ("train", "val"):
        a, b = load_split(source, manifest, split), load_split(tmp_path / "m", merged, split)
        assert len(a) == len(b)
        assert all(np.array_equal(x["rri"], y["rri"]) and np.array_equal(x["grid"], y["grid"]) for x, y in zip(a, b))
    capsys.readouterr()
    assert mod.main([str(halves[0]), str(halves[1]), "--out", str(tmp_path / "m")]) == 2  # exists
    assert mod.main([str(halves[0]), str(halves[0]), "--out", str(tmp_path / "twice")]) == 2
    other = json.loads((halves[1] / "manifest.json").read_text())
    other["settings"]["data"]["stages"] += 1
    (halves[1] / "manifest.json").write_text(json.dumps(other))
    assert mod.main([str(halves[0]), str(halves[1]), "--out", str(tmp_path / "other")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("error: ") for line in err)
    assert not (tmp_path / "twice" / "manifest.json").exists() and not (tmp_path / "other" / "manifest.json").exists()


def test_stacked_members_decide_the_stages_given_for_their_source(quick, tmp_path, capsys):
    """experiments/stack_weights.py --stages: each source's members decide the stages given for it
    (the others every other stage; a stacked source keeps its own); a part per source is required, and no source may be left to
    decide every stage alone."""
    from nbvplan.model import load_weights

    from .conftest import benchmark_module

    out, _ = quick
    stack = benchmark_module("stack_weights")
    w = str(out / "vin.safetensors")
    assert stack.main([w, w, "--stages", ";2", "--out", str(tmp_path / "s.safetensors")]) == 0
    cfg = load_weights(tmp_path / "s.safetensors").config
    assert cfg.members == 2 and cfg.member_stages == ((), (2,)) and cfg.members_at(2) == [1] and cfg.members_at(3) == [0]
    # a stacked source keeps its own members' stages where its part is empty, and a part overrides them
    s = str(tmp_path / "s.safetensors")
    assert stack.main([s, w, "--stages", ";3", "--out", str(tmp_path / "s3.safetensors")]) == 0
    assert load_weights(tmp_path / "s3.safetensors").config.member_stages == ((), (2,), (3,))
    assert stack.main([s, w, "--stages", "4;", "--out", str(tmp_path / "s4.safetensors")]) == 0
    assert load_weights(tmp_path / "s4.safetensors").config.member_stages == ((4,), (4,), ())
    capsys.readouterr()
    assert stack.main([w, w, "--stages", "2", "--out", str(tmp_path / "one.safetensors")]) == 2
    assert stack.main([w, w, "--stages", "2;3", "--out", str(tmp_path / "none.safetensors")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error: ") for line in err)
    assert not (tmp_path / "one.safetensors").exists() and not (tmp_path / "none.safetensors").exists()


def test_remaining_labels_put_each_decisions_best_at_zero_and_keep_its_order(quick, tmp_path, capsys):
    from .conftest import benchmark_module

    out, _ = quick
    mod = benchmark_module("remaining_labels")
    assert mod.main([str(out / "dataset"), "--out", str(tmp_path / "rem")]) == 0
    source, relabelled = read_manifest(out / "dataset"), read_manifest(tmp_path / "rem")
    before, after = load_split(out / "dataset", source, "train"), load_split(tmp_path / "rem", relabelled, "train")
    assert len(before) == len(after) > 0
    for b, a in zip(before, after):
        assert a["rri"].max() == 0 and np.all(a["rri"] <= 0) and np.array_equal(a["grid"], b["grid"])
        assert np.array_equal(np.argsort(a["rri"], kind="stable"), np.argsort(b["rri"], kind="stable"))
    assert mod.main([str(out / "dataset"), "--out", str(tmp_path / "rem")]) == 2
    assert "already holds a dataset" in capsys.readouterr().err
