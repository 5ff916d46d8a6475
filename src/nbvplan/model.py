"""The View Introspection Network: a small CNN with a CORAL ordinal head (paper section 3.3, appendix).

VIN(q) = MLP(Encoder(F_v + F_p) + F_empty + F_base), ending in a CORAL layer: one shared weight
vector and K-1 ordered biases, so that the K-1 logits are "class > k" decisions. The policy's
score is the expected rank, the sum of the K-1 sigmoids (0..K-1). With ``members`` > 1 the model
is a deep ensemble: that many VINs trained side by side from different initial weights on the same
batches, whose expected ranks are averaged (Lakshminarayanan et al. 2017).

Weights are stored as safetensors (no pickle) with a JSON beside them holding the model config,
the feature settings, the label bins and the training summary; loading checks all of it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .features import CHANNELS, FeatureConfig
from .io import write_json_atomic

# torch and safetensors are imported inside the functions that use them: importing this module
# (as the CLI does for every command) stays fast.

FORMAT = "nbvplan-vin-1"


def default_device():
    """Where the network runs: CUDA when torch sees it, else the CPU."""
    import torch

    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


@dataclass(frozen=True)
class VINConfig:
    """Sizes of the network (paper: hidden 256, embed 256, MLP hidden 256, 15 classes)."""

    hidden: int = 32
    """Channels of the convolutional encoder (paper 256; 32 by default for CPU, as the CLI and the shipped weights)."""
    conv_layers: int = 4
    """Convolutional layers, each 3x3 with stride 2 after the first."""
    embed: int = 256
    """Size of the view vector V_view."""
    mlp_hidden: int = 256
    """Hidden size of the 3-layer rank MLP."""
    classes: int = 15
    """Ordinal classes of the RRI labels."""
    in_channels: int = CHANNELS
    members: int = 1
    """Networks in the ensemble; the score is the mean of their expected ranks (1: one VIN, as the paper)."""
    member_stages: tuple[tuple[int, ...], ...] = ()
    """Per member, the capture stages (views captured before the decision) it alone decides, each
    fitted on those stages' decisions only; a member with none decides every other stage. Empty
    (the paper's and the default): every member decides every stage."""

    def __post_init__(self) -> None:
        stages = tuple(tuple(sorted({int(s) for s in m})) for m in self.member_stages)
        object.__setattr__(self, "member_stages", stages)
        if stages and len(stages) != self.members:
            raise InputError(f"{len(stages)} members' stages given for an ensemble of {self.members}; give one (possibly empty) per member")
        if stages and all(stages):
            raise InputError("every member is fitted for its own stages, so no member decides the others; keep at least one member for all stages")

    def members_at(self, stage: int) -> list[int]:
        """The members whose mean expected rank scores a decision with ``stage`` views captured:
        those fitted for that stage, else those for every stage."""
        if not self.member_stages:
            return list(range(self.members))
        own = [k for k, m in enumerate(self.member_stages) if int(stage) in m]
        return own or [k for k, m in enumerate(self.member_stages) if not m]


def build_model(cfg: VINConfig):
    """A VIN, or with ``cfg.members`` > 1 an ensemble of that many, initialised from torch's RNG.

    A VIN's ``forward(grid, empty, base)`` gives ``(B, K-1)`` CORAL logits, an ensemble's
    ``(M, B, K-1)`` (its first member is the VIN a single-model build would give: same RNG draws).
    """
    import torch
    from torch import nn

    class CoralLayer(nn.Module):
        """CORAL output: logits_k = w . x + b_k, k = 0..K-2 (Cao, Mirjalili & Raschka 2020)."""

        def __init__(self, size_in: int, classes: int) -> None:
            super().__init__()
            self.weight = nn.Linear(size_in, 1, bias=False)
            self.bias = nn.Parameter(torch.arange(classes - 1, 0, -1, dtype=torch.float32) / (classes - 1))

        def forward(self, x):
            return self.weight(x) + self.bias

    class VIN(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            layers, ch = [], cfg.in_channels
            for i in range(cfg.conv_layers):
                layers += [nn.Conv2d(ch, cfg.hidden, 3, stride=1 if i == 0 else 2, padding=1), nn.GroupNorm(8, cfg.hidden), nn.ReLU()]
                ch = cfg.hidden
            self.encoder = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(1), nn.Flatten(), nn.Linear(cfg.hidden, cfg.embed), nn.ReLU())
            self.mlp = nn.Sequential(
                nn.Linear(cfg.embed + 3, cfg.mlp_hidden), nn.ReLU(),
                nn.Linear(cfg.mlp_hidden, cfg.mlp_hidden), nn.ReLU(),
                nn.Linear(cfg.mlp_hidden, cfg.mlp_hidden), nn.ReLU(),
            )
            self.coral = CoralLayer(cfg.mlp_hidden, cfg.classes)
            self.register_buffer("grid_mean", torch.zeros(cfg.in_channels))
            self.register_buffer("grid_std", torch.ones(cfg.in_channels))

        def normalise(self, grid):
            """grid (B, C, G, G) -> the encoder's input (B, C, G, G): each channel standardised
            with the training data's statistics."""
            return (grid - self.grid_mean[None, :, None, None]) / self.grid_std[None, :, None, None]

        def side_inputs(self, empty, base):
            """empty (B, 2), base (B,) -> (B, 3): F_empty and F_base as the MLP reads them."""
            return torch.cat([empty * 4.0 - 1.0, (torch.log1p(base) / 3.0)[:, None]], dim=1)

        def forward(self, grid, empty, base):
            """grid (B, C, G, G) float32, empty (B, 2) float32, base (B,) float32 -> logits (B, K-1)."""
            x = torch.cat([self.encoder(self.normalise(grid)), self.side_inputs(empty, base)], dim=1)
            return self.coral(self.mlp(x))

    class Ensemble(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.members = nn.ModuleList([VIN() for _ in range(cfg.members)])

        def forward(self, grid, empty, base):
            """grid (B, C, G, G), empty (B, 2), base (B,) -> logits (M, B, K-1)."""
            return torch.stack([m(grid, empty, base) for m in self.members])

    return VIN() if cfg.members == 1 else Ensemble()


def networks(model) -> list:
    """The VINs of ``model``: itself, or an ensemble's members."""
    return list(model.members) if hasattr(model, "members") else [model]


def coral_loss(logits, labels):
    """CORAL loss: mean over samples of the summed binary cross-entropies of "label > k".

    logits (B, K-1) float, or (M, B, K-1) of an ensemble (the members' losses are summed, so each
    member gets the gradient of its own loss), labels (B,) int64 in 0..K-1.
    """
    import torch
    import torch.nn.functional as F

    if logits.ndim == 3:
        return sum(coral_loss(member, labels) for member in logits)
    k = torch.arange(logits.shape[1], device=logits.device)
    levels = (labels[:, None] > k[None, :]).to(logits.dtype)
    per = F.logsigmoid(logits) * levels + (F.logsigmoid(logits) - logits) * (1.0 - levels)
    return -per.sum(dim=1).mean()


def expected_rank(logits, cfg: VINConfig | None = None, stage: int | None = None):
    """Expected ordinal rank, ``sum_k sigmoid(logit_k)``, in 0..K-1; the policy's score.

    logits (B, K-1) -> (B,); an ensemble's (M, B, K-1) -> (B,), the mean over its members, or
    with ``cfg`` and ``stage`` (views captured) over the members that decide that stage
    (:meth:`VINConfig.members_at`).
    """
    import torch

    if logits.ndim == 3 and cfg is not None and stage is not None:
        logits = logits[cfg.members_at(stage)]
    rank = torch.sigmoid(logits).sum(dim=-1)
    return rank.mean(dim=0) if logits.ndim == 3 else rank


@dataclass
class VINBundle:
    """A trained VIN and everything needed to use and reproduce it."""

    model: object
    config: VINConfig
    features: FeatureConfig
    meta: dict = field(default_factory=dict)


def save_weights(bundle: VINBundle, path: str | Path) -> None:
    """Write ``path`` (safetensors) and ``path`` with ``.json`` (config, bins, summary), atomically."""
    from safetensors.torch import save_file

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in bundle.model.state_dict().items()}
    meta = {"format": FORMAT, "model": asdict(bundle.config), "features": bundle.features.to_dict(), **bundle.meta}
    tmp = path.with_name(f".{path.name}.tmp")
    try:  # the tensors first, so that a failed write leaves both old files as they were
        save_file(state, str(tmp), metadata={"format": FORMAT})
        write_json_atomic(_meta_path(path), meta)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _meta_path(path: Path) -> Path:
    return path.with_suffix(".json")


def check_weights(path: str | Path) -> tuple[VINConfig, FeatureConfig, dict]:
    """The config, feature config and metadata of a VIN weights file, checked without importing
    torch (so that bad weights are refused before any heavy work); :class:`InputError` otherwise."""
    path = Path(path)
    meta_path = _meta_path(path)
    if not path.is_file():
        raise InputError(f"VIN weights '{path}' do not exist; give --weights PATH (or default, or realsense: the shipped ones) or train them with 'nbvplan train all'")
    if not meta_path.is_file():
        raise InputError(f"VIN weights '{path}' have no '{meta_path.name}' beside them; copy both files together")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"'{meta_path}' is not valid JSON ({exc}); restore it from the weights' source") from None
    if meta.get("format") != FORMAT:
        raise InputError(f"'{meta_path}' is format {meta.get('format')!r}, expected {FORMAT!r}; retrain with this nbvplan version")
    model_meta = dict(meta.get("model") or {})
    model_meta.pop("dropout", None)  # a training-only setting some weights record; eval is the same network
    if model_meta.pop("pose", 0):
        raise InputError(f"VIN weights '{path}' read pose features, which this nbvplan does not make; retrain them with 'nbvplan train all'")
    try:
        cfg = VINConfig(**model_meta)
        feats = FeatureConfig(**meta["features"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"'{meta_path}' has an incomplete model or feature config ({exc}); retrain or restore it") from None
    except InputError as exc:
        raise InputError(f"'{meta_path}': {exc}") from None
    if cfg.members < 1:
        raise InputError(f"'{meta_path}' has {cfg.members} ensemble members; restore it from the weights' source or retrain")
    if cfg.in_channels != CHANNELS:
        raise InputError(
            f"VIN weights '{path}' expect {cfg.in_channels} feature channels, this nbvplan makes {CHANNELS}; "
            "retrain them with 'nbvplan train all'"
        )
    return cfg, feats, meta


def load_weights(path: str | Path, device=None) -> VINBundle:
    """Load and check a VIN; a clear :class:`InputError` for a missing, corrupt or mismatched file."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    path = Path(path)
    cfg, feats, meta = check_weights(path)
    try:
        state = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise InputError(f"VIN weights '{path}' are corrupt ({str(exc).splitlines()[0]}); restore or retrain them") from None
    model = build_model(cfg)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0]
        raise InputError(f"VIN weights '{path}' do not match their config ({first}); retrain or restore both files") from None
    model.eval()
    if device is not None:
        model.to(device)
    return VINBundle(model, cfg, feats, {k: v for k, v in meta.items() if k not in ("format", "model", "features")})


def score_features(bundle: VINBundle, grid: np.ndarray, empty: np.ndarray, base: float, device=None) -> np.ndarray:
    """``(C,) float64`` expected rank of each candidate from its features.

    grid (C, 11, G, G) float32, empty (C, 2) float32, base: views captured so far (F_base).
    """
    import torch

    device = device or next(bundle.model.parameters()).device
    with torch.no_grad():
        g = torch.as_tensor(grid, device=device)
        e = torch.as_tensor(empty, device=device)
        b = torch.full((len(g),), float(base), device=device)
        return expected_rank(bundle.model(g, e, b), bundle.config, base).double().cpu().numpy()
