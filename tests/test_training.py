import dataclasses
import json
import shutil

import numpy as np
import pytest

from nbvplan.dataset import build_dataset, load_split, read_manifest, stored_configs
from nbvplan.errors import InputError
from nbvplan.training import TrainAllConfig, channel_stats, fit, train_all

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
    # The validation figures are those of the written weights on the validation split, recomputed here.
    from scipy.stats import spearmanr

    from nbvplan.model import load_weights, score_features

    back = load_weights(out / "vin.safetensors")
    rhos, shares = [], []
    for g in load_split(out / "dataset", read_manifest(out / "dataset"), "val"):
        score = score_features(back, g["grid"].astype(np.float32), g["empty"], float(g["base"][0]))
        rhos.append(spearmanr(score, g["rri"]).statistic)
        if g["rri"].max() > 0:
            shares.append(g["rri"][int(np.argmax(score))] / g["rri"].max())
    assert meta["validation"]["spearman"] == pytest.approx(np.nanmean(rhos), abs=1e-6)
    assert meta["validation"]["top1_rri_share"] == pytest.approx(np.mean(shares), abs=1e-6)
    assert set(meta["validation"]["top1_rri_share_by_stage"]) <= set(meta["validation"]["spearman_by_stage"])


def test_validating_only_after_the_last_epoch_gives_the_same_weights(quick):
    import torch

    from nbvplan.training import FitConfig

    out, _ = quick
    every, last = (fit(out / "dataset", config=FitConfig(epochs=3, val_every=n)) for n in (1, 0))
    assert all(torch.equal(v, last.model.state_dict()[k]) for k, v in every.model.state_dict().items())
    assert [e["val"] is not None for e in every.meta["log"]] == [True, True, True]
    assert [e["val"] is not None for e in last.meta["log"]] == [False, False, True]
    assert last.meta["validation"] == every.meta["validation"]
    second = fit(out / "dataset", config=FitConfig(epochs=3, val_every=2))
    assert [e["val"] is not None for e in second.meta["log"]] == [False, True, True]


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


def test_a_member_of_its_own_stage_is_the_fit_of_that_stage_alone(quick, tmp_path):
    """FitConfig.stages fits the decisions of those stages only, as a fit of a dataset cut to them
    would (bit for bit: labels' bins, input statistics, weights); an ensemble member with stages of
    its own is that fit with its seed, and the ensemble's validation scores each stage by the
    members that decide it."""
    import torch

    from nbvplan.io import write_json_atomic, write_npz_atomic
    from nbvplan.model import VINConfig, networks
    from nbvplan.training import FitConfig

    out, _ = quick
    manifest = read_manifest(out / "dataset")
    cut = tmp_path / "cut"
    for entry in manifest["meshes"].values():
        with np.load(out / "dataset" / entry["shard"]) as d:
            keep = d["base"] == 2
            write_npz_atomic(cut / entry["shard"], {k: d[k][keep] for k in d.files})
    write_json_atomic(cut / "manifest.json", manifest)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        alone = fit(out / "dataset", config=FitConfig(epochs=1, seed=6, stages=(2,), stage_weights=((2, 3.0),)))
        on_cut = fit(cut, config=FitConfig(epochs=1, seed=6))
    finally:
        torch.set_num_threads(threads)
    assert alone.meta["labels"] == on_cut.meta["labels"] and list(alone.meta["labels"]["stats"]) == ["2"]
    assert all(torch.equal(v, on_cut.model.state_dict()[k]) for k, v in alone.model.state_dict().items())
    assert list(alone.meta["validation"]["spearman_by_stage"]) == ["2"] and alone.meta["fit"]["stage_weights"] == ()
    cfg = VINConfig(members=2, member_stages=((), (2,)))
    two = fit(out / "dataset", cfg, FitConfig(epochs=1, seed=5), workers=2)
    assert all(torch.equal(v, networks(two.model)[1].state_dict()[k]) for k, v in alone.model.state_dict().items())
    assert two.meta["fit"]["member_stages"] == [[], [2]] and two.meta["member_labels"][1] == alone.meta["labels"]
    assert two.meta["validation"]["top1_rri_share_by_stage"]["2"] == alone.meta["validation"]["top1_rri_share_by_stage"]["2"]
    with pytest.raises(InputError, match="no training decisions at stages"):
        fit(out / "dataset", config=FitConfig(epochs=1, stages=(40,)))


def test_dataset_resumes_without_redoing_meshes(quick):
    out, _ = quick
    manifest = read_manifest(out / "dataset")
    before = {k: v["seconds"] for k, v in manifest["meshes"].items()}
    listed = [(k, v["category"], v["split"]) for k, v in manifest["meshes"].items()]
    from nbvplan.dataset import DataConfig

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


def test_a_dataset_with_settings_removed_since_resumes_only_at_their_neutral_values(quick, tmp_path):
    """A manifest that records a setting nbvplan no longer has (one trajectory, no steering VIN)
    resumes as one made today; a dataset made with another value of it is refused by name."""
    import shutil

    out, _ = quick
    ds = tmp_path / "ds"
    shutil.copytree(out / "dataset", ds)
    m = json.loads((ds / "manifest.json").read_text())
    m["settings"]["data"] |= {"trajectories": 1, "p_vin": 0.0, "vin_weights": None, "vin_sha256": None}
    (ds / "manifest.json").write_text(json.dumps(m))
    listed = [(k, v["category"], v["split"]) for k, v in m["meshes"].items()]
    again = build_dataset(listed, ds, QUICK.data_config(), 1, scene_config=QUICK.scene_config())
    assert {k: v["seconds"] for k, v in again["meshes"].items()} == {k: v["seconds"] for k, v in m["meshes"].items()}
    assert stored_configs(m)[0] == QUICK.data_config()
    m["settings"]["data"]["trajectories"] = 2
    (ds / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(InputError, match="made with trajectories = 2, a setting this nbvplan no longer has"):
        build_dataset(listed, ds, QUICK.data_config(), 1, scene_config=QUICK.scene_config())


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


def test_classes_sets_the_label_bins_and_the_coral_outputs_and_plans(quick, tmp_path):
    """``train fit --classes K`` cuts the labels into K equal-frequency classes (K-1 edges), builds a
    CORAL layer of K-1 logits, records K in the model config and plans with it; K < 2 is refused."""
    from typer.testing import CliRunner

    from nbvplan.cli import app
    from nbvplan.dataset import LabelBinning, read_manifest
    from nbvplan.model import load_weights

    out, _ = quick
    runner = CliRunner()
    w = tmp_path / "k30.safetensors"
    r = runner.invoke(app, ["train", "fit", str(out / "dataset"), "--out", str(w), "--epochs", "1", "--classes", "30"])
    assert r.exit_code == 0, r.output
    meta = json.loads(w.with_suffix(".json").read_text())
    assert meta["model"]["classes"] == 30 and len(meta["labels"]["edges"]) == 29
    train = load_split(out / "dataset", read_manifest(out / "dataset"), "train")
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


def _split_off(source, out, keep, stages=None):
    """A dataset at ``out`` of the meshes of ``source`` that ``keep(entry)`` picks, its shards
    copied (cut to the first ``stages`` groups and its manifest saying so, when given)."""
    from nbvplan.io import write_json_atomic, write_npz_atomic

    manifest = read_manifest(source)
    meshes = {k: e for k, e in manifest["meshes"].items() if keep(e)}
    for entry in meshes.values():
        with np.load(source / entry["shard"]) as d:
            rows = d["group"] < (stages if stages is not None else 1 << 30)
            write_npz_atomic(out / entry["shard"], {k: d[k][rows] for k in d.files})
    settings = json.loads(json.dumps(manifest["settings"]))
    if stages is not None:
        settings["data"]["stages"] = stages
    write_json_atomic(out / "manifest.json", dict(manifest, settings=settings, meshes=meshes))
    return out


def test_several_datasets_fit_as_the_one_that_holds_their_meshes(quick, tmp_path):
    """train fit A B reads the union of A's and B's meshes, bit for bit the fit of one dataset
    holding both; datasets recorded to fewer stages join, other settings or a mesh in two do not."""
    import torch

    from nbvplan.dataset import read_datasets
    from nbvplan.training import FitConfig

    out, _ = quick
    whole = out / "dataset"
    a = _split_off(whole, tmp_path / "a", lambda e: e["split"] == "train")
    b = _split_off(whole, tmp_path / "b", lambda e: e["split"] == "val")
    both = read_datasets([a, b])
    assert both["sources"] == [str(a), str(b)] and set(both["meshes"]) == set(read_manifest(whole)["meshes"])
    assert [g["mesh"] for g in load_split(tmp_path, both, "train")] == [g["mesh"] for g in load_split(whole, read_manifest(whole), "train")]
    one = fit(whole, config=FitConfig(epochs=1, seed=3))
    two = fit([a, b], config=FitConfig(epochs=1, seed=3))
    assert all(torch.equal(v, two.model.state_dict()[k]) for k, v in one.model.state_dict().items())
    assert two.meta["validation"] == one.meta["validation"] and two.meta["data"]["sources"] == [str(a), str(b)]
    short = _split_off(whole, tmp_path / "short", lambda e: e["split"] == "val", stages=2)
    assert read_datasets([a, short])["settings"]["data"]["stages"] == read_manifest(whole)["settings"]["data"]["stages"]
    other = _split_off(whole, tmp_path / "other", lambda e: e["split"] == "val")
    manifest = read_manifest(other)
    manifest["settings"]["data"]["p_oracle"] = 0.25
    (other / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(InputError, match="other settings"):
        read_datasets([a, other])
    with pytest.raises(InputError, match="in two of the datasets"):
        read_datasets([a, whole])


def test_data_of_another_capture_fits_beside_the_noise_free_data(quick, tmp_path):
    """A dataset rolled out under depth noise at another scale joins the noise-free one: its meshes
    go by their capture's name beside the same meshes' noise-free data, its labels differ from
    theirs, and the fit records both captures; a mesh in two splits or twice in one capture does not."""
    from nbvplan.dataset import DataConfig, mesh_key, mesh_path, read_datasets
    from nbvplan.training import FitConfig

    out, _ = quick
    whole = out / "dataset"
    clean = read_manifest(whole)
    listed = [(k, e["category"], e["split"]) for k, e in sorted(clean["meshes"].items())]
    scene = dataclasses.replace(QUICK.scene_config(), depth_noise="realsense")
    noisy = tmp_path / "noisy"
    build_dataset(listed, noisy, DataConfig(stages=3, scale_to=1.5), 1, None, scene)
    assert read_manifest(noisy)["settings"]["data"]["scale_to"] == 1.5
    both = read_datasets([whole, noisy])
    capture = {"depth_noise": "realsense", "noise_seed": 0, "scale_to": 1.5}
    named = {mesh_key(k, capture): k for k in clean["meshes"]}
    assert set(both["meshes"]) == set(clean["meshes"]) | set(named)
    assert all(mesh_path(n) == k and n != k and "realsense" in n and "1.5 m" in n for n, k in named.items())
    assert both["captures"] == [{"depth_noise": "none", "noise_seed": 0, "scale_to": None}, capture]
    groups = {g["mesh"]: g for g in load_split(tmp_path, both, "train")}
    for n, k in named.items():
        if clean["meshes"][k]["split"] == "train":
            assert not np.array_equal(groups[n]["rri"], groups[k]["rri"])
    bundle = fit([whole, noisy], config=FitConfig(epochs=1))
    assert bundle.meta["data"]["captures"] == both["captures"] and set(bundle.meta["data"]["meshes"]) == set(both["meshes"])
    assert "captures" not in read_datasets([whole])
    with pytest.raises(InputError, match="in two of the datasets"):
        read_datasets([noisy, noisy])
    swapped = tmp_path / "swapped"
    shutil.copytree(noisy, swapped)
    m = read_manifest(swapped)
    for e in m["meshes"].values():
        e["split"] = "val" if e["split"] == "train" else "train"
    m["settings"]["scene"]["noise_seed"] = 1
    (swapped / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(InputError, match="split"):
        read_datasets([whole, swapped])


def test_a_rollout_to_fewer_stages_is_the_first_decisions_of_a_longer_one(quick):
    """What lets datasets of other --stages join: the rows of the first stages do not depend on how
    many stages follow."""
    from nbvplan.dataset import DataConfig, rollout_mesh

    out, _ = quick
    mesh = sorted((out / "houses").glob("*.obj"))[0]
    short = rollout_mesh(str(mesh), DataConfig(stages=2), QUICK.scene_config())
    long = rollout_mesh(str(mesh), DataConfig(stages=3), QUICK.scene_config())
    rows = long["group"] < 2
    assert rows.sum() < len(rows)
    for k, v in short.items():
        assert np.array_equal(v, long[k][rows]), k


def test_members_added_to_weights_keep_them_and_fit_only_the_new_ones(quick, tmp_path):
    """fit(..., beside=W) keeps W's members bit for bit and adds the new ones after them, member k
    of the whole ensemble with seed + k; the result records W and scores each stage with the
    members that decide it."""
    import torch

    from nbvplan.io import file_digest
    from nbvplan.model import VINConfig, load_weights, networks
    from nbvplan.training import FitConfig

    out, _ = quick
    w = out / "vin.safetensors"
    kept = load_weights(w)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        alone = fit(out / "dataset", config=FitConfig(epochs=1, seed=6, stages=(2,)))
    finally:
        torch.set_num_threads(threads)
    grown = fit(out / "dataset", VINConfig(members=2, member_stages=((), (2,))), FitConfig(epochs=1, seed=5), beside=w)
    first, added = networks(grown.model)
    assert all(torch.equal(v, first.state_dict()[k]) for k, v in kept.model.state_dict().items())
    assert all(torch.equal(v, added.state_dict()[k]) for k, v in alone.model.state_dict().items())
    assert grown.config.members == 2 and grown.config.member_stages == ((), (2,))
    assert grown.meta["fit"]["member_seeds"] == [6] and [e["member"] for e in grown.meta["log"]] == [1]
    assert grown.meta["added_to"]["sha256"] == file_digest(w).hex() and grown.meta["added_to"]["members"] == 1
    assert grown.meta["member_labels"] == [kept.meta["labels"], alone.meta["labels"]]
    by_stage = grown.meta["validation"]["top1_rri_share_by_stage"]
    assert by_stage["2"] == alone.meta["validation"]["top1_rri_share_by_stage"]["2"]
    listed = {k: {"category": e["category"], "split": e["split"]} for k, e in read_manifest(out / "dataset")["meshes"].items()}
    assert alone.meta["data"]["meshes"] == listed and grown.meta["data"]["meshes"] == listed
    # the kept members' meshes stay listed beside the dataset's
    other = tmp_path / "other.safetensors"
    shutil.copyfile(w, other)
    meta = json.loads(w.with_suffix(".json").read_text())
    meta["data"]["meshes"] = {"elsewhere/a.obj": {"category": "x", "split": "train"}}
    other.with_suffix(".json").write_text(json.dumps(meta))
    wider = fit(out / "dataset", VINConfig(members=2, member_stages=((), (2,))), FitConfig(epochs=1, seed=5), beside=other)
    assert wider.meta["data"]["meshes"] == dict(sorted(({"elsewhere/a.obj": {"category": "x", "split": "train"}} | listed).items()))
    # a mesh the kept members validated on is not trained on by the added ones, nor the other way round
    meta["data"]["meshes"] = {k: dict(e, split="val" if e["split"] == "train" else "train") for k, e in listed.items()}
    other.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="split of the weights"):
        fit(out / "dataset", VINConfig(members=2, member_stages=((), (2,))), FitConfig(epochs=1, seed=5), beside=other)
    with pytest.raises(InputError, match="other network sizes"):
        fit(out / "dataset", VINConfig(members=2, hidden=16, member_stages=((), (2,))), FitConfig(epochs=1), beside=w)
    with pytest.raises(InputError, match="must start with the 1 members"):
        fit(out / "dataset", VINConfig(members=2, member_stages=((2,), ())), FitConfig(epochs=1), beside=w)


def test_a_fit_on_remaining_error_labels_records_them_and_validates_on_the_rri(quick):
    """FitConfig(labels="remaining") bins the remaining error within each decision; the JSON says
    so, and the validation figures still read the oracle's RRI."""
    from nbvplan.dataset import LabelBinning
    from nbvplan.training import FitConfig

    out, _ = quick
    rem = fit(out / "dataset", config=FitConfig(epochs=1, labels="remaining"))
    assert rem.meta["labels"]["target"] == "remaining" and rem.meta["fit"]["labels"] == "remaining"
    train = load_split(out / "dataset", read_manifest(out / "dataset"), "train")
    assert rem.meta["labels"] == LabelBinning.from_groups(train, 15, "remaining").to_dict()
    assert 0 < rem.meta["validation"]["top1_rri_share"] <= 1
    with pytest.raises(InputError, match="not one of"):
        fit(out / "dataset", config=FitConfig(epochs=1, labels="ranks"))
