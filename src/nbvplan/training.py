"""Training VIN by imitation of the oracle: rollouts, stage-wise ordinal labels, CORAL fitting.

Data: for each mesh, capture trajectories mixing oracle, coverage and random steps (so that VIN
sees the states it meets when planning); at each stage store, for every unvisited candidate, its
features and its exact oracle RRI. One shard per mesh plus a manifest; a finished mesh is not
redone, so an interrupted run resumes; meshes run in parallel processes.

Labels (paper section 3.4): group the RRIs by capture stage (number of views so far), turn each
into a z-score within its group, soft-clip with tanh, and cut into 15 equal-frequency classes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__
from .errors import InputError
from .features import CHANNELS, FeatureConfig, pose_features, view_features
from .io import write_atomic, write_json_atomic, write_npz_atomic

DATASET_FORMAT = "nbvplan-dataset-1"


@dataclass(frozen=True)
class DataConfig:
    """How oracle data is rolled out."""

    stages: int = 9
    """Capture stages recorded per trajectory: 2 base views, then up to ``2 + stages - 1`` views."""
    trajectories: int = 1
    """Trajectories per mesh (different base views)."""
    p_oracle: float = 0.5
    """Probability that a step follows the oracle; else coverage or random (``p_coverage``)."""
    p_coverage: float = 0.25
    features: FeatureConfig = field(default_factory=FeatureConfig)
    seed: int = 0
    p_vin: float = 0.0
    """Probability that a step follows a trained VIN (``vin_weights``; a DAgger round: the states a
    VIN meets when it plans itself, labelled by the oracle); taken after oracle and coverage, so a
    step is random with probability ``1 - p_oracle - p_coverage - p_vin``."""
    vin_weights: str | None = None
    """Weights file of the steering VIN (needed when ``p_vin > 0``)."""
    vin_sha256: str | None = None
    """:func:`nbvplan.model.weights_sha256` of ``vin_weights`` (the tensors and the JSON beside
    them): the dataset's settings name the steering VIN by content."""

    def __post_init__(self):
        low = [f"--{k} {v}" for k, v in (("stages", self.stages), ("trajectories", self.trajectories)) if v < 1]
        if low:
            raise InputError(f"{' and '.join(low)}: must be at least 1; record at least one stage of one trajectory per mesh")


@dataclass
class LabelBinning:
    """Z-score, tanh soft clip, equal-frequency bins.

    ``by="stage"`` (the paper): the z-score is taken over all RRIs of a capture stage (views so far),
    across meshes, with the mean and std saved. ``by="view"``: over the candidates of one (mesh,
    stage) group, i.e. the RRI relative to the other candidates of the same decision, which is all
    the greedy policy compares; nothing but the edges is saved, as each group brings its own stats.
    """

    stats: dict[int, tuple[float, float]]
    """Stage (views so far) -> (mean, std) of the RRI (empty when ``by="view"``)."""
    edges: np.ndarray
    """(K-1,) increasing bin edges on tanh(z)."""
    by: str = "stage"
    """``"stage"`` or ``"view"``: what the z-score is taken over."""

    @classmethod
    def fit(cls, rri: np.ndarray, stage: np.ndarray, classes: int = 15, by: str = "stage", group: np.ndarray | None = None) -> "LabelBinning":
        """Fit on ``rri`` ``(N,)`` with the stage ``(N,)`` (and, for ``by="view"``, the group id
        ``(N,)``) of each sample."""
        if by not in ("stage", "view"):
            raise InputError(f"label normalisation {by!r} is unknown; use 'stage' or 'view'")
        rri, stage = np.asarray(rri, dtype=np.float64), np.asarray(stage)
        if len(rri) < classes:
            raise InputError(f"only {len(rri)} training samples; need at least {classes}: add meshes to the dataset")
        stats = {}
        if by == "stage":
            for s in np.unique(stage):
                v = rri[stage == s]
                stats[int(s)] = (float(v.mean()), float(max(v.std(), 1e-12)))
        b = cls(stats, np.zeros(classes - 1), by)
        t = b.squash(rri, stage, group)
        b.edges = np.quantile(t, np.arange(1, classes) / classes)
        return b

    @classmethod
    def from_groups(cls, groups: list[dict], classes: int = 15, by: str = "stage") -> "LabelBinning":
        """:meth:`fit` on the (mesh, stage) ``groups`` of :func:`load_split` (each with ``rri``
        ``(n,)`` and ``base`` ``(n,)``; each group one decision for ``by="view"``), as ``train fit``
        fits its labels."""
        return cls.fit(
            np.concatenate([g["rri"] for g in groups]), np.concatenate([g["base"] for g in groups]), classes,
            by, np.concatenate([np.full(len(g["rri"]), i) for i, g in enumerate(groups)]),
        )

    def squash(self, rri: np.ndarray, stage: np.ndarray, group: np.ndarray | None = None) -> np.ndarray:
        """tanh of the z-score (by stage: stages not seen in fitting use the nearest stage; by view:
        within each value of ``group``, all one group when it is None)."""
        rri = np.asarray(rri, dtype=np.float64)
        if self.by == "view":
            return np.tanh(decision_zscore(rri, group))
        known = np.array(sorted(self.stats))
        near = known[np.abs(np.asarray(stage)[:, None] - known[None, :]).argmin(axis=1)]
        mean = np.array([self.stats[int(s)][0] for s in near])
        std = np.array([self.stats[int(s)][1] for s in near])
        return np.tanh((rri - mean) / std)

    def labels(self, rri: np.ndarray, stage: np.ndarray, group: np.ndarray | None = None) -> np.ndarray:
        """``(N,) int64`` class 0..K-1 of each RRI."""
        return np.searchsorted(self.edges, self.squash(rri, stage, group), side="right").astype(np.int64)

    def to_dict(self) -> dict:
        return {"by": self.by, "stats": {str(k): list(v) for k, v in self.stats.items()}, "edges": self.edges.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "LabelBinning":
        stats = {int(k): (float(v[0]), float(v[1])) for k, v in d["stats"].items()}
        return cls(stats, np.asarray(d["edges"], dtype=np.float64), d.get("by", "stage"))


def decision_zscore(rri: np.ndarray, group: np.ndarray | None = None) -> np.ndarray:
    """``(N,) float64`` z-score of each RRI ``(N,)`` within its value of ``group`` ``(N,)`` (one
    decision's candidates; all one decision when None), the std floored at 1e-12."""
    rri = np.asarray(rri, dtype=np.float64)
    g = np.zeros(len(rri), dtype=np.int64) if group is None else np.unique(np.asarray(group), return_inverse=True)[1]
    n = np.bincount(g)
    mean = np.bincount(g, weights=rri) / n
    var = np.maximum(np.bincount(g, weights=rri**2) / n - mean**2, 0.0)
    return (rri - mean[g]) / np.maximum(np.sqrt(var), 1e-12)[g]


def assign_splits(meshes: list[tuple[Path, str]], val_every: int) -> list[tuple[Path, str, str]]:
    """Sort ``[(path, category)]`` by path and hold out every ``val_every``-th mesh for validation."""
    ordered = sorted(meshes, key=lambda m: str(m[0]))
    return [(p, c, "val" if i % val_every == val_every - 1 else "train") for i, (p, c) in enumerate(ordered)]


def candidate_features(state, config: FeatureConfig, device=None, cell_depth: bool = False):
    """VIN features of every candidate at a plan state, from its planning cloud (``state.score_recon``),
    with F_pose from the capture positions (:func:`nbvplan.features.pose_features`); ``cell_depth``:
    see :func:`nbvplan.features.view_features`."""
    scene, recon = state.scene, state.score_recon
    cs = scene.candidates
    feats = view_features(
        recon.points, recon.normals, recon.visibility, state.views, scene.score_voxel_size,
        cs.poses, cs.targets, cs.intrinsics, config, device, cell_depth,
    )
    feats.pose = pose_features(cs.positions, state.captured_positions, scene.center, scene.radius)
    return feats


def _mesh_seed(name: str, seed: int) -> int:
    return zlib.crc32(f"{name}:{seed}".encode()) & 0x7FFFFFFF


def rollout_mesh(path: str, config: DataConfig, scene_config=None) -> dict[str, np.ndarray]:
    """Oracle data of one mesh: features and exact RRI of every unvisited candidate at every stage."""
    from .mesh import load_mesh
    from .policy import PlanState, base_views
    from .scene import Scene, SceneConfig
    from .scoring import make_scorer

    mesh = load_mesh(path)
    scene = Scene(mesh, scene_config or SceneConfig())
    oracle, coverage = make_scorer("oracle"), make_scorer("coverage")
    oracle.reset(scene, 0)
    coverage.reset(scene, 0)
    steer = _steering_vin(config)
    rng = np.random.default_rng(_mesh_seed(mesh.name, config.seed))
    out: dict[str, list] = {k: [] for k in ("grid", "empty", "pose", "base", "rri", "group", "candidate")}
    group = 0
    n = len(scene.candidates)
    for t in range(config.trajectories):
        state = PlanState.start(scene, base_views(scene, int(rng.integers(1 << 30))))
        for _ in range(config.stages):
            rri = oracle.score(state)
            feats = candidate_features(state, config.features)
            keep = np.flatnonzero(~state.visited)
            out["grid"].append(feats.grid[keep].astype(np.float16))
            out["empty"].append(feats.empty[keep])
            out["pose"].append(feats.pose[keep])
            out["base"].append(np.full(len(keep), len(state.order), dtype=np.int16))
            out["rri"].append(rri[keep].astype(np.float32))
            out["group"].append(np.full(len(keep), group, dtype=np.int32))
            out["candidate"].append(keep.astype(np.int16))
            group += 1
            u = rng.random()
            if u < config.p_oracle:
                scores = rri
            elif u < config.p_oracle + config.p_coverage:
                scores = coverage.score(state)
            elif u < config.p_oracle + config.p_coverage + config.p_vin:
                scores = _vin_scores(steer, state, feats, config.features)
            else:
                scores = rng.random(n)
            scores = np.where(state.visited, -np.inf, scores)
            state.add_view(int(np.argmax(scores)))
    return {k: np.concatenate(v) for k, v in out.items()}


def replay_trajectory(path: str | Path, stored: dict, settings: dict):
    """Walk one mesh's stored trajectory again, without the oracle.

    ``path`` the mesh, ``stored`` its shard's arrays (``group`` and ``candidate`` (N,) at least),
    ``settings`` its dataset's (the manifest's ``settings``). Yields ``(state, rows, keep)`` at each
    stored stage in order: the :class:`nbvplan.policy.PlanState` of that stage (base views from the
    mesh's seed as :func:`rollout_mesh` draws them, no ground-truth metrics), ``rows`` (N,) bool,
    the shard's rows of that stage, and ``keep`` (K,) int64, their candidate indices. Once the
    caller has used the state, the one candidate that leaves the stored unvisited set is captured.
    Raises RuntimeError where the replay departs from the stored trajectory (one trajectory per
    mesh only)."""
    from .mesh import load_mesh
    from .policy import PlanState, base_views
    from .scene import Scene

    data_cfg, scene_cfg = stored_configs({"settings": settings})
    if data_cfg.trajectories != 1:
        raise RuntimeError(f"{path}: the dataset has {data_cfg.trajectories} trajectories per mesh; a replay follows one")
    mesh = load_mesh(path)
    scene = Scene(mesh, scene_cfg)
    rng = np.random.default_rng(_mesh_seed(mesh.name, data_cfg.seed))
    state = PlanState.start(scene, base_views(scene, int(rng.integers(1 << 30))), track_metrics=False)
    groups = np.unique(stored["group"])
    for i, g in enumerate(groups):
        rows = stored["group"] == g
        keep = stored["candidate"][rows].astype(np.int64)
        if not np.array_equal(keep, np.flatnonzero(~state.visited)):
            raise RuntimeError(f"{path}: stage {i} of the replay does not match the stored trajectory")
        yield state, rows, keep
        if i + 1 < len(groups):
            nxt = set(stored["candidate"][stored["group"] == groups[i + 1]].tolist())
            chosen = [int(c) for c in keep if int(c) not in nxt]
            if len(chosen) != 1:
                raise RuntimeError(f"{path}: stage {i + 1} does not drop exactly one candidate")
            state.add_view(chosen[0])


def _steering_vin(config: DataConfig):
    """The VIN bundle that steers a ``p_vin`` share of the steps, on the CPU; None when ``p_vin`` is 0.

    Raises :class:`InputError` when the weights are missing or are not the file the settings name."""
    if config.p_vin <= 0:
        return None
    import torch

    from .model import load_weights, weights_sha256

    if not config.vin_weights:
        raise InputError("p_vin > 0 needs the steering VIN's weights; give --vin-weights")
    if config.vin_sha256 is not None and weights_sha256(config.vin_weights) != config.vin_sha256:
        raise InputError(f"'{config.vin_weights}' is not the steering VIN this dataset was made with (SHA-256 differs); give that file or a new --out")
    return load_weights(config.vin_weights, torch.device("cpu"))


def _vin_scores(bundle, state, feats, features: FeatureConfig) -> np.ndarray:
    """``(N,) float`` expected rank of the steering VIN for every candidate; reuses the rollout's
    features when the VIN was trained on the same feature settings."""
    import torch

    from .model import score_features

    if bundle.features != features:
        feats = candidate_features(state, bundle.features)
    return score_features(bundle, feats.grid, feats.empty, feats.base, torch.device("cpu"), pose=feats.pose)


def steered_config(config: DataConfig, vin_weights: str | Path | None, p_vin: float, p_oracle: float, p_coverage: float) -> DataConfig:
    """``config`` with its step mix set and the steering VIN named by path and SHA-256.

    Raises :class:`InputError` for a mix that does not add up to at most 1 or a VIN share without weights."""
    probs = (p_vin, p_oracle, p_coverage)
    if not all(math.isfinite(x) and x >= 0 for x in probs) or sum(probs) > 1 + 1e-9:
        raise InputError(f"step shares --p-oracle {p_oracle}, --p-coverage {p_coverage}, --p-vin {p_vin} must be at least 0 and add up to at most 1")
    if p_vin > 0 and vin_weights is None:
        raise InputError("--p-vin above 0 needs the steering VIN; give --vin-weights PATH")
    if p_vin == 0:
        return dataclasses.replace(config, p_oracle=p_oracle, p_coverage=p_coverage, p_vin=0.0, vin_weights=None, vin_sha256=None)
    from .model import load_weights, weights_sha256

    load_weights(vin_weights)  # a clear error now for a missing, corrupt or mismatched file
    return dataclasses.replace(
        config, p_oracle=p_oracle, p_coverage=p_coverage, p_vin=p_vin,
        vin_weights=str(Path(vin_weights).resolve()), vin_sha256=weights_sha256(vin_weights),
    )


def _dataset_worker(args) -> dict:
    path, shard, config, scene_config = args
    import torch

    torch.set_num_threads(1)
    t = time.perf_counter()
    data = rollout_mesh(path, config, scene_config)
    write_npz_atomic(shard, data)
    return {"samples": int(len(data["rri"])), "seconds": time.perf_counter() - t}


_ADDED_AS = {"scene": {"accuracy": "samples"}}
"""Settings whose default changed after they were added: a dataset that lacks one was made with the
value given here (datasets before ``accuracy`` existed used the samples), not with today's default."""


def _with_defaults(stored: dict) -> dict:
    """Stored dataset settings with the fields added since (absent there) at the value they were
    added with: a dataset made before a setting existed was made as with that value."""
    from .scene import SceneConfig

    defaults = {"data": json.loads(json.dumps(dataclasses.asdict(DataConfig()))), "scene": json.loads(json.dumps(dataclasses.asdict(SceneConfig())))}
    for part, fields in _ADDED_AS.items():
        defaults[part].update(fields)
    out = json.loads(json.dumps(stored))
    for part, d in defaults.items():
        if isinstance(out.get(part), dict):
            out[part] = {**{k: v for k, v in d.items() if k not in out[part]}, **out[part]}
    return out


def _identity(settings: dict) -> dict:
    """Dataset settings as compared on resume: the steering VIN counts by its SHA-256, not its path
    (a moved copy of the same file resumes the dataset)."""
    return {**settings, "data": {k: v for k, v in settings["data"].items() if k != "vin_weights"}}


def stored_configs(manifest: dict):
    """``(DataConfig, SceneConfig)`` a dataset was made with, from its manifest's settings (fields
    added since at their defaults): rolling its meshes out again with them gives the same shards."""
    from .scene import SceneConfig

    settings = _with_defaults(manifest["settings"])
    data = dict(settings["data"])
    return DataConfig(**{**data, "features": FeatureConfig(**data["features"])}), SceneConfig.from_dict(settings["scene"])


def build_dataset(
    meshes: list[tuple[Path, str, str]],
    out: str | Path,
    config: DataConfig = DataConfig(),
    workers: int = 1,
    on_mesh: Callable[[dict], None] | None = None,
    scene_config=None,
    ray_address: str | None = None,
) -> dict:
    """Roll out oracle data for ``meshes`` ``[(path, category, split)]`` into ``out``; resumable.

    Meshes run in ``workers`` processes or on Ray at ``ray_address`` (:mod:`nbvplan.parallel`).

    Returns the manifest. A mesh whose shard is already listed in the manifest is skipped; the
    manifest is rewritten atomically after each mesh, so an interrupted run loses at most the
    meshes in flight.
    """
    from .scene import SceneConfig

    out = Path(out)
    (out / "shards").mkdir(parents=True, exist_ok=True)
    scene_config = scene_config or SceneConfig()
    settings = {"data": dataclasses.asdict(config), "scene": dataclasses.asdict(scene_config)}
    manifest_path = out / "manifest.json"
    if manifest_path.exists():
        manifest = read_manifest(out)
        if _identity(_with_defaults(manifest["settings"])) != _identity(json.loads(json.dumps(settings))):
            raise InputError(f"dataset '{out}' was made with other settings; give a new --out or the same settings")
        manifest["settings"] = json.loads(json.dumps(settings))
    else:
        manifest = {"format": DATASET_FORMAT, "nbvplan_version": __version__, "settings": settings, "meshes": {}}
    todo = []
    for i, (path, category, split) in enumerate(meshes):
        key = str(path)
        shard = out / "shards" / f"{zlib.crc32(key.encode()):08x}_{Path(path).stem}.npz"
        entry = manifest["meshes"].get(key)
        if entry is not None and (out / entry["shard"]).exists():
            # A shard does not depend on its split or category, but a grown mesh list re-deals
            # the splits: the resumed manifest must read as a from-scratch one would.
            entry["category"], entry["split"] = category, split
            continue
        todo.append((key, shard, category, split))
    args = [(k, s, config, scene_config) for k, s, _, _ in todo]

    def record(item, res):
        key, shard, category, split = item
        manifest["meshes"][key] = {"shard": str(shard.relative_to(out)), "category": category, "split": split, **res}
        write_json_atomic(manifest_path, manifest)
        if on_mesh is not None:
            on_mesh({"mesh": key, "category": category, "split": split, **res})

    from .parallel import run_tasks

    write_json_atomic(manifest_path, manifest)
    for i, res in run_tasks(_dataset_worker, args, workers, ray_address, ordered=True):
        record(todo[i], res)
    return manifest


def read_manifest(path: str | Path) -> dict:
    path = Path(path)
    mp = path / "manifest.json"
    if not mp.is_file():
        raise InputError(f"'{path}' is not an nbvplan dataset (no manifest.json); make one with 'nbvplan train data'")
    try:
        manifest = json.loads(mp.read_text())
    except ValueError as exc:
        raise InputError(f"'{mp}' is not valid JSON ({exc}); rebuild the dataset") from None
    if manifest.get("format") != DATASET_FORMAT:
        raise InputError(
            f"dataset '{path}' has format {manifest.get('format')!r}, this nbvplan reads {DATASET_FORMAT!r}; "
            "rebuild it with 'nbvplan train data'"
        )
    return manifest


def open_datasets(paths: str | Path | list) -> list[tuple[Path, dict]]:
    """``[(path, manifest)]`` of one dataset or of several fitted together.

    Several datasets (e.g. a DAgger round's aggregate: the base rollouts and those steered by a
    trained VIN, Ross et al. 2011) must share the scene and feature settings, since their labels
    and features are pooled; a mesh in more than one of them must have the same split and category
    in each, so that no validation mesh is trained on. Any of these, an empty list or a dataset named
    twice is an :class:`InputError` naming it.
    """
    listed = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    if not listed:
        raise InputError("no dataset given; name one or more folders made by 'nbvplan train data'")
    seen: set[Path] = set()
    for p in listed:
        if p.resolve() in seen:
            raise InputError(f"dataset '{p}' is named twice; name each dataset once")
        seen.add(p.resolve())
    opened = [(p, read_manifest(p)) for p in listed]
    first_path, first = opened[0]
    base = _with_defaults(first["settings"])
    meshes = dataset_meshes(opened)
    for p, manifest in opened[1:]:
        other = _with_defaults(manifest["settings"])
        for part, what in ((other["data"]["features"] != base["data"]["features"], "feature"), (other["scene"] != base["scene"], "scene")):
            if part:
                raise InputError(
                    f"dataset '{p}' has other {what} settings than '{first_path}'; fit together only datasets "
                    "made with the same --raster/--grid, scene and --accuracy"
                )
        for key, entry in manifest["meshes"].items():
            e = meshes[key]
            if (e["split"], e["category"]) != (entry["split"], entry["category"]):
                where = next(q for q, m in opened if key in m["meshes"])
                raise InputError(
                    f"mesh '{key}' is {entry['split']} ({entry['category']}) in dataset '{p}' but {e['split']} "
                    f"({e['category']}) in '{where}'; build the datasets with the same meshes and --val-every"
                )
    return opened


def dataset_meshes(opened: list[tuple[Path, dict]]) -> dict[str, dict]:
    """Every mesh of :func:`open_datasets`' datasets: ``{key: manifest entry}`` (its first dataset's)."""
    out: dict[str, dict] = {}
    for _, manifest in opened:
        for key, entry in manifest["meshes"].items():
            out.setdefault(key, entry)
    return out


def dataset_channels(opened: list[tuple[Path, dict]]) -> int:
    """The feature channels of the grids of :func:`open_datasets`' datasets (11, the planner's
    :data:`nbvplan.features.CHANNELS`, for ``nbvplan train data``'s; more for an experiment's
    dataset such as ``benchmarks/free_space.py``'s), read from each dataset's first shard; an
    :class:`InputError` where the datasets differ or a shard cannot be read."""
    import zipfile

    found: dict[int, Path] = {}
    for path, manifest in opened:
        entries = [e for e in manifest["meshes"].values() if e.get("shard")]
        if not entries:
            continue
        shard = Path(path) / entries[0]["shard"]
        try:
            with np.load(shard) as d:
                shape = d["grid"].shape
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
            raise InputError(f"shard '{shard}' of dataset '{path}' cannot be read ({exc}); rebuild the dataset") from None
        found.setdefault(int(shape[1]), Path(path))
    if len(found) > 1:
        (a, pa), (b, pb) = sorted(found.items())[:2]
        raise InputError(f"dataset '{pa}' has {a} feature channels and '{pb}' {b}; fit together only datasets with the same features")
    return next(iter(found), CHANNELS)


def load_groups(opened: list[tuple[Path, dict]], split: str) -> list[dict]:
    """:func:`load_split` of every dataset of :func:`open_datasets`, in the order they were named."""
    return [g for path, manifest in opened for g in load_split(path, manifest, split)]


def load_split(
    path: str | Path, manifest: dict, split: str, keys: tuple[str, ...] = ("grid", "empty", "pose", "base", "rri"),
) -> list[dict]:
    """Groups ``[{grid, empty, base, rri, mesh}]`` (one per mesh and stage) of one split, with
    ``pose`` where the shard has F_pose (datasets made before nbvplan stored it do not); ``keys``
    names the arrays read (e.g. ``("base", "rri")`` to skip the features)."""
    path = Path(path)
    groups = []
    for key, entry in sorted(manifest["meshes"].items()):
        if entry["split"] != split:
            continue
        with np.load(path / entry["shard"]) as d:
            data = {k: d[k] for k in (*keys, "group") if k in d.files}
        for gid in np.unique(data["group"]):
            m = data["group"] == gid
            groups.append({k: data[k][m] for k in keys if k in data} | {"mesh": key})
    return groups


@dataclass(frozen=True)
class FitConfig:
    """Training settings (paper: AdamW, lr 1e-3, cosine annealing, one batch per mesh and stage)."""

    epochs: int = 14
    lr: float = 1e-3
    weight_decay: float = 1e-2
    seed: int = 0
    device: str = "auto"
    labels: str = "stage"
    """Label z-score over each capture stage (``"stage"``, the paper and the shipped weights) or
    over each decision's candidates (``"view"``), see :class:`LabelBinning`."""
    listwise: float = 0.0
    """Weight of the listwise term added to the CORAL loss (0: CORAL alone, as the paper), see
    :func:`nbvplan.model.listwise_loss`."""
    temperature: float = 0.5
    """Temperature of the listwise target, on the within-decision z-score of the RRI."""
    mirror_augment: bool = False
    """Mirror each training batch (:func:`nbvplan.features.mirror_grid`) with probability 1/2, from
    its own seeded stream (off: the batches as stored, and the batch order is the same either way)."""
    stage_weights: tuple[tuple[int, float], ...] = ()
    """``(stage, weight)`` pairs: the loss of a batch of that capture stage (views captured before
    the decision) is multiplied by the weight, to put the fit's effort on the decisions of a view
    budget (stages not listed: 1; empty: every batch alike, as the paper). The logged losses are
    unweighted."""
    category_weights: tuple[tuple[str, float], ...] = ()
    """``(category, weight)`` pairs: the loss of a batch of a mesh of that category (the dataset
    manifest's) is multiplied by the weight, on top of its stage's, e.g. to give the categories of
    the meshes a user plans the share they have there rather than in the training set (categories
    not listed: 1; a category the dataset lacks is an error)."""


def _sequential_sum(parts, channels: int) -> np.ndarray:
    """Float32 sum over the rows of every ``(n, channels)`` part, added one row after another in order."""
    acc = np.zeros((1, channels), np.float32)
    for p in parts:
        acc = np.cumsum(np.concatenate([acc, p]), axis=0, dtype=np.float32)[-1:]
    return acc[0]


def channel_stats(grids: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel mean and standard deviation over every sample and cell of ``grids``.

    ``grids``: a list of ``(n_i, C, H, W)`` arrays (float16 as stored in the shards). Returns two
    ``(C,)`` float32 arrays, bit for bit those of ``np.concatenate(grids).astype(np.float32)``'s
    ``mean`` and ``std`` over axes (0, 2, 3) (NumPy sums each sample's ``H * W`` cells pairwise and
    adds the samples in order; so does this), without building that concatenation: the fit's
    memory peak was the float32 copy of the whole training set and ``std``'s temporary of the same
    size (10.8 GiB added on the shipped weights' dataset, `benchmarks/fit_memory.py`), here one group
    at a time.
    """
    c, hw = grids[0].shape[1], grids[0].shape[2] * grids[0].shape[3]
    count = np.intp(sum(len(g) for g in grids) * hw)
    total = _sequential_sum((g.astype(np.float32).reshape(len(g), c, hw).sum(axis=2) for g in grids), c)
    mean = np.true_divide(total, count, out=total, casting="unsafe")
    squares = _sequential_sum(
        (np.square(g.astype(np.float32) - mean[None, :, None, None]).reshape(len(g), c, hw).sum(axis=2) for g in grids), c
    )
    return mean, np.sqrt(np.true_divide(squares, count, out=squares, casting="unsafe"))


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    from scipy.stats import spearmanr

    if len(a) < 3 or np.all(a == a[0]) or np.all(b == b[0]):
        return float("nan")
    return float(spearmanr(a, b).statistic)


def fit(
    dataset: str | Path | list,
    model_config=None,
    config: FitConfig = FitConfig(),
    on_epoch: Callable[[dict], None] | None = None,
    workers: int = 1,
):
    """Train VIN on ``dataset``; returns a :class:`nbvplan.model.VINBundle` with its training log.

    ``dataset``: one dataset folder, or a list of them fitted as one (see :func:`open_datasets`):
    their (mesh, stage) groups are pooled, in the order named, for the label bins, the channel
    statistics and the batches of every epoch, and their validation groups for the validation.

    Under ``torchrun`` (``WORLD_SIZE`` > 1) it trains data-parallel with torch DDP, on one or many
    machines: every rank takes its share of each epoch's (mesh, stage) batches, gradients are
    averaged over the ranks at each step (gloo on CPU, NCCL on CUDA, one GPU per local rank), and
    rank 0 validates; the bundle of every rank holds the same weights.

    An ensemble (``model_config.members`` = M > 1) is M independent fits, member k with seed
    ``config.seed + k`` (its own initial weights, batch order and mirror stream), each at one torch
    thread, so member k is bit for bit ``fit`` of that seed run at one thread, whatever ``workers``
    is; ``workers`` > 1 fits members side by side in that many processes. Its log holds every
    member's epochs (``"member"`` in each entry) and its ``validation`` is the ensemble's.
    """
    from .model import VINConfig

    cfg = model_config or VINConfig()
    if cfg.members == 1:
        return _fit_one(dataset, cfg, config, on_epoch)
    from .model import VINBundle, build_model, networks
    from .parallel import run_tasks

    opened = open_datasets(dataset)  # refused here, before any member starts
    single = dataclasses.replace(cfg, members=1)
    sources = [str(p) for p, _ in opened]
    tasks = [(sources, single, dataclasses.replace(config, seed=config.seed + k)) for k in range(cfg.members)]
    parts: list = [None] * cfg.members
    ddp = int(os.environ.get("WORLD_SIZE", "1")) > 1
    if ddp or workers == 1:  # in this process, one after another, logged live
        for k, task in enumerate(tasks):
            show = None if on_epoch is None else (lambda e, k=k: on_epoch(e | {"member": k}))
            parts[k] = _fit_member(task, show)
    else:  # side by side; each member's epochs are logged when it finishes
        for k, part in run_tasks(_fit_member, tasks, workers, ordered=True):
            parts[k] = part
            for entry in part[1]["log"]:
                if on_epoch is not None:
                    on_epoch(entry | {"member": k})
    for k, (_, m) in enumerate(parts):
        for entry in m["log"]:
            entry["member"] = k
    if ddp:
        import torch.distributed as dist

        dist.destroy_process_group()
    model = build_model(cfg)
    for net, (state, _) in zip(networks(model), parts):
        net.load_state_dict(state)
    model.eval()
    first = parts[0][1]
    meta = dict(first)
    meta["fit"] = first["fit"] | {"seed": config.seed, "member_seeds": [t[2].seed for t in tasks]}
    meta["log"] = [e for _, m in parts for e in m["log"]]
    if first["data"]["val_samples"]:
        dev = _fit_device(config)
        val = _labelled(load_groups(opened, "val"), LabelBinning.from_dict(first["labels"]), config)
        meta["validation"] = _validate(model.to(dev), val, config, dev, 1.0 / cfg.members)
        model.cpu()
    features = FeatureConfig(**opened[0][1]["settings"]["data"]["features"])
    return VINBundle(model, cfg, features, meta)


def _fit_device(config: FitConfig):
    """The torch device of ``config.device``: ``"auto"`` is CUDA when torch sees it, else the CPU."""
    import torch

    from .scoring.raster import default_device

    return default_device() if config.device == "auto" else torch.device(config.device)


def _labelled(groups: list[dict], binning: LabelBinning, config: FitConfig) -> list[dict]:
    """``groups`` with each one's ordinal ``label`` (int64, (n,)) from ``binning`` and, for the listwise
    term, its decision z-score ``z`` (float32, (n,)); each group is one (mesh, stage) decision (one
    z-score group for labels by view)."""
    for g in groups:
        g["label"] = binning.labels(g["rri"], g["base"])
        if config.listwise > 0:
            g["z"] = decision_zscore(g["rri"]).astype(np.float32)
    return groups


def _fit_member(args, on_epoch: Callable[[dict], None] | None = None):
    """One ensemble member (a top-level task for :func:`nbvplan.parallel.run_tasks`), at one thread:
    ``(dataset, VINConfig, FitConfig)`` -> ``(state_dict, meta)``."""
    import torch

    dataset, cfg, config = args
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        bundle = _fit_one(dataset, cfg, config, on_epoch, keep_group=True)
    finally:
        torch.set_num_threads(threads)
    return bundle.model.state_dict(), bundle.meta


def _loss(logits, g, label, config: FitConfig, device):
    from .model import coral_loss, listwise_loss

    loss = coral_loss(logits, label)
    if config.listwise > 0:
        import torch

        loss = loss + config.listwise * listwise_loss(logits, torch.as_tensor(g["z"], device=device), config.temperature)
    return loss


def _tensors(g, device):
    """``(grid, empty, base, pose, label)`` of one group on ``device``; pose None where the group has none."""
    import torch

    return (
        torch.as_tensor(g["grid"].astype(np.float32), device=device),
        torch.as_tensor(g["empty"], device=device),
        torch.as_tensor(g["base"].astype(np.float32), device=device),
        torch.as_tensor(g["pose"], device=device) if "pose" in g else None,
        torch.as_tensor(g["label"], device=device),
    )


def _validate(model, groups: list[dict], config: FitConfig, device, per_member: float = 1.0) -> dict:
    """Held-out metrics of ``model`` on labelled (mesh, stage) ``groups``: loss (per member),
    Spearman of the expected rank against the oracle RRI (per stage too), how often the top choice
    is in the oracle's top 5, and its RRI over the best (per stage too)."""
    import torch

    from .model import expected_rank

    was_training = model.training
    model.eval()
    losses, rhos, hits, shares = [], [], [], []
    by_stage: dict[int, list[float]] = {}
    share_by_stage: dict[int, list[float]] = {}
    with torch.no_grad():
        for g in groups:
            grid, empty, base, pose, label = _tensors(g, device)
            logits = model(grid, empty, base, pose)
            losses.append(float(_loss(logits, g, label, config, device)) * per_member)
            score = expected_rank(logits).cpu().numpy()
            rho = spearman(score, g["rri"])
            rhos.append(rho)
            by_stage.setdefault(int(g["base"][0]), []).append(rho)
            top = int(np.argmax(score))
            hits.append(float(top in set(np.argsort(-g["rri"])[:5].tolist())))
            if g["rri"].max() > 0:
                shares.append(float(g["rri"][top] / g["rri"].max()))
                share_by_stage.setdefault(int(g["base"][0]), []).append(shares[-1])
    model.train(was_training)
    return {
        "loss": float(np.mean(losses)) if losses else float("nan"),
        "spearman": float(np.nanmean(rhos)) if rhos else float("nan"),
        "spearman_by_stage": {str(k): float(np.nanmean(v)) for k, v in sorted(by_stage.items())},
        "top1_in_oracle_top5": float(np.mean(hits)) if hits else float("nan"),
        "top1_rri_share": float(np.mean(shares)) if shares else float("nan"),
        "top1_rri_share_by_stage": {str(k): float(np.mean(v)) for k, v in sorted(share_by_stage.items())},
    }


def _fit_one(dataset, cfg, config: FitConfig, on_epoch, keep_group: bool = False):
    """One VIN (see :func:`fit`); ``keep_group`` leaves a DDP process group up for the next member."""
    import torch

    from .features import mirror_grid
    from .model import VINBundle, build_model, networks

    opened = open_datasets(dataset)
    named = ", ".join(f"'{p}'" for p, _ in opened)
    meshes = dataset_meshes(opened)
    category_weight = {str(k): float(w) for k, w in config.category_weights}
    category_of = {key: entry["category"] for key, entry in meshes.items()}
    unknown = sorted(set(category_weight) - set(category_of.values()))
    if unknown:
        raise InputError(
            f"category {unknown[0]!r} (--category-weight) is not in dataset {named} "
            f"(it has {', '.join(sorted(set(category_of.values())))}); name one of those"
        )
    train = load_groups(opened, "train")
    val = load_groups(opened, "val")
    if not train:
        raise InputError(f"dataset {named} has no training samples; run 'nbvplan train data' on some meshes first")
    if cfg.pose and any("pose" not in g for g in train + val):
        raise InputError(
            f"dataset {named} has no pose features (made by an nbvplan before they were stored); "
            "rerun 'nbvplan train data' into a new --out, or fit without --pose"
        )
    channels = int(train[0]["grid"].shape[1])
    if channels != cfg.in_channels:
        raise InputError(f"dataset {named} has {channels} feature channels, the VIN reads {cfg.in_channels}; build the VIN for {channels}")
    binning = LabelBinning.from_groups(train, cfg.classes, config.labels)
    _labelled(train + val, binning, config)
    device = _fit_device(config)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = 0
    if world > 1:
        import torch.distributed as dist

        if not dist.is_initialized():
            dist.init_process_group(backend="nccl" if device.type == "cuda" else "gloo")
        rank = dist.get_rank()
        if device.type == "cuda":
            device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
            torch.cuda.set_device(device)
    torch.manual_seed(config.seed)
    model = build_model(cfg).to(device)
    mean, std = channel_stats([g["grid"] for g in train])
    for member in networks(model):
        member.grid_mean.copy_(torch.as_tensor(mean))
        member.grid_std.copy_(torch.as_tensor(std + np.float32(1e-3)))
    net = model
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel

        net = DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    steps = max(1, len(train) // world)  # the same number of steps on every rank
    opt = torch.optim.AdamW(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, config.epochs * steps))
    rng = np.random.default_rng(config.seed)
    flips = np.random.default_rng([config.seed, 1])  # only drawn from with mirror_augment
    stage_weight = {int(k): float(w) for k, w in config.stage_weights}

    log = []
    t0 = time.perf_counter()
    model.train()
    for epoch in range(config.epochs):
        order = rng.permutation(len(train))  # the same on every rank (same seed)
        if world > 1:
            order = order[rank::world][:steps]
        batch_losses = []
        for i in order:
            grid, empty, base, pose, label = _tensors(train[i], device)
            if config.mirror_augment and flips.random() < 0.5:
                grid = mirror_grid(grid)
            loss = _loss(net(grid, empty, base, pose), train[i], label, config, device)
            opt.zero_grad()
            weight = stage_weight.get(int(train[i]["base"][0]), 1.0) * category_weight.get(category_of[train[i]["mesh"]], 1.0)
            (loss * weight).backward()
            opt.step()
            sched.step()
            batch_losses.append(loss.item())
        if world > 1:  # the epoch's losses over all ranks, in step order
            import torch.distributed as dist

            gathered: list = [None] * world
            dist.all_gather_object(gathered, batch_losses)
            batch_losses = [x for step in zip(*gathered) for x in step]
        q = max(1, len(batch_losses) // 4)
        entry = {
            "epoch": epoch + 1,
            "train_loss": float(np.mean(batch_losses)),
            "train_loss_first_quarter": float(np.mean(batch_losses[:q])),
            "train_loss_last_quarter": float(np.mean(batch_losses[-q:])),
            "val": _validate(model, val, config, device) if val and rank == 0 else None,
            "seconds": time.perf_counter() - t0,
        }
        log.append(entry)
        if on_epoch is not None:
            on_epoch(entry)
    model.eval()
    model.cpu()
    if world > 1:
        import torch.distributed as dist

        dist.barrier()
        if not keep_group:
            dist.destroy_process_group()
    splits = {s: sorted(k for k, e in meshes.items() if e["split"] == s) for s in ("train", "val")}
    if len(opened) == 1:
        sources: dict = {"settings": opened[0][1]["settings"]}
    else:  # each dataset's settings, e.g. a base dataset and one steered by a VIN
        sources = {"datasets": [{"path": str(p), "meshes": len(m["meshes"]), "settings": m["settings"]} for p, m in opened]}
    meta = {
        "nbvplan_version": __version__,
        "labels": binning.to_dict(),
        "fit": dataclasses.asdict(config) | {"world_size": world},
        "data": {
            **sources,
            "train_meshes": len(splits["train"]),
            "val_meshes": len(splits["val"]),
            "train_samples": int(sum(len(g["rri"]) for g in train)),
            "val_samples": int(sum(len(g["rri"]) for g in val)),
            "val_mesh_list": splits["val"],
        },
        "log": log,
        "validation": log[-1]["val"] if log else None,
    }
    feats = FeatureConfig(**opened[0][1]["settings"]["data"]["features"])
    return VINBundle(model, cfg, feats, meta)


@dataclass(frozen=True)
class TrainAllConfig:
    """Everything ``nbvplan train all`` does; the shipped weights record the values used."""

    houses: int = 120
    """Procedural houses generated for training (seeds 0..houses-1)."""
    real_root: str | None = None
    """Folder of real meshes (e.g. ../shared/meshes); None for houses only."""
    real_count: int = 36
    """Real meshes taken from it (category-balanced, see :func:`nbvplan.evaluation.sample_meshes`)."""
    val_every: int = 5
    """Every n-th mesh (in sorted order) is held out for validation."""
    workers: int = 2
    gt_max_points: int = 150_000
    """Ground-truth points per mesh for the oracle labels: as many as evaluation uses, so the labels
    are the RRI of the metric VIN is judged by (with the reconstruction voxel at 1/500 of the
    diagonal, 40k points would space the ground truth wider than the voxels)."""
    accuracy: str = "surface"
    """Accuracy of the labels' metric (:attr:`nbvplan.scene.SceneConfig.accuracy`): ``surface`` (the
    shipped weights) or ``samples``; plan and evaluate with the same ``--accuracy``."""
    data: DataConfig = field(default_factory=DataConfig)
    fit: FitConfig = field(default_factory=FitConfig)
    quick: bool = False
    """2 meshes, 1 epoch, 3 stages, a small scene: a smoke test of the whole pipeline."""

    def data_config(self) -> DataConfig:
        """How the recipe rolls out oracle data (3 stages when ``quick``)."""
        return dataclasses.replace(self.data, stages=3) if self.quick else self.data

    def scene_config(self):
        """The :class:`nbvplan.scene.SceneConfig` of the recipe's data (a small scene when ``quick``)."""
        from .candidates import ShellConfig
        from .scene import SceneConfig

        scene = SceneConfig(gt_max_points=self.gt_max_points, accuracy=self.accuracy)
        return dataclasses.replace(scene, width=128, height=128, shells=ShellConfig(count=40)) if self.quick else scene


def train_all(config: TrainAllConfig, out: str | Path, weights: str | Path, model_config=None, command: str = "", on_event=None):
    """Generate houses, roll out oracle data, fit VIN and write ``weights``; returns the bundle."""
    from .evaluation import sample_meshes
    from .houses import generate_house, write_mesh
    from .model import save_weights
    out = Path(out)
    t0 = time.perf_counter()
    houses_dir = out / "houses"
    houses_dir.mkdir(parents=True, exist_ok=True)
    n_houses = 2 if config.quick else config.houses
    meshes: list[tuple[Path, str]] = []
    for i in range(n_houses):
        p = houses_dir / f"house_{i:04d}.obj"
        if not p.exists():
            write_atomic(p, lambda tmp, i=i: write_mesh(generate_house(i), tmp))
        meshes.append((p, "houses"))
    if config.real_root and not config.quick:
        for p in sample_meshes(Path(config.real_root), config.real_count, offset=0):
            meshes.append((p, p.parent.name))
    listed = assign_splits(meshes, config.val_every)
    if config.quick:
        listed = [(listed[0][0], listed[0][1], "train"), (listed[1][0], listed[1][1], "val")]
    t1 = time.perf_counter()
    manifest = build_dataset(listed, out / "dataset", config.data_config(), config.workers, on_event, config.scene_config())
    t2 = time.perf_counter()
    fit_cfg = dataclasses.replace(config.fit, epochs=1) if config.quick else config.fit
    bundle = fit(out / "dataset", model_config, fit_cfg, on_event, config.workers)
    t3 = time.perf_counter()
    bundle.meta["command"] = command
    bundle.meta["train_all"] = json.loads(json.dumps(dataclasses.asdict(config)))
    bundle.meta["seconds"] = {"generate": t1 - t0, "data": t2 - t1, "fit": t3 - t2, "total": t3 - t0}
    bundle.meta["data"]["meshes"] = {k: {"category": e["category"], "split": e["split"]} for k, e in manifest["meshes"].items()}
    save_weights(bundle, weights)
    return bundle
