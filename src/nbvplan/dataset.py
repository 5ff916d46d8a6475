"""VIN's training data: oracle rollouts, stage-wise ordinal labels, shards on disk, train/val splits.

For each mesh, one capture trajectory mixes oracle, coverage and random steps (so that VIN sees the
states it meets when planning); at each stage it stores, for every unvisited candidate, its
features and its exact oracle RRI. One shard per mesh plus a manifest; a finished mesh is not
redone, so an interrupted run resumes; meshes run in parallel processes.

Labels (paper section 3.4): group the RRIs by capture stage (number of views so far), turn each
into a z-score within its group, soft-clip with tanh, and cut into 15 equal-frequency classes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .errors import InputError
from .features import FeatureConfig, candidate_features
from .io import write_json_atomic, write_npz_atomic
from .mesh import load_mesh
from .parallel import run_tasks
from .policy import base_views
from .scene import Scene, SceneConfig
from .scoring import make_scorer
from .state import PlanState

# torch is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

DATASET_FORMAT = "nbvplan-dataset-1"


@dataclass(frozen=True)
class DataConfig:
    """How oracle data is rolled out."""

    stages: int = 9
    """Capture stages recorded per trajectory: 2 base views, then up to ``2 + stages - 1`` views."""
    p_oracle: float = 0.5
    """Probability that a step follows the oracle; else coverage (``p_coverage``) or random."""
    p_coverage: float = 0.25
    features: FeatureConfig = field(default_factory=FeatureConfig)
    seed: int = 0
    scale_to: float | None = None
    """Each mesh is scaled about the origin so that its longest side is this many metres before the
    rollout (None: as in its file), e.g. 1.5 to train for a hand-held depth sensor's working range."""

    def __post_init__(self):
        if self.scale_to is not None and not (math.isfinite(self.scale_to) and self.scale_to > 0):
            raise InputError(f"--scale-to {self.scale_to} is not a positive length; give metres, e.g. 1.5")
        if self.stages < 1:
            raise InputError(f"--stages {self.stages}: must be at least 1; record at least one stage per mesh")
        shares = (self.p_oracle, self.p_coverage)
        if not all(math.isfinite(x) and x >= 0 for x in shares) or sum(shares) > 1 + 1e-9:
            raise InputError(f"step shares p_oracle {self.p_oracle} and p_coverage {self.p_coverage} must be at least 0 and add up to at most 1")


LABEL_TARGETS = ("rri", "remaining")
"""What the labels rank: ``rri``, each candidate's RRI (the paper, the shipped weights); ``remaining``,
its remaining error against the best candidate of its decision, ``-log((1 - rri) / (1 - best))``."""

def check_label_target(target: str) -> str:
    """``target`` if it is one of :data:`LABEL_TARGETS`; an :class:`InputError` naming them otherwise."""
    if target not in LABEL_TARGETS:
        raise InputError(f"labels {target!r} are not one of {', '.join(LABEL_TARGETS)}")
    return target


REMAINING_FLOOR = 1e-6
"""The smallest remaining error ``1 - rri`` the ``remaining`` labels take, so a perfect candidate's is finite."""


@dataclass
class LabelBinning:
    """The paper's labels: the RRI's z-score over its capture stage, a tanh soft clip, equal-frequency bins.

    The z-score is taken over all RRIs of a capture stage (views so far), across meshes, with the
    mean and std saved. With ``target`` ``"remaining"`` the value binned is not the RRI but
    ``-log((1 - rri) / (1 - best))``, ``best`` the largest RRI of the candidate's decision (0 for
    the best, ``1 - rri`` floored at :data:`REMAINING_FLOOR`): a candidate is ranked by how many
    times the best one's remaining error it leaves, so that where the best gains 0.99 one at 0.89
    (11 times the error) is not in the same class, as it can be on the RRI's scale.
    """

    stats: dict[int, tuple[float, float]]
    """Stage (views so far) -> (mean, std) of the value binned."""
    edges: np.ndarray
    """(K-1,) increasing bin edges on tanh(z)."""
    target: str = "rri"
    """:data:`LABEL_TARGETS`: the RRI, or the remaining error within each decision."""

    @staticmethod
    def values(rri: np.ndarray, target: str = "rri") -> np.ndarray:
        """``(N,) float64`` value binned for the candidates ``rri`` ``(N,)`` of one decision."""
        rri = np.asarray(rri, dtype=np.float64)
        if check_label_target(target) == "rri":
            return rri
        left = np.maximum(1.0 - rri, REMAINING_FLOOR)
        return np.log(left.min()) - np.log(left) if len(left) else left

    @classmethod
    def fit(cls, rri: np.ndarray, stage: np.ndarray, classes: int = 15, target: str = "rri") -> "LabelBinning":
        """Fit on ``rri`` ``(N,) float`` with the stage ``(N,) int`` of each sample; for ``target``
        ``"remaining"``, ``rri`` is already :meth:`values` of each decision."""
        rri, stage = np.asarray(rri, dtype=np.float64), np.asarray(stage)
        if len(rri) < classes:
            raise InputError(f"only {len(rri)} training samples; need at least {classes}: add meshes to the dataset")
        stats = {}
        for s in np.unique(stage):
            v = rri[stage == s]
            stats[int(s)] = (float(v.mean()), float(max(v.std(), 1e-12)))
        b = cls(stats, np.zeros(classes - 1), target)
        b.edges = np.quantile(b.squash(rri, stage), np.arange(1, classes) / classes)
        return b

    @classmethod
    def from_groups(cls, groups: list[dict], classes: int = 15, target: str = "rri") -> "LabelBinning":
        """:meth:`fit` on the (mesh, stage) ``groups`` of :func:`load_split` (each with ``rri``
        ``(n,)`` and ``base`` ``(n,)``, one decision), as ``train fit`` fits its labels."""
        values = np.concatenate([cls.values(g["rri"], target) for g in groups])
        return cls.fit(values, np.concatenate([g["base"] for g in groups]), classes, target)

    def squash(self, rri: np.ndarray, stage: np.ndarray) -> np.ndarray:
        """``(N,) float64`` tanh of the z-score of the values (stages not seen in fitting use the nearest stage)."""
        rri = np.asarray(rri, dtype=np.float64)
        known = np.array(sorted(self.stats))
        near = known[np.abs(np.asarray(stage)[:, None] - known[None, :]).argmin(axis=1)]
        mean = np.array([self.stats[int(s)][0] for s in near])
        std = np.array([self.stats[int(s)][1] for s in near])
        return np.tanh((rri - mean) / std)

    def labels(self, rri: np.ndarray, stage: np.ndarray) -> np.ndarray:
        """``(N,) int64`` class 0..K-1 of each candidate's RRI ``(N,)`` (for ``target``
        ``"remaining"``, the candidates of one decision)."""
        return np.searchsorted(self.edges, self.squash(self.values(rri, self.target), stage), side="right").astype(np.int64)

    def to_dict(self) -> dict:
        out = {"by": "stage", "stats": {str(k): list(v) for k, v in self.stats.items()}, "edges": self.edges.tolist()}
        return out | ({"target": self.target} if self.target != "rri" else {})

    @classmethod
    def from_dict(cls, d: dict) -> "LabelBinning":
        if d.get("by", "stage") != "stage" or d.get("target", "rri") not in LABEL_TARGETS:
            raise InputError(f"labels by {d.get('by')!r} of {d.get('target', 'rri')!r} are not made by this nbvplan; retrain the weights with 'nbvplan train all'")
        stats = {int(k): (float(v[0]), float(v[1])) for k, v in d["stats"].items()}
        return cls(stats, np.asarray(d["edges"], dtype=np.float64), d.get("target", "rri"))


def assign_splits(meshes: list[tuple[Path, str]], val_every: int) -> list[tuple[Path, str, str]]:
    """Sort ``[(path, category)]`` by path and hold out every ``val_every``-th mesh for validation."""
    ordered = sorted(meshes, key=lambda m: str(m[0]))
    return [(p, c, "val" if i % val_every == val_every - 1 else "train") for i, (p, c) in enumerate(ordered)]


def mesh_seed(name: str, seed: int) -> int:
    """The seed of the rollout of the mesh named ``name`` in a dataset of seed ``seed``."""
    return zlib.crc32(f"{name}:{seed}".encode()) & 0x7FFFFFFF


def rollout_mesh(path: str, config: DataConfig, scene_config: SceneConfig | None = None) -> dict[str, np.ndarray]:
    """Oracle data of one mesh: features and exact RRI of every unvisited candidate at every stage.

    Returns ``grid`` (N, 11, G, G) float16, ``empty`` (N, 2) float32, ``base`` (N,) int16 (views
    before the decision), ``rri`` (N,) float32, ``group`` (N,) int32 (one per stage) and
    ``candidate`` (N,) int16.
    """
    mesh = load_mesh(path, scale_to=config.scale_to)
    scene = Scene(mesh, scene_config or SceneConfig())
    oracle, coverage = make_scorer("oracle"), make_scorer("coverage")
    oracle.reset(scene, 0)
    coverage.reset(scene, 0)
    rng = np.random.default_rng(mesh_seed(mesh.name, config.seed))
    out: dict[str, list] = {k: [] for k in ("grid", "empty", "base", "rri", "group", "candidate")}
    n = len(scene.candidates)
    state = PlanState.start(scene, base_views(scene, int(rng.integers(1 << 30))))
    for group in range(config.stages):
        rri = oracle.score(state)
        feats = candidate_features(state, config.features)
        keep = np.flatnonzero(~state.visited)
        out["grid"].append(feats.grid[keep].astype(np.float16))
        out["empty"].append(feats.empty[keep])
        out["base"].append(np.full(len(keep), len(state.order), dtype=np.int16))
        out["rri"].append(rri[keep].astype(np.float32))
        out["group"].append(np.full(len(keep), group, dtype=np.int32))
        out["candidate"].append(keep.astype(np.int16))
        u = rng.random()
        if u < config.p_oracle:
            scores = rri
        elif u < config.p_oracle + config.p_coverage:
            scores = coverage.score(state)
        else:
            scores = rng.random(n)
        scores = np.where(state.visited, -np.inf, scores)
        state.add_view(int(np.argmax(scores)))
    return {k: np.concatenate(v) for k, v in out.items()}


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

_REMOVED = {"data": {"trajectories": 1, "p_vin": 0.0, "vin_weights": None, "vin_sha256": None}}
"""Settings this nbvplan no longer has, at the value that makes a dataset as this nbvplan makes it:
a dataset recorded with that value reads as one made today; with another it is refused."""


def _with_defaults(stored: dict, where: str = "the dataset") -> dict:
    """Stored dataset settings as this nbvplan reads them: fields added since (absent there) at the
    value they were added with, removed fields dropped where they hold the value this nbvplan uses
    (an :class:`InputError` naming the setting where they do not)."""
    defaults = {"data": json.loads(json.dumps(dataclasses.asdict(DataConfig()))), "scene": json.loads(json.dumps(dataclasses.asdict(SceneConfig())))}
    for part, fields in _ADDED_AS.items():
        defaults[part].update(fields)
    out = json.loads(json.dumps(stored))
    for part, d in defaults.items():
        if isinstance(out.get(part), dict):
            out[part] = {**{k: v for k, v in d.items() if k not in out[part]}, **out[part]}
    for part, fields in _REMOVED.items():
        for k, same in fields.items():
            if isinstance(out.get(part), dict) and k in out[part] and out[part].pop(k) != same:
                raise InputError(f"{where} was made with {k} = {stored[part][k]!r}, a setting this nbvplan no longer has; rebuild it with 'nbvplan train data'")
    return out


def stored_configs(manifest: dict) -> tuple[DataConfig, SceneConfig]:
    """``(DataConfig, SceneConfig)`` a dataset was made with, from its manifest's settings (fields
    added since at their defaults): rolling its meshes out again with them gives the same shards."""
    settings = _with_defaults(manifest["settings"])
    data = dict(settings["data"])
    return DataConfig(**{**data, "features": FeatureConfig(**data["features"])}), SceneConfig.from_dict(settings["scene"])


def build_dataset(
    meshes: list[tuple[Path, str, str]],
    out: str | Path,
    config: DataConfig = DataConfig(),
    workers: int = 1,
    on_mesh: Callable[[dict], None] | None = None,
    scene_config: SceneConfig | None = None,
    ray_address: str | None = None,
) -> dict:
    """Roll out oracle data for ``meshes`` ``[(path, category, split)]`` into ``out``; resumable.

    Meshes run in ``workers`` processes or on Ray at ``ray_address`` (:mod:`nbvplan.parallel`).

    Returns the manifest. A mesh whose shard is already listed in the manifest is skipped; the
    manifest is rewritten atomically after each mesh, so an interrupted run loses at most the
    meshes in flight.
    """
    out = Path(out)
    (out / "shards").mkdir(parents=True, exist_ok=True)
    scene_config = scene_config or SceneConfig()
    settings = {"data": dataclasses.asdict(config), "scene": dataclasses.asdict(scene_config)}
    manifest_path = out / "manifest.json"
    if manifest_path.exists():
        manifest = read_manifest(out)
        if _with_defaults(manifest["settings"], f"dataset '{out}'") != json.loads(json.dumps(settings)):
            raise InputError(f"dataset '{out}' was made with other settings; give a new --out or the same settings")
        manifest["settings"] = json.loads(json.dumps(settings))
    else:
        manifest = {"format": DATASET_FORMAT, "nbvplan_version": __version__, "settings": settings, "meshes": {}}
    todo = []
    for path, category, split in meshes:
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

    write_json_atomic(manifest_path, manifest)
    for i, res in run_tasks(_dataset_worker, args, workers, ray_address, ordered=True):
        record(todo[i], res)
    return manifest


def read_manifest(path: str | Path) -> dict:
    """The ``manifest.json`` of the dataset folder ``path``; an :class:`InputError` for anything else."""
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


CAPTURE_SETTINGS = (("scene", "depth_noise"), ("scene", "noise_seed"), ("data", "scale_to"))
"""The settings of how a dataset's meshes were seen (the sensor's noise, the meshes' size), in which
datasets fitted together may differ: they change what the captures hold, not what a feature means."""


def capture_of(settings: dict) -> dict:
    """``{"depth_noise", "noise_seed", "scale_to"}`` of a dataset's stored ``settings``."""
    full = _with_defaults({"data": {}, "scene": {}} | settings)
    return {k: full[part][k] for part, k in CAPTURE_SETTINGS}


def mesh_key(path: str, capture: dict) -> str:
    """The name a mesh's data goes by in a fit: its path, with the capture appended where the data
    is not noise-free and unscaled, e.g. ``'m.obj @ realsense noise (seed 0), scaled to 1.5 m'``;
    :func:`mesh_path` reads the path back."""
    parts = []
    if capture["depth_noise"] != "none":
        parts.append(f"{capture['depth_noise']} noise (seed {capture['noise_seed']})")
    if capture["scale_to"] is not None:
        parts.append(f"scaled to {capture['scale_to']:g} m")
    return f"{path} @ {', '.join(parts)}" if parts else path


def mesh_path(key: str) -> str:
    """The mesh file of a :func:`mesh_key`."""
    return key.split(" @ ", 1)[0]


def read_datasets(paths) -> dict:
    """One manifest for the dataset folders ``paths`` (a sequence of ``str | Path``) read as one.

    The union of their meshes, each entry's ``shard`` the absolute path of its file (so
    :func:`load_split` reads it whatever folder it is given) and its key the :func:`mesh_key` of
    its dataset's capture; ``sources`` the folders in order, ``captures`` each one's
    :func:`capture_of`, and the first folder's settings with ``data.stages`` the largest. They must
    have been made with the same settings but for the stages recorded and the capture
    (:data:`CAPTURE_SETTINGS`): a mesh rolled out to fewer stages holds the first decisions of the
    longer rollout, row for row (:func:`rollout_mesh` draws each step's randomness in order), and a
    noisy or rescaled rollout is the same task seen through another sensor. A mesh may be in
    several datasets of different captures if it has the same split in each (else the validation
    would see a training mesh). An :class:`InputError` for other settings, a mesh in two datasets
    of the same capture, or in two splits.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("no dataset given; name at least one folder made by 'nbvplan train data'")
    manifests = [read_manifest(p) for p in paths]

    def comparable(settings: dict, path: Path) -> dict:
        out = _with_defaults(settings, f"dataset '{path}'")
        out["data"].pop("stages", None)
        for part, k in CAPTURE_SETTINGS:
            out[part].pop(k, None)
        return out

    first = manifests[0]
    meshes: dict[str, dict] = {}
    splits: dict[str, tuple[str, Path]] = {}
    captures = []
    for i, (path, manifest) in enumerate(zip(paths, manifests)):
        if i > 0 and comparable(manifest["settings"], path) != comparable(first["settings"], paths[0]):
            raise InputError(f"dataset '{path}' was made with other settings than '{paths[0]}'; roll it out again with the same 'nbvplan train data' options")
        capture = capture_of(manifest["settings"])
        captures.append(capture)
        for key, entry in manifest["meshes"].items():
            name = mesh_key(key, capture)
            if name in meshes:
                raise InputError(f"mesh '{name}' is in two of the datasets; give each mesh's data once")
            split, where = splits.setdefault(key, (entry["split"], path))
            if split != entry["split"]:
                raise InputError(
                    f"mesh '{key}' is in the {split} split of '{where}' but the {entry['split']} split of '{path}'; "
                    "roll both out with the same list of meshes so that each keeps its split"
                )
            shard = str((path / entry["shard"]).resolve()) if len(paths) > 1 else entry["shard"]
            meshes[name] = dict(entry, shard=shard)
    merged = dict(first, meshes=meshes)
    if len(paths) > 1:
        settings = json.loads(json.dumps(first["settings"]))
        settings["data"]["stages"] = max(int(m["settings"]["data"]["stages"]) for m in manifests)
        merged |= {"settings": settings, "sources": [str(p) for p in paths]}
    if any(c != captures[0] for c in captures):
        merged["captures"] = captures
    return merged


def load_split(
    path: str | Path, manifest: dict, split: str, keys: tuple[str, ...] = ("grid", "empty", "base", "rri"),
    stages: tuple[int, ...] = (),
) -> list[dict]:
    """Groups ``[{grid, empty, base, rri, mesh}]`` (one per mesh and stage) of one split (``"train"``
    or ``"val"``) of the dataset at ``path``, in sorted mesh order; ``keys`` names the arrays read
    (e.g. ``("base", "rri")`` to skip the features). A shard's path is relative to ``path``, or
    absolute (the manifest of several datasets, :func:`read_datasets`). ``stages``: only the groups
    of decisions taken at these capture stages (views captured), the others never held in memory
    (empty: every group)."""
    path = Path(path)
    groups = []
    for key, entry in sorted(manifest["meshes"].items()):
        if entry["split"] != split:
            continue
        with np.load(path / entry["shard"]) as d:
            base = d["base"]
            rows = np.isin(base, stages) if stages else slice(None)
            data = {k: (base if k == "base" else d[k])[rows] for k in (*keys, "group") if k in d.files}
        for gid in np.unique(data["group"]):
            m = data["group"] == gid
            groups.append({k: data[k][m] for k in keys if k in data} | {"mesh": key})
    return groups
