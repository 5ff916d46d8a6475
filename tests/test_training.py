import dataclasses
import json
import re

import numpy as np
import pytest

from nbvplan.errors import InputError
from nbvplan.training import TrainAllConfig, build_dataset, channel_stats, fit, load_split, read_manifest, stored_configs, train_all


QUICK = TrainAllConfig(quick=True, workers=1)


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("train")
    bundle = train_all(QUICK, out, out / "vin.safetensors", command="test")
    return out, bundle


def test_quick_recipe_trains_and_the_loss_falls(quick):
    out, bundle = quick
    log = bundle.meta["log"]
    assert len(log) == 1
    assert log[0]["train_loss_last_quarter"] < log[0]["train_loss_first_quarter"]
    assert (out / "vin.safetensors").is_file() and (out / "vin.json").is_file()
    meta = json.loads((out / "vin.json").read_text())
    assert meta["command"] == "test" and meta["data"]["train_meshes"] == 1 and meta["data"]["val_meshes"] == 1
    assert len(meta["labels"]["edges"]) == 14 and meta["labels"]["by"] == "stage"
    assert -1.0 <= meta["validation"]["spearman"] <= 1.0
    assert 0.0 <= meta["validation"]["top1_rri_share"] <= 1.0
    by_stage = meta["validation"]["top1_rri_share_by_stage"]
    assert by_stage and set(by_stage) <= set(meta["validation"]["spearman_by_stage"]) and all(v <= 1.0 for v in by_stage.values())


def test_fit_with_view_labels_and_the_listwise_term(quick):
    from nbvplan.training import FitConfig

    out, plain = quick
    bundle = fit(out / "dataset", config=FitConfig(epochs=1, labels="view", listwise=1.0))
    assert bundle.meta["labels"]["by"] == "view" and not bundle.meta["labels"]["stats"]
    assert bundle.meta["fit"]["listwise"] == 1.0
    # The listwise term adds to the CORAL loss (it is a cross-entropy, never negative).
    assert bundle.meta["log"][0]["val"]["loss"] > 0


def test_an_ensemble_is_independent_single_fits_of_successive_seeds(quick, tmp_path):
    import torch

    from nbvplan.model import VINConfig, load_weights, networks, save_weights
    from nbvplan.training import FitConfig

    out, _ = quick
    cfg = FitConfig(epochs=1, stage_weights=((2, 3.0),))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        singles = [fit(out / "dataset", config=dataclasses.replace(cfg, seed=s)) for s in (5, 6)]
    finally:
        torch.set_num_threads(threads)
    seen = []
    two = fit(out / "dataset", VINConfig(members=2), dataclasses.replace(cfg, seed=5), on_epoch=seen.append)
    assert two.config.members == 2 and len(networks(two.model)) == 2
    # Member k is the one-thread single fit of seed 5 + k, bit for bit, whatever the caller's threads.
    for member, single in zip(networks(two.model), singles):
        assert all(torch.equal(member.state_dict()[k], v) for k, v in single.model.state_dict().items())
    assert torch.get_num_threads() == threads
    # Side by side in two processes: the same weights.
    para = fit(out / "dataset", VINConfig(members=2), dataclasses.replace(cfg, seed=5), workers=2)
    assert all(torch.equal(v, para.model.state_dict()[k]) for k, v in two.model.state_dict().items())
    # The log has each member's epochs; the validation is the ensemble's, losses on one VIN's scale.
    assert [e["member"] for e in two.meta["log"]] == [0, 1] and [e["member"] for e in seen] == [0, 1]
    assert two.meta["fit"]["seed"] == 5 and two.meta["fit"]["member_seeds"] == [5, 6]
    assert two.meta["labels"] == singles[0].meta["labels"]
    v, v0 = two.meta["validation"], singles[0].meta["validation"]
    assert set(v) == set(v0) and 0.5 * v0["loss"] < v["loss"] < 2.0 * v0["loss"]
    save_weights(two, tmp_path / "ens.safetensors")
    back = load_weights(tmp_path / "ens.safetensors")
    assert back.config.members == 2
    assert all(torch.equal(v, back.model.state_dict()[k]) for k, v in two.model.state_dict().items())
    # benchmarks/stack_weights.py: the two single fits stacked are that ensemble's networks, bit
    # for bit; a single and a pair stacked score as the mean over the three members.
    from nbvplan.model import build_model, score_features

    from .conftest import benchmark_module

    stacker = benchmark_module("stack_weights")
    for i, single in enumerate(singles):
        save_weights(single, tmp_path / f"s{i}.safetensors")
    assert stacker.main([str(tmp_path / "s0.safetensors"), str(tmp_path / "s1.safetensors"), "--out", str(tmp_path / "st.safetensors")]) == 0
    stacked = load_weights(tmp_path / "st.safetensors")
    assert stacked.config.members == 2 and len(stacked.meta["stacked_from"]) == 2
    assert all(torch.equal(v, stacked.model.state_dict()[k]) for k, v in two.model.state_dict().items())
    assert stacker.main([str(tmp_path / "s0.safetensors"), str(tmp_path / "ens.safetensors"), "--out", str(tmp_path / "st.safetensors")]) == 2  # exists
    assert stacker.main([str(tmp_path / "s0.safetensors"), str(tmp_path / "ens.safetensors"), "--out", str(tmp_path / "st.safetensors"), "--force"]) == 0
    three = load_weights(tmp_path / "st.safetensors")
    d = np.load(out / "dataset" / next(iter(read_manifest(out / "dataset")["meshes"].values()))["shard"])
    grid, empty = d["grid"][:20].astype(np.float32), d["empty"][:20]
    want = (score_features(load_weights(tmp_path / "s0.safetensors"), grid, empty, 3) + 2 * score_features(back, grid, empty, 3)) / 3
    assert three.config.members == 3 and np.allclose(score_features(three, grid, empty, 3), want, atol=1e-5)
    other = dataclasses.replace(singles[0], model=build_model(VINConfig(hidden=16)), config=VINConfig(hidden=16))
    save_weights(other, tmp_path / "h16.safetensors")
    assert stacker.main([str(tmp_path / "s0.safetensors"), str(tmp_path / "h16.safetensors"), "--out", str(tmp_path / "bad.safetensors")]) == 2
    assert not (tmp_path / "bad.safetensors").exists()


def test_mirror_augmentation_changes_the_fit_and_is_recorded(quick):
    import torch

    from nbvplan.training import FitConfig

    out, _ = quick
    plain = fit(out / "dataset", config=FitConfig(epochs=2))
    again = fit(out / "dataset", config=FitConfig(epochs=2))
    aug = fit(out / "dataset", config=FitConfig(epochs=2, mirror_augment=True))
    same = [torch.equal(v, again.model.state_dict()[k]) for k, v in plain.model.state_dict().items()]
    assert all(same)
    assert not torch.equal(plain.model.state_dict()["coral.weight.weight"], aug.model.state_dict()["coral.weight.weight"])
    assert aug.meta["fit"]["mirror_augment"] is True and plain.meta["fit"]["mirror_augment"] is False
    assert len(aug.meta["log"]) == 2 and aug.meta["log"][-1]["val"]["loss"] > 0


def test_stage_weights_weight_only_the_stages_named(quick):
    import torch

    from nbvplan.training import FitConfig

    out, _ = quick
    manifest = read_manifest(out / "dataset")
    stages = sorted({int(b) for g in load_split(out / "dataset", manifest, "train") for b in g["base"]})
    absent = max(stages) + 5

    def weights(**kw):
        return fit(out / "dataset", config=FitConfig(epochs=2, **kw)).model.state_dict()

    plain = weights()
    for same in (weights(stage_weights=((stages[0], 1.0),)), weights(stage_weights=((absent, 3.0),))):
        assert all(torch.equal(v, same[k]) for k, v in plain.items())
    heavy = fit(out / "dataset", config=FitConfig(epochs=2, stage_weights=((stages[0], 3.0),)))
    assert not torch.equal(plain["coral.weight.weight"], heavy.model.state_dict()["coral.weight.weight"])
    assert heavy.meta["fit"]["stage_weights"] == ((stages[0], 3.0),)


def test_category_weights_weight_only_the_category_named(quick):
    import torch

    from nbvplan.training import FitConfig

    out, _ = quick
    manifest = read_manifest(out / "dataset")
    (train_cat,) = {e["category"] for e in manifest["meshes"].values() if e["split"] == "train"}
    stages = sorted({int(b) for g in load_split(out / "dataset", manifest, "train") for b in g["base"]})

    def weights(**kw):
        return fit(out / "dataset", config=FitConfig(epochs=2, **kw)).model.state_dict()

    plain, same = weights(), weights(category_weights=((train_cat, 1.0),))
    assert all(torch.equal(v, same[k]) for k, v in plain.items())
    # Weighting the one training category 3x is weighting every stage 3x, bit for bit.
    heavy = weights(category_weights=((train_cat, 3.0),))
    every_stage = weights(stage_weights=tuple((s, 3.0) for s in stages))
    assert all(torch.equal(v, every_stage[k]) for k, v in heavy.items())
    assert not torch.equal(plain["coral.weight.weight"], heavy["coral.weight.weight"])
    with pytest.raises(InputError, match=r"'chairs' \(--category-weight\) is not in dataset .*it has houses"):
        fit(out / "dataset", config=FitConfig(epochs=1, category_weights=(("chairs", 2.0),)))


def test_dataset_resumes_without_redoing_meshes(quick):
    out, _ = quick
    manifest = read_manifest(out / "dataset")
    before = {k: v["seconds"] for k, v in manifest["meshes"].items()}
    listed = [(k, v["category"], v["split"]) for k, v in manifest["meshes"].items()]
    from nbvplan.training import DataConfig

    assert stored_configs(manifest) == (QUICK.data_config(), QUICK.scene_config())
    again = build_dataset(listed, out / "dataset", QUICK.data_config(), 1, scene_config=QUICK.scene_config())
    assert {k: v["seconds"] for k, v in again["meshes"].items()} == before
    with pytest.raises(InputError, match="other settings"):
        build_dataset(listed, out / "dataset", DataConfig(stages=4), 1)


def test_bad_datasets(tmp_path):
    with pytest.raises(InputError, match="not an nbvplan dataset"):
        fit(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "nbvplan-dataset-0", "meshes": {}}))
    with pytest.raises(InputError, match="rebuild it"):
        fit(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "nbvplan-dataset-1", "settings": {}, "meshes": {}}))
    with pytest.raises(InputError, match="no training samples"):
        fit(tmp_path)


def test_dataset_is_the_same_from_two_worker_processes(quick, tmp_path):
    import numpy as np

    out, _ = quick
    manifest = read_manifest(out / "dataset")
    listed = [(k, v["category"], v["split"]) for k, v in manifest["meshes"].items()]
    two = build_dataset(listed, tmp_path / "ds", QUICK.data_config(), 2, scene_config=QUICK.scene_config())
    assert list(two["meshes"]) == list(manifest["meshes"])
    for key, entry in manifest["meshes"].items():
        a = np.load(out / "dataset" / entry["shard"])
        b = np.load(tmp_path / "ds" / two["meshes"][key]["shard"])
        assert sorted(a.files) == sorted(b.files)
        for name in a.files:
            assert np.array_equal(a[name], b[name]), name


def test_fit_runs_data_parallel_under_torchrun(quick, tmp_path):
    """Two DDP ranks (gloo, CPU) train one model; rank 0 writes weights that load and score."""
    import os
    import subprocess
    import sys

    out, _ = quick
    weights = tmp_path / "ddp.safetensors"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
           "-m", "nbvplan.cli", "train", "fit", str(out / "dataset"), "--out", str(weights), "--epochs", "2"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stderr.count("epoch 2:") == 1  # rank 0 alone reports
    meta = json.loads(weights.with_suffix(".json").read_text())
    assert meta["fit"]["world_size"] == 2 and len(meta["log"]) == 2
    from nbvplan.scoring.vin import VINScorer

    assert VINScorer(weights).bundle.config.hidden == 32


def test_a_dataset_from_before_a_new_setting_still_resumes(quick, tmp_path):
    """A manifest without a setting added later (here depth_noise) equals one made at its default."""
    import shutil

    out, _ = quick
    ds = tmp_path / "ds"
    shutil.copytree(out / "dataset", ds)
    m = json.loads((ds / "manifest.json").read_text())
    del m["settings"]["scene"]["depth_noise"], m["settings"]["scene"]["noise_seed"]
    (ds / "manifest.json").write_text(json.dumps(m))
    listed = [(k, v["category"], v["split"]) for k, v in m["meshes"].items()]
    again = build_dataset(listed, ds, QUICK.data_config(), 1, scene_config=QUICK.scene_config())
    assert {k: v["seconds"] for k, v in again["meshes"].items()} == {k: v["seconds"] for k, v in m["meshes"].items()}
    with pytest.raises(InputError, match="other settings"):
        build_dataset(listed, ds, QUICK.data_config(), 1, scene_config=dataclasses.replace(QUICK.scene_config(), depth_noise="kinect"))


def test_a_dataset_from_before_the_accuracy_setting_reads_as_samples(quick, tmp_path):
    """``accuracy`` was added with ``samples`` and its default is now ``surface``: a manifest without
    it was made with the samples, so it resumes only under ``samples``."""
    import shutil

    out, _ = quick
    ds = tmp_path / "ds"
    shutil.copytree(out / "dataset", ds)
    m = json.loads((ds / "manifest.json").read_text())
    assert m["settings"]["scene"].pop("accuracy") == "surface"
    (ds / "manifest.json").write_text(json.dumps(m))
    assert stored_configs(read_manifest(ds))[1].accuracy == "samples"
    listed = [(k, v["category"], v["split"]) for k, v in m["meshes"].items()]
    with pytest.raises(InputError, match="other settings"):
        build_dataset(listed, ds, QUICK.data_config(), 1, scene_config=QUICK.scene_config())


def test_a_resumed_dataset_takes_the_splits_of_the_new_mesh_list(quick, tmp_path):
    """Growing the mesh list re-deals every n-th split; finished shards are reused with new splits."""
    import shutil

    out, _ = quick
    ds = tmp_path / "ds"
    shutil.copytree(out / "dataset", ds)
    m = json.loads((ds / "manifest.json").read_text())
    flipped = [(k, "renamed", "train" if v["split"] == "val" else "val") for k, v in m["meshes"].items()]
    again = build_dataset(flipped, ds, QUICK.data_config(), 1, scene_config=QUICK.scene_config())
    assert {k: (v["category"], v["split"]) for k, v in again["meshes"].items()} == {k: (c, s) for k, c, s in flipped}
    assert {k: v["seconds"] for k, v in again["meshes"].items()} == {k: v["seconds"] for k, v in m["meshes"].items()}
    assert read_manifest(ds)["meshes"] == again["meshes"]


def test_quick_recipe_with_accuracy_to_the_samples(tmp_path):
    import numpy as np

    assert QUICK.scene_config().accuracy == "surface"  # the default labels
    cfg = dataclasses.replace(QUICK, accuracy="samples")
    assert cfg.scene_config().accuracy == "samples"
    bundle = train_all(cfg, tmp_path, tmp_path / "vin.safetensors", command="test")
    manifest = read_manifest(tmp_path / "dataset")
    assert manifest["settings"]["scene"]["accuracy"] == "samples"
    assert stored_configs(manifest)[1].accuracy == "samples"
    assert bundle.meta["train_all"]["accuracy"] == "samples"
    assert np.isfinite(bundle.meta["log"][0]["train_loss"])


def test_channel_stats_are_those_of_the_concatenated_set_bit_for_bit():
    rng = np.random.default_rng(4)
    groups = [(rng.normal(0.3, 2.0, (int(rng.integers(1, 120)), 11, 8, 8))).astype(np.float16) for _ in range(40)]
    whole = np.concatenate(groups).astype(np.float32)
    mean, std = channel_stats(groups)
    assert mean.dtype == std.dtype == np.float32 and mean.shape == std.shape == (11,)
    assert np.array_equal(mean, whole.mean(axis=(0, 2, 3))) and np.array_equal(std, whole.std(axis=(0, 2, 3)))


def test_refeatured_dataset_replays_the_stored_states_and_fits_at_the_new_sizes(quick, tmp_path, monkeypatch):
    """benchmarks/refeature_dataset.py: the replay at the stored sizes gives the stored features bit
    for bit (F_pose too, also for a shard without it); at other sizes the labels are copied, the features are new, and a fit records them."""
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
    # A shard from before the data step stored F_pose gets the data step's F_pose bit for bit.
    old = tmp_path / "old.npz"
    np.savez_compressed(old, **{k: v for k, v in stored.items() if k != "pose"})
    assert np.array_equal(mod.replay((key, old, manifest["settings"], 128, 32))[0]["pose"], stored["pose"])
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


def test_a_vin_steered_rollout_follows_the_vin_plan_with_oracle_labels(quick, tmp_path):
    """``p_vin`` 1 (a DAgger round): every step is the steering VIN's pick from the same base views,
    each stage still stores every unvisited candidate's oracle RRI, and the first stage (before any
    step) is the unsteered dataset's bit for bit."""
    from nbvplan.mesh import load_mesh
    from nbvplan.policy import PlanState, base_views
    from nbvplan.scene import Scene
    from nbvplan.scoring import make_scorer
    from nbvplan.scoring.vin import VINScorer
    from nbvplan.training import _mesh_seed, rollout_mesh, steered_config

    out, _ = quick
    weights = out / "vin.safetensors"
    manifest = read_manifest(out / "dataset")
    path, entry = next(iter(manifest["meshes"].items()))
    config = steered_config(QUICK.data_config(), weights, p_vin=1.0, p_oracle=0.0, p_coverage=0.0)
    assert config.vin_sha256 and config.vin_weights == str(weights.resolve())
    data = rollout_mesh(path, config, QUICK.scene_config())
    stored = np.load(out / "dataset" / entry["shard"])
    first = data["group"] == 0
    for name in ("grid", "empty", "rri", "candidate"):
        assert np.array_equal(data[name][first], stored[name][stored["group"] == 0]), name

    scene = Scene(load_mesh(path), QUICK.scene_config())
    rng = np.random.default_rng(_mesh_seed(load_mesh(path).name, config.seed))
    state = PlanState.start(scene, base_views(scene, int(rng.integers(1 << 30))))
    vin, oracle = VINScorer(weights, device="cpu"), make_scorer("oracle")
    oracle.reset(scene, 0)
    for stage in range(config.stages):
        assert np.array_equal(data["rri"][data["group"] == stage], oracle.score(state)[~state.visited].astype(np.float32))
        if stage + 1 < config.stages:
            left = set(data["candidate"][data["group"] == stage]) - set(data["candidate"][data["group"] == stage + 1])
            pick = int(np.argmax(np.where(state.visited, -np.inf, vin.score(state))))
            assert left == {pick}
            state.add_view(pick)


def test_a_second_trajectory_extends_the_first_from_other_base_views(quick):
    """``trajectories`` 2: the first trajectory's stages are the one-trajectory dataset's bit for
    bit (the same random stream), the second adds as many stages from other base views."""
    from nbvplan.training import rollout_mesh

    out, _ = quick
    manifest = read_manifest(out / "dataset")
    path, entry = next(iter(manifest["meshes"].items()))
    config = QUICK.data_config()
    data = rollout_mesh(path, dataclasses.replace(config, trajectories=2), QUICK.scene_config())
    stored = np.load(out / "dataset" / entry["shard"])
    first = data["group"] < config.stages
    assert np.unique(data["group"]).tolist() == list(range(2 * config.stages))
    for name in ("grid", "empty", "base", "rri", "group", "candidate"):
        assert np.array_equal(data[name][first], stored[name]), name
    second = data["group"] == config.stages
    # Each trajectory starts from 2 base views; the second's are not the first's.
    assert set(data["base"][second]) == {2}
    start = set(range(QUICK.scene_config().shells.count))
    assert start - set(data["candidate"][second]) != start - set(stored["candidate"][stored["group"] == 0])


def test_bad_steering_settings(quick, tmp_path):
    from nbvplan.training import DataConfig, rollout_mesh, steered_config

    out, _ = quick
    with pytest.raises(InputError, match="--vin-weights"):
        steered_config(DataConfig(), None, 0.5, 0.25, 0.125)
    with pytest.raises(InputError, match="add up to at most 1"):
        steered_config(DataConfig(), out / "vin.safetensors", 0.5, 0.5, 0.25)
    for bad in (-0.1, float("nan")):
        with pytest.raises(InputError, match="at least 0"):
            steered_config(DataConfig(), out / "vin.safetensors", bad, 0.25, 0.25)
    with pytest.raises(InputError, match="do not exist"):
        steered_config(DataConfig(), tmp_path / "none.safetensors", 0.5, 0.25, 0.125)
    assert steered_config(DataConfig(), None, 0.0, 0.5, 0.25) == DataConfig()  # the default mix: no VIN named
    for key in ("stages", "trajectories"):
        with pytest.raises(InputError, match=f"--{key} 0: must be at least 1"):
            DataConfig(**{key: 0})
    config = dataclasses.replace(steered_config(QUICK.data_config(), out / "vin.safetensors", 1.0, 0.0, 0.0), vin_sha256="0" * 64)
    path = next(iter(read_manifest(out / "dataset")["meshes"]))
    with pytest.raises(InputError, match="SHA-256 differs"):
        rollout_mesh(path, config, QUICK.scene_config())


def test_a_steered_dataset_resumes_from_a_moved_copy_of_its_vin_and_refuses_another(quick, tmp_path):
    """The steering VIN is part of the dataset's settings by content: a copy elsewhere resumes
    without redoing a mesh, other weights are refused."""
    import shutil

    from nbvplan.training import steered_config

    out, _ = quick
    listed = [(k, v["category"], v["split"]) for k, v in read_manifest(out / "dataset")["meshes"].items()][:1]
    config = steered_config(QUICK.data_config(), out / "vin.safetensors", 0.5, 0.25, 0.125)
    first = build_dataset(listed, tmp_path / "ds", config, 1, scene_config=QUICK.scene_config())
    for name in ("vin.safetensors", "vin.json"):
        shutil.copy(out / name, tmp_path / name)
    moved = steered_config(QUICK.data_config(), tmp_path / "vin.safetensors", 0.5, 0.25, 0.125)
    again = build_dataset(listed, tmp_path / "ds", moved, 1, scene_config=QUICK.scene_config())
    assert again["meshes"] == first["meshes"] and again["settings"]["data"]["vin_weights"] == str((tmp_path / "vin.safetensors").resolve())
    meta = json.loads((tmp_path / "vin.json").read_text())
    (tmp_path / "vin.json").write_text(json.dumps({**meta, "command": "edited"}))  # the JSON counts too
    with pytest.raises(InputError, match="other settings"):
        build_dataset(listed, tmp_path / "ds", steered_config(QUICK.data_config(), tmp_path / "vin.safetensors", 0.5, 0.25, 0.125), 1, scene_config=QUICK.scene_config())
    from nbvplan.model import save_weights
    from nbvplan.training import FitConfig

    save_weights(fit(out / "dataset", config=FitConfig(epochs=1, seed=3)), tmp_path / "other.safetensors")
    with pytest.raises(InputError, match="other settings"):
        build_dataset(listed, tmp_path / "ds", steered_config(QUICK.data_config(), tmp_path / "other.safetensors", 0.5, 0.25, 0.125), 1, scene_config=QUICK.scene_config())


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


def test_several_datasets_fit_as_one(quick, tmp_path):
    """train fit A B pools the groups of A and B in that order: the dataset cut in two (its training
    mesh, its validation mesh) fits to the same weights as the whole, bit for bit; datasets that do
    not fit together are refused with the reason."""
    import torch

    from nbvplan.cli import app
    from nbvplan.training import FitConfig

    from .test_cli import runner

    out, _ = quick
    whole = out / "dataset"
    a = _sub_dataset(whole, tmp_path / "a", lambda k, e: e["split"] == "train")
    b = _sub_dataset(whole, tmp_path / "b", lambda k, e: e["split"] == "val")
    cfg = FitConfig(epochs=1)
    one, two = fit(whole, config=cfg), fit([a, b], config=cfg)
    assert all(torch.equal(v, two.model.state_dict()[k]) for k, v in one.model.state_dict().items())
    assert two.meta["labels"] == one.meta["labels"] and two.meta["validation"] == one.meta["validation"]
    assert [d["path"] for d in two.meta["data"]["datasets"]] == [str(a), str(b)] and "settings" not in two.meta["data"]
    assert {k: two.meta["data"][k] for k in ("train_samples", "val_samples", "train_meshes", "val_meshes")} == {
        k: one.meta["data"][k] for k in ("train_samples", "val_samples", "train_meshes", "val_meshes")}
    from nbvplan.model import VINConfig

    pair = fit([a, b], VINConfig(members=2), cfg)  # an ensemble too: each member's fit pools the datasets
    assert all(torch.equal(v, pair.model.state_dict()[k]) for k, v in fit(whole, VINConfig(members=2), cfg).model.state_dict().items())
    # The same mesh in two datasets counts twice (DAgger's aggregate): twice the training groups.
    twice = fit([whole, a], config=cfg)
    assert twice.meta["data"]["train_samples"] == 2 * one.meta["data"]["train_samples"] and twice.meta["data"]["train_meshes"] == 1
    # Refused: a mesh validated in one dataset and trained on in the other, other feature settings,
    # a dataset named twice.
    flipped = _sub_dataset(whole, tmp_path / "flip", edit=lambda m: [e.update(split="train") for e in m["meshes"].values()])
    coarse = _sub_dataset(whole, tmp_path / "coarse", edit=lambda m: m["settings"]["data"]["features"].update(grid=16))
    other_gt = _sub_dataset(whole, tmp_path / "gt", edit=lambda m: m["settings"]["scene"].update(gt_max_points=1000))
    for datasets, msg in (([whole, flipped], "is train (houses) in dataset"), ([whole, coarse], "other feature settings"),
                          ([whole, other_gt], "other scene settings"), ([a, a], "named twice")):
        with pytest.raises(InputError, match=re.escape(msg)):
            fit(datasets, config=cfg)
        r = runner.invoke(app, ["train", "fit", *map(str, datasets), "--epochs", "1", "--out", str(tmp_path / "w.safetensors")])
        assert r.exit_code == 2 and msg in r.stderr and len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "w.safetensors").exists()
    r = runner.invoke(app, ["train", "fit", str(a), str(b), "--epochs", "1", "--out", str(tmp_path / "w.safetensors")])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "w.json").read_text())["data"]["datasets"][1]["path"] == str(b)


def test_shards_store_f_pose_of_each_stage(quick):
    """Each stage's F_pose is that of its unvisited candidates against the views captured so far."""
    from nbvplan.features import pose_features
    from nbvplan.mesh import load_mesh
    from nbvplan.scene import Scene

    out, _ = quick
    manifest = read_manifest(out / "dataset")
    path, entry = next(iter(manifest["meshes"].items()))
    stored = np.load(out / "dataset" / entry["shard"])
    scene = Scene(load_mesh(path), QUICK.scene_config())
    pos = scene.candidates.positions
    for g in np.unique(stored["group"]):
        rows = stored["group"] == g
        keep = stored["candidate"][rows].astype(np.int64)
        visited = np.setdiff1d(np.arange(len(pos)), keep)
        assert len(visited) == stored["base"][rows][0]
        assert np.allclose(stored["pose"][rows], pose_features(pos[keep], pos[visited], scene.center, scene.radius), atol=1e-6)


def test_a_pose_fit_plans_and_needs_a_dataset_with_f_pose(quick, tmp_path):
    """``train fit --pose`` records F_pose in the model config and ``plan`` scores with it; a
    dataset from before shards stored F_pose is refused for it in one line, and still fits without."""
    import shutil

    from typer.testing import CliRunner

    from nbvplan.cli import app
    from nbvplan.features import POSE_FEATURES

    out, _ = quick
    runner = CliRunner()
    w = tmp_path / "pose.safetensors"
    r = runner.invoke(app, ["train", "fit", str(out / "dataset"), "--out", str(w), "--epochs", "1", "--pose"])
    assert r.exit_code == 0, r.output
    assert json.loads(w.with_suffix(".json").read_text())["model"]["pose"] == POSE_FEATURES
    mesh = next(iter(read_manifest(out / "dataset")["meshes"]))
    small = ["--width", "64", "--height", "64", "--candidates", "24", "--quiet"]
    r = runner.invoke(app, ["plan", mesh, "--weights", str(w), "--max-views", "4", "--out", str(tmp_path / "plan"), *small])
    assert r.exit_code == 0, r.output
    assert len(json.loads((tmp_path / "plan" / "report.json").read_text())["steps"]) == 4
    old = tmp_path / "old"
    shutil.copytree(out / "dataset", old)
    for shard in (old / "shards").glob("*.npz"):
        data = dict(np.load(shard))
        del data["pose"]
        np.savez_compressed(shard, **data)
    r = runner.invoke(app, ["train", "fit", str(old), "--out", str(tmp_path / "x.safetensors"), "--pose"])
    assert r.exit_code == 2 and "no pose features" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.safetensors").exists()
    r = runner.invoke(app, ["train", "fit", str(old), "--out", str(tmp_path / "x.safetensors"), "--epochs", "1"])
    assert r.exit_code == 0, r.output


def test_rebuild_compares_a_shard_from_before_f_pose_without_it(quick, tmp_path, monkeypatch, capsys):
    """benchmarks/rebuild_dataset.py: a shard stored without F_pose counts as identical when every
    array it has is, and is reported as such; a changed array is still caught."""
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
    del data["pose"]
    np.savez_compressed(shard, **data)
    monkeypatch.setattr(sys, "argv", ["rebuild_dataset.py", str(old), "--out", str(tmp_path / "a"), "--workers", "1", key])
    mod.main()
    assert "identical shards 1/1 (1 stored without F_pose, compared without it)" in capsys.readouterr().out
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
            assert all(np.array_equal(a[k], b[k]) for k in ("grid", "empty", "pose", "base", "rri"))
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
    """``benchmarks/free_space.py``: with nothing captured every ray through the ball is unknown all
    along; a candidate that was captured sees no unknown space in front of the surface (it looked
    through all of it; with the carved grid, up to the cells its surface cuts), others do; the maps
    are shares in [0, 1] with unknown <= visible."""
    from .conftest import benchmark_module
    from nbvplan.policy import PlanState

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
    """``benchmarks/free_space.py``'s :class:`CarvedSpace`: a view is carved once (an update with
    no new view changes nothing), carving only adds free space, the grid carved view by view with
    one cloud equals one carved with all views at once, and its maps follow the exact method's."""
    from .conftest import benchmark_module
    from nbvplan.policy import PlanState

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
    from nbvplan.features import FeatureConfig
    from nbvplan.training import candidate_features

    hit = candidate_features(state, FeatureConfig(raster=32, grid=8), cell_depth=True).cell_depth
    at = fs.FreeSpaceConfig(rays=8, samples=16, depth_raster=64, carve="grid", cells=96, surface="features")
    fast = fs.free_space_maps(pts, vox, captured, cs.poses, cs.intrinsics, scene.center, scene.radius, at, hit=hit)
    assert fast.shape == grid.shape and np.all((fast >= 0) & (fast <= 1)) and np.all(fast[:, 0] <= fast[:, 1] + 1e-6)
    for ch in (0, 1):
        assert np.abs(fast[:, ch] - grid[:, ch]).mean() < 0.02 and np.corrcoef(fast[:, ch].ravel(), grid[:, ch].ravel())[0, 1] > 0.98
    with pytest.raises(ValueError, match="needs hit"):
        fs.free_space_maps(pts, vox, captured, cs.poses, cs.intrinsics, scene.center, scene.radius, at)


def test_free_space_ab_datasets_hold_the_same_rows_with_and_without_the_maps(quick, tmp_path, capsys):
    """``benchmarks/free_space.py``: both arms hold the source's rows at the stages named, the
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
            assert all(np.array_equal(w[k], p[k]) and np.array_equal(w[k], e[k]) for k in ("empty", "pose", "base", "rri"))
            assert np.array_equal(w["grid"], p["grid"]) and np.array_equal(e["grid"][:, :11], w["grid"])
            assert e["grid"].shape[1] == 13 and np.all((e["grid"][:, 11:] >= 0) & (e["grid"][:, 11:] <= 1))
    assert fs.main(argv) == 0
    assert "0 meshes replayed" in capsys.readouterr().out

    # nbvplan train fit reads the channel count from the dataset: a 13-channel VIN here, which
    # the planner refuses; datasets of other channel counts are not fitted together
    from typer.testing import CliRunner

    from nbvplan.cli import app
    from nbvplan.model import load_weights
    from nbvplan.training import FitConfig, dataset_channels, open_datasets

    assert dataset_channels(open_datasets(tmp_path / "ab" / "with")) == 13 and dataset_channels(open_datasets(source)) == 11
    runner = CliRunner()
    w13 = tmp_path / "w13.safetensors"
    r = runner.invoke(app, ["train", "fit", str(tmp_path / "ab" / "with"), "--epochs", "1", "--out", str(w13)])
    assert r.exit_code == 0, r.output
    assert load_weights(w13, channels=None).config.in_channels == 13
    with pytest.raises(InputError, match="expect 13 feature channels"):
        load_weights(w13)
    r = runner.invoke(app, ["train", "fit", str(tmp_path / "ab" / "with"), str(tmp_path / "ab" / "without"), "--epochs", "1", "--out", str(tmp_path / "mix.safetensors")])
    assert r.exit_code == 2 and "feature channels" in r.stderr and len(r.stderr.strip().splitlines()) == 1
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
    assert load_weights(weights13, channels=None).config.in_channels == 13
    # 13-channel VINs stack among themselves (benchmarks/stack_weights.py), not with 11-channel ones
    stack = benchmark_module("stack_weights")
    assert stack.stack([weights13, w13], tmp_path / "s13.safetensors") == 2
    assert load_weights(tmp_path / "s13.safetensors", channels=None).config.in_channels == 13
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
    from nbvplan.policy import PlanState
    from nbvplan.scene import Scene

    scorer = fs.MapsVINScorer([load_weights(out / "vin.safetensors"), load_weights(weights13, channels=None)])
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
    """``benchmarks/head_probe.py``: a row per input of the head, each stage's share of the best RRI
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


def test_classes_sets_the_label_bins_and_the_coral_outputs_and_plans(quick, tmp_path):
    """``train fit --classes K`` cuts the labels into K equal-frequency classes (K-1 edges), builds a
    CORAL layer of K-1 logits, records K in the model config and plans with it; K < 2 is refused."""
    from typer.testing import CliRunner

    from nbvplan.cli import app
    from nbvplan.model import load_weights
    from nbvplan.training import LabelBinning, open_datasets, load_groups

    out, _ = quick
    runner = CliRunner()
    w = tmp_path / "k30.safetensors"
    r = runner.invoke(app, ["train", "fit", str(out / "dataset"), "--out", str(w), "--epochs", "1", "--classes", "30"])
    assert r.exit_code == 0, r.output
    meta = json.loads(w.with_suffix(".json").read_text())
    assert meta["model"]["classes"] == 30 and len(meta["labels"]["edges"]) == 29
    train = load_groups(open_datasets(out / "dataset"), "train")
    rri = np.concatenate([g["rri"] for g in train])
    stage = np.concatenate([g["base"] for g in train])
    binning = LabelBinning.fit(rri, stage, 30)
    np.testing.assert_array_equal(binning.edges, meta["labels"]["edges"])
    counts = np.bincount(binning.labels(rri, stage), minlength=30)
    assert len(counts) == 30 and counts.min() >= len(rri) // 30 - 2 and counts.max() <= len(rri) // 30 + 3
    bundle = load_weights(w)
    assert bundle.model.coral.bias.shape == (29,)
    mesh = next(iter(read_manifest(out / "dataset")["meshes"]))
    small = ["--width", "64", "--height", "64", "--candidates", "24", "--quiet"]
    r = runner.invoke(app, ["plan", mesh, "--weights", str(w), "--max-views", "3", "--out", str(tmp_path / "plan"), *small])
    assert r.exit_code == 0, r.output
    for cmd in (["train", "fit", str(out / "dataset"), "--out", str(tmp_path / "x.safetensors")], ["train", "all", "--quick", "--out", str(tmp_path / "t"), "--weights", str(tmp_path / "x.safetensors")]):
        r = runner.invoke(app, [*cmd, "--classes", "1"])
        assert r.exit_code == 2 and "--classes 1" in r.stderr and len(r.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "x.safetensors").exists()


def test_label_ceiling_is_the_mean_gain_of_the_top_class_over_the_best():
    from .conftest import benchmark_module
    from nbvplan.training import LabelBinning

    ceiling = benchmark_module("label_ceiling")
    # Labels by view: each decision is cut into K equal-frequency classes of its own candidates.
    rri = np.array([1.0, 0.5, 0.2, 0.1, 0.0, -0.1])
    two = LabelBinning.fit(rri, np.full(6, 3), 3, "view")  # top class: the 2 best of 6
    table = ceiling.top_class_share([(rri, 3)], two)
    assert table == {3: (0.75, 2.0)}  # (1.0 + 0.5) / 2 over 1.0
    six = LabelBinning.fit(rri, np.full(6, 3), 6, "view")  # every candidate its own class
    assert ceiling.top_class_share([(rri, 3), (rri * 2, 4)], six) == {3: (1.0, 1.0), 4: (1.0, 1.0)}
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


def test_fit_takes_weight_decay_and_dropout_and_records_them(quick, tmp_path):
    """``train fit --weight-decay --dropout``: both reach the fit (other weights than the defaults'),
    are recorded in the JSON, and the weights load and plan like any other."""
    import torch
    from typer.testing import CliRunner

    from nbvplan.cli import app
    from nbvplan.model import load_weights

    out, _ = quick
    runner = CliRunner()
    states = {}
    for name, opts in (("plain", []), ("wd", ["--weight-decay", "0.5"]), ("dp", ["--dropout", "0.3"])):
        w = tmp_path / f"{name}.safetensors"
        r = runner.invoke(app, ["train", "fit", str(out / "dataset"), "--out", str(w), "--epochs", "1", *opts])
        assert r.exit_code == 0, r.output
        meta = json.loads(w.with_suffix(".json").read_text())
        assert meta["fit"]["weight_decay"] == (0.5 if name == "wd" else 1e-2)
        assert meta["model"]["dropout"] == (0.3 if name == "dp" else 0.0)
        states[name] = load_weights(w).model.state_dict()
    for name in ("wd", "dp"):
        assert not torch.equal(states[name]["coral.weight.weight"], states["plain"]["coral.weight.weight"])


def test_split_share_matches_the_fit_log_on_the_validation_split(quick, tmp_path, capsys):
    """``benchmarks/split_share.py``: pooled over categories, its validation shares are the fit's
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
