"""VIN's forward pass in NumPy: scoring candidates without importing torch.

Planning scores a few hundred candidates per step with a network of about 300k weights, a few
milliseconds of arithmetic; importing torch to do it costs seconds per process, which ``nbvplan
next`` pays on every call of a survey. :class:`NumpyVIN` reads the same safetensors file as
:func:`nbvplan.model.load_weights` (with ``safetensors.numpy``) and computes the same network in
float32: convolutions as one matrix product over 3 x 3 patches, GroupNorm, ReLU, global average
pooling, the rank MLP and the CORAL head, the expected rank averaged over an ensemble's members.
Its scores equal torch's to float32 rounding (a test checks both on the same weights); training,
and only training, needs torch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError
from .model import VINConfig, check_weights

GROUPS = 8
"""GroupNorm groups of the encoder (as :func:`nbvplan.model.build_model`)."""
EPS = 1e-5
"""GroupNorm's epsilon (torch's default)."""


def _patches(x: np.ndarray, stride: int) -> np.ndarray:
    """x (B, H, W, C) float32, channels last -> ``(B*H'*W', 9*C)`` float32: the 3 x 3 patches of
    the zero-padded image at ``stride``, ordered (dy, dx, channel) as :func:`_weight_matrix`."""
    b, h, w, c = x.shape
    pad = np.zeros((b, h + 2, w + 2, c), dtype=np.float32)
    pad[:, 1:-1, 1:-1] = x
    ho, wo = (h - 1) // stride + 1, (w - 1) // stride + 1
    cols = np.empty((b, ho, wo, 3, 3, c), dtype=np.float32)
    for dy in range(3):
        for dx in range(3):
            cols[:, :, :, dy, dx] = pad[:, dy:dy + stride * (ho - 1) + 1:stride, dx:dx + stride * (wo - 1) + 1:stride]
    return cols.reshape(b * ho * wo, 9 * c)


def _weight_matrix(weight: np.ndarray) -> np.ndarray:
    """A ``torch.nn.Conv2d`` weight (O, C, 3, 3) -> ``(9*C, O)`` float32 for :func:`_patches`."""
    return np.ascontiguousarray(weight.transpose(2, 3, 1, 0).reshape(-1, len(weight)), dtype=np.float32)


def _group_norm_relu(x: np.ndarray, weight: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """x (B, H, W, C) float32, channels last -> ReLU(GroupNorm(x)) (B, H, W, C), over :data:`GROUPS`
    groups of consecutive channels, as ``torch.nn.GroupNorm`` followed by ``torch.nn.ReLU``."""
    b, h, w, c = x.shape
    flat = x.reshape(b, h * w, c)
    n = h * w * (c // GROUPS)
    s1 = flat.sum(axis=1, dtype=np.float64).reshape(b, GROUPS, -1).sum(axis=2) / n  # (B, GROUPS) group means
    s2 = np.square(flat).sum(axis=1, dtype=np.float64).reshape(b, GROUPS, -1).sum(axis=2) / n
    inv = 1.0 / np.sqrt(np.maximum(s2 - s1 * s1, 0.0) + EPS)
    scale = np.repeat(inv, c // GROUPS, axis=1) * weight  # (B, C): x * scale + shift is the affine-normalised x
    shift = bias - np.repeat(s1, c // GROUPS, axis=1) * scale
    return np.maximum(x * scale[:, None, None, :].astype(np.float32) + shift[:, None, None, :].astype(np.float32), 0)


class _Member:
    """One VIN's tensors, under the names of its torch state dict (``prefix`` stripped)."""

    def __init__(self, state: dict[str, np.ndarray], prefix: str, cfg: VINConfig) -> None:
        def get(name: str) -> np.ndarray:
            return np.ascontiguousarray(state[prefix + name], dtype=np.float32)

        self.convs = [
            (_weight_matrix(get(f"encoder.{3 * i}.weight")), get(f"encoder.{3 * i}.bias"), get(f"encoder.{3 * i + 1}.weight"), get(f"encoder.{3 * i + 1}.bias"))
            for i in range(cfg.conv_layers)
        ]
        self.embed = (get(f"encoder.{3 * cfg.conv_layers + 2}.weight"), get(f"encoder.{3 * cfg.conv_layers + 2}.bias"))
        self.mlp = [(get(f"mlp.{2 * i}.weight"), get(f"mlp.{2 * i}.bias")) for i in range(3)]
        self.coral_w, self.coral_b = get("coral.weight.weight"), get("coral.bias")
        self.mean, self.std = get("grid_mean"), get("grid_std")

    def normalise(self, grid: np.ndarray) -> np.ndarray:
        """grid (B, C, G, G) float32 -> (B, G, G, C) float32, channels last, each channel standardised."""
        return (grid.transpose(0, 2, 3, 1) - self.mean) / self.std

    def logits(self, first: np.ndarray, shape: tuple[int, int, int], side: np.ndarray) -> np.ndarray:
        """first ``(B*G*G, O)`` float32: the first convolution's output without its bias (the
        members may share the patch matrix); shape ``(B, G, G)``; side (B, 3) float32 ->
        ``(B, K-1)`` float32 CORAL logits."""
        x = (first + self.convs[0][1]).reshape(*shape, -1)
        x = _group_norm_relu(x, self.convs[0][2], self.convs[0][3])
        for w, b, gw, gb in self.convs[1:]:
            n = len(x)
            y = _patches(x, 2) @ w + b
            side_len = (x.shape[1] - 1) // 2 + 1
            x = _group_norm_relu(y.reshape(n, side_len, side_len, -1), gw, gb)
        x = x.mean(axis=(1, 2))
        x = np.maximum(x @ self.embed[0].T + self.embed[1], 0)
        x = np.concatenate([x, side], axis=1)
        for w, b in self.mlp:
            x = np.maximum(x @ w.T + b, 0)
        return x @ self.coral_w.T + self.coral_b


class NumpyVIN:
    """A trained VIN (or ensemble) loaded from ``.safetensors`` + ``.json`` for scoring with NumPy."""

    def __init__(self, path: str | Path) -> None:
        from safetensors import SafetensorError
        from safetensors.numpy import load_file

        path = Path(path)
        self.config, self.features, meta = check_weights(path)
        try:
            state = load_file(str(path))
        except (SafetensorError, OSError, ValueError) as exc:
            raise InputError(f"VIN weights '{path}' are corrupt ({str(exc).splitlines()[0]}); restore or retrain them") from None
        prefixes = [""] if self.config.members == 1 else [f"members.{m}." for m in range(self.config.members)]
        try:
            self.members = [_Member(state, p, self.config) for p in prefixes]
        except KeyError as exc:
            raise InputError(f"VIN weights '{path}' do not match their config (no tensor {exc}); retrain or restore both files") from None
        self._first_layers: dict[tuple[int, ...], list] = {}
        self.meta = {k: v for k, v in meta.items() if k not in ("format", "model", "features")}

    def _first_layer(self, chosen: tuple[int, ...]) -> list[tuple[list[_Member], np.ndarray]]:
        """The ``chosen`` members grouped by their input statistics (members fitted on the same
        data share them, and so the patch matrix), with each group's first convolutions' weights
        side by side; made once per choice of members."""
        if chosen not in self._first_layers:
            groups: dict[bytes, list[_Member]] = {}
            for m in (self.members[k] for k in chosen):
                groups.setdefault(m.mean.tobytes() + m.std.tobytes(), []).append(m)
            self._first_layers[chosen] = [(group, np.concatenate([m.convs[0][0] for m in group], axis=1)) for group in groups.values()]
        return self._first_layers[chosen]

    def expected_rank(self, grid: np.ndarray, empty: np.ndarray, base: float, batch: int = 64) -> np.ndarray:
        """``(C,) float64`` expected CORAL rank of each candidate (the mean over the ensemble's
        members that decide at ``base`` views, :meth:`nbvplan.model.VINConfig.members_at`).

        grid (C, 11, G, G) float32, empty (C, 2) float32, base: views captured so far (F_base).
        Candidates go through in batches of ``batch``, which keeps the patch matrices small.
        """
        first_layer = self._first_layer(tuple(self.config.members_at(int(base))))
        grid = np.asarray(grid, dtype=np.float32)
        empty = np.asarray(empty, dtype=np.float32)
        side_base = np.float32(np.log1p(np.float32(base)) / np.float32(3.0))
        out = np.empty(len(grid), dtype=np.float64)
        for start in range(0, len(grid), batch):
            g, e = grid[start:start + batch], empty[start:start + batch]
            side = np.concatenate([e * np.float32(4.0) - np.float32(1.0), np.full((len(g), 1), side_base, dtype=np.float32)], axis=1)
            ranks = []
            for group, weights in first_layer:  # members with the same input statistics share the patches
                x = group[0].normalise(g)
                first = _patches(x, 1) @ weights
                width = len(group[0].convs[0][1])
                for j, m in enumerate(group):
                    logits = m.logits(first[:, j * width:(j + 1) * width], x.shape[:3], side)
                    ranks.append((1.0 / (1.0 + np.exp(-logits.astype(np.float64)))).sum(axis=1))
            out[start:start + batch] = np.mean(ranks, axis=0)
        return out
