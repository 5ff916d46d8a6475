"""VIN's NumPy forward pass against torch's on the same weights, and planning without torch."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import torch

from nbvplan.errors import InputError
from nbvplan.features import FeatureConfig
from nbvplan.inference import NumpyVIN
from nbvplan.model import VINBundle, VINConfig, build_model, networks, save_weights, score_features


def _randomised(cfg: VINConfig, seed: int):
    """A VIN (or ensemble) whose every tensor is random: weights, GroupNorm affines and the input statistics."""
    torch.manual_seed(seed)
    model = build_model(cfg).eval()
    with torch.no_grad():
        for i, net in enumerate(networks(model)):
            for name, t in net.named_parameters():
                if "encoder" in name and name.endswith(("1.weight", "4.weight", "7.weight", "10.weight")):
                    t.uniform_(0.5, 1.5)  # GroupNorm scales
                elif "encoder" in name and name.endswith(("1.bias", "4.bias", "7.bias", "10.bias")):
                    t.normal_(0.0, 0.3)
            net.grid_mean.normal_(0.0, 0.5 + i)  # the last member's statistics differ from the others'
            net.grid_std.uniform_(0.5, 2.0)
    return model


@pytest.mark.parametrize(("hidden", "members", "stages"), [(8, 1, ()), (16, 1, ()), (16, 3, ()), (8, 3, ((), (2,), ()))])
def test_numpy_scores_equal_torch_scores_on_the_same_weights(tmp_path, hidden, members, stages):
    cfg = VINConfig(hidden=hidden, embed=24, mlp_hidden=20, classes=6, members=members, member_stages=stages)
    bundle = VINBundle(_randomised(cfg, hidden + members), cfg, FeatureConfig(32, 16), {})
    save_weights(bundle, tmp_path / "vin.safetensors")
    rng = np.random.default_rng(hidden)
    grid = rng.gamma(1.5, size=(70, 11, 16, 16)).astype(np.float32)  # 70: two batches of the default 64
    empty = rng.uniform(size=(70, 2)).astype(np.float32)
    for base in (0.0, 2.0, 7.0):
        want = score_features(bundle, grid, empty, base)
        got = NumpyVIN(tmp_path / "vin.safetensors").expected_rank(grid, empty, base)
        assert got.shape == (70,) and got.dtype == np.float64
        assert np.abs(got - want).max() < 2e-5 * (cfg.classes - 1)
        assert np.array_equal(np.argsort(-got)[:5], np.argsort(-want)[:5])
    assert np.array_equal(NumpyVIN(tmp_path / "vin.safetensors").expected_rank(grid, empty, 2.0, batch=7),
                          NumpyVIN(tmp_path / "vin.safetensors").expected_rank(grid, empty, 2.0, batch=7))


def test_numpy_vin_refuses_corrupt_and_mismatched_weights(tmp_path):
    cfg = VINConfig(hidden=8, embed=16, mlp_hidden=16, classes=5)
    p = tmp_path / "vin.safetensors"
    save_weights(VINBundle(build_model(cfg), cfg, FeatureConfig(32, 8), {}), p)
    p.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(InputError, match="corrupt"):
        NumpyVIN(p)
    ens = dataclasses.replace(cfg, members=2)
    save_weights(VINBundle(build_model(cfg), ens, FeatureConfig(32, 8), {}), p)  # the JSON says 2 members, the file holds 1
    with pytest.raises(InputError, match="do not match"):
        NumpyVIN(p)


def test_a_vin_plan_runs_without_importing_torch(tmp_path):
    code = (
        "import sys\n"
        "from nbvplan.houses import generate_house\n"
        "from nbvplan.candidates import ShellConfig\n"
        "from nbvplan.policy import plan\n"
        "from nbvplan.scene import Scene, SceneConfig\n"
        "from nbvplan.scoring import make_scorer\n"
        "scene = Scene(generate_house(3), SceneConfig(width=64, height=64, shells=ShellConfig(count=24)))\n"
        "result = plan(scene, make_scorer('vin'), max_views=4, seed=0, track_metrics=False)\n"
        "assert len(result.steps) == 4, result\n"
        "print('torch' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
