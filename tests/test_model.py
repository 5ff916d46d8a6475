import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from nbvplan.dataset import LabelBinning
from nbvplan.errors import InputError
from nbvplan.features import FeatureConfig
from nbvplan.model import (
    VINBundle,
    VINConfig,
    build_model,
    coral_loss,
    expected_rank,
    load_weights,
    networks,
    save_weights,
    score_features,
)

SMALL = VINConfig(hidden=8, embed=16, mlp_hidden=16, classes=5)


def test_coral_loss_by_hand_and_expected_rank():
    zero = torch.zeros(3, 4)
    assert float(coral_loss(zero, torch.tensor([0, 2, 4]))) == pytest.approx(4 * math.log(2))
    labels = torch.tensor([0, 1, 3, 4])
    k = torch.arange(4)
    perfect = torch.where(labels[:, None] > k[None, :], 20.0, -20.0)
    assert float(coral_loss(perfect, labels)) < 1e-6
    assert torch.allclose(expected_rank(perfect), labels.float(), atol=1e-6)
    # Misranking far is worse than misranking near.
    near = torch.where(torch.tensor([[1]]) > k[None, :], 20.0, -20.0)
    far = torch.where(torch.tensor([[4]]) > k[None, :], 20.0, -20.0)
    assert float(coral_loss(near, torch.tensor([0]))) < float(coral_loss(far, torch.tensor([0])))


def test_labels_are_equal_frequency_and_stage_normalised():
    rng = np.random.default_rng(0)
    x = rng.gamma(2.0, size=3000)
    rri = np.concatenate([x * 0.3, x * 0.003])  # early stage large, late stage small improvements
    stage = np.concatenate([np.full(3000, 2), np.full(3000, 8)])
    b = LabelBinning.fit(rri, stage, classes=15)
    lab = b.labels(rri, stage)
    counts = np.bincount(lab, minlength=15)
    assert counts.min() > 0.9 * len(rri) / 15 and counts.max() < 1.1 * len(rri) / 15
    # The same relative standing gives the same class at either stage.
    assert np.array_equal(lab[:3000], lab[3000:])
    assert np.all(np.diff(b.edges) > 0)
    back = LabelBinning.from_dict(json.loads(json.dumps(b.to_dict())))
    assert np.array_equal(back.labels(rri, stage), lab)


def test_remaining_labels_rank_each_decision_by_its_remaining_error_against_the_best():
    """--labels remaining: a decision whose remaining errors are another's times a constant gets
    the same classes (where the RRI's labels split them), every decision's best is in the top
    class, and within a decision a higher RRI never gets a lower class."""
    rng = np.random.default_rng(1)
    far = [rng.uniform(0.0, 0.9, size=60) for _ in range(40)]  # decisions whose best gains up to 0.9
    near = [1.0 - (1.0 - r) * 0.1 for r in far]  # the same decisions with a tenth of the error left
    groups = [{"rri": r, "base": np.full(len(r), 2)} for r in far + near]
    b = LabelBinning.from_groups(groups, classes=15, target="remaining")
    rri_b = LabelBinning.from_groups(groups, classes=15)
    for f, n in zip(far, near):
        lf, ln = b.labels(f, np.full(60, 2)), b.labels(n, np.full(60, 2))
        assert np.array_equal(lf, ln) and lf[np.argmax(f)] == 14
        order = np.argsort(f)
        assert np.all(np.diff(lf[order]) >= 0)
    assert not np.array_equal(rri_b.labels(far[0], np.full(60, 2)), rri_b.labels(near[0], np.full(60, 2)))
    back = LabelBinning.from_dict(json.loads(json.dumps(b.to_dict())))
    assert back.target == "remaining" and np.array_equal(back.labels(near[3], np.full(60, 2)), b.labels(near[3], np.full(60, 2)))
    assert "target" not in rri_b.to_dict()  # the RRI's labels are stored as before
    with pytest.raises(InputError, match="not made by this nbvplan"):
        LabelBinning.from_dict(dict(b.to_dict(), target="ranks"))


def _bundle():
    torch.manual_seed(0)
    return VINBundle(build_model(SMALL), SMALL, FeatureConfig(32, 8), {"labels": {"stats": {}, "edges": []}})


def test_weights_round_trip(tmp_path):
    b = _bundle()
    save_weights(b, tmp_path / "vin.safetensors")
    assert (tmp_path / "vin.json").is_file()
    back = load_weights(tmp_path / "vin.safetensors")
    grid = np.random.default_rng(1).normal(size=(6, 11, 8, 8)).astype(np.float32)
    empty = np.random.default_rng(2).uniform(size=(6, 2)).astype(np.float32)
    b.model.eval()
    assert np.allclose(score_features(b, grid, empty, 3.0), score_features(back, grid, empty, 3.0))
    assert back.features == FeatureConfig(32, 8) and back.config == SMALL


def test_a_failed_weights_write_leaves_the_old_pair(tmp_path, monkeypatch):
    import safetensors.torch

    p = tmp_path / "vin.safetensors"
    save_weights(_bundle(), p)
    before = (p.read_bytes(), p.with_suffix(".json").read_bytes())

    def broken(state, filename, metadata=None):
        open(filename, "wb").write(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(safetensors.torch, "save_file", broken)
    with pytest.raises(OSError, match="disk full"):
        save_weights(_bundle(), p)
    assert (p.read_bytes(), p.with_suffix(".json").read_bytes()) == before
    assert sorted(q.name for q in tmp_path.iterdir()) == ["vin.json", "vin.safetensors"]


def test_bad_weights_are_refused_clearly(tmp_path):
    with pytest.raises(InputError, match="do not exist"):
        load_weights(tmp_path / "none.safetensors")
    b = _bundle()
    p = tmp_path / "vin.safetensors"
    save_weights(b, p)
    p.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(InputError, match="corrupt"):
        load_weights(p)
    save_weights(b, p)
    meta = json.loads((tmp_path / "vin.json").read_text())
    meta["model"]["hidden"] = 16
    (tmp_path / "vin.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="do not match"):
        load_weights(p)
    other = VINConfig(hidden=8, embed=16, mlp_hidden=16, classes=5, in_channels=7)
    save_weights(VINBundle(build_model(other), other, FeatureConfig(32, 8), {}), p)
    with pytest.raises(InputError, match="feature channels"):
        load_weights(p)
    meta = json.loads((tmp_path / "vin.json").read_text())
    meta["model"] = {**meta["model"], "in_channels": 11, "pose": 7}  # weights that read features nbvplan no longer makes
    (tmp_path / "vin.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="pose features"):
        load_weights(p)


def test_an_ensemble_averages_independent_members(tmp_path):
    cfg = dataclasses.replace(SMALL, members=3)
    torch.manual_seed(0)
    ens = build_model(cfg).eval()
    single = _bundle().model.eval()
    grid = torch.as_tensor(np.random.default_rng(1).normal(size=(6, 11, 8, 8)).astype(np.float32))
    empty = torch.as_tensor(np.random.default_rng(2).uniform(size=(6, 2)).astype(np.float32))
    base = torch.full((6,), 3.0)
    with torch.no_grad():
        logits = ens(grid, empty, base)
        assert logits.shape == (3, 6, 4)
        # The first member is the single VIN of the same seed; the others start elsewhere.
        assert torch.equal(logits[0], single(grid, empty, base))
        assert not torch.allclose(logits[0], logits[1])
        ranks = [expected_rank(m(grid, empty, base)) for m in networks(ens)]
        assert torch.allclose(expected_rank(logits), sum(ranks) / 3)
    # The ensemble's loss is the sum of its members', and each member gets only its own gradient.
    labels = torch.tensor([0, 1, 2, 3, 4, 0])
    loss = coral_loss(ens(grid, empty, base), labels)
    parts = [coral_loss(m(grid, empty, base), labels) for m in networks(ens)]
    assert loss.item() == pytest.approx(sum(p.item() for p in parts), rel=1e-6)
    parts[1].backward()
    assert networks(ens)[0].coral.bias.grad is None and networks(ens)[1].coral.bias.grad is not None
    # It round-trips through the weights file, and a file with no members count reads as one VIN.
    save_weights(VINBundle(ens, cfg, FeatureConfig(32, 8), {}), tmp_path / "ens.safetensors")
    back = load_weights(tmp_path / "ens.safetensors")
    assert back.config.members == 3
    g, e = grid.numpy(), empty.numpy()
    assert np.allclose(score_features(back, g, e, 3.0), expected_rank(logits).double().numpy())
    save_weights(_bundle(), tmp_path / "one.safetensors")
    meta = json.loads((tmp_path / "one.json").read_text())
    del meta["model"]["members"]
    (tmp_path / "one.json").write_text(json.dumps(meta))
    assert load_weights(tmp_path / "one.safetensors").config.members == 1
    meta["model"]["members"] = 0
    (tmp_path / "one.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="ensemble members"):
        load_weights(tmp_path / "one.safetensors")




def test_members_of_their_own_stages_decide_those_stages_and_the_others_every_other(tmp_path):
    cfg = dataclasses.replace(SMALL, members=4, member_stages=((), [3, 2], (), (2,)))
    assert cfg.member_stages == ((), (2, 3), (), (2,))
    assert cfg.members_at(2) == [1, 3] and cfg.members_at(3) == [1] and cfg.members_at(4) == [0, 2] == cfg.members_at(0)
    assert dataclasses.replace(SMALL, members=3).members_at(2) == [0, 1, 2]
    with pytest.raises(InputError, match="keep at least one member"):
        dataclasses.replace(SMALL, members=2, member_stages=((2,), (3,)))
    with pytest.raises(InputError, match="ensemble of 3"):
        dataclasses.replace(SMALL, members=3, member_stages=((), (2,)))
    torch.manual_seed(0)
    bundle = VINBundle(build_model(cfg).eval(), cfg, FeatureConfig(32, 8), {})
    grid = np.random.default_rng(1).normal(size=(6, 11, 8, 8)).astype(np.float32)
    empty = np.random.default_rng(2).uniform(size=(6, 2)).astype(np.float32)
    with torch.no_grad():
        for stage in (2, 3, 5):
            b = torch.full((6,), float(stage))
            ranks = [expected_rank(m(torch.as_tensor(grid), torch.as_tensor(empty), b)) for m in networks(bundle.model)]
            want = sum(ranks[k] for k in cfg.members_at(stage)) / len(cfg.members_at(stage))
            assert np.allclose(score_features(bundle, grid, empty, stage), want.numpy(), atol=1e-6)
    assert not np.allclose(score_features(bundle, grid, empty, 2), score_features(bundle, grid, empty, 5))
    save_weights(bundle, tmp_path / "vin.safetensors")
    back = load_weights(tmp_path / "vin.safetensors")
    assert back.config == cfg
    assert np.array_equal(score_features(back, grid, empty, 2), score_features(bundle, grid, empty, 2))
    meta = json.loads((tmp_path / "vin.json").read_text())
    meta["model"]["member_stages"] = [[2], [2], [3], [4]]
    (tmp_path / "vin.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="vin.json.*keep at least one member"):
        load_weights(tmp_path / "vin.safetensors")
