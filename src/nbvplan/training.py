"""Fitting VIN by imitation of the oracle: CORAL on the stage-wise labels, ensembles, DDP, and the
``train all`` recipe of the shipped weights (houses, oracle data, fit).

The data it fits is made by :mod:`nbvplan.dataset`.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .candidates import ShellConfig
from .dataset import DataConfig, LabelBinning, assign_splits, build_dataset, check_label_target, load_split, mesh_path, read_datasets
from .errors import InputError
from .features import FeatureConfig
from .houses import generate_house, write_mesh
from .io import file_digest, write_atomic
from .mesh_files import sample_meshes
from .model import VINBundle, VINConfig, build_model, coral_loss, default_device, expected_rank, load_weights, networks, save_weights
from .parallel import run_tasks
from .scene import SceneConfig

# torch is imported inside the functions that use it: importing this module (as the CLI does) stays fast.


@dataclass(frozen=True)
class FitConfig:
    """Training settings (paper: AdamW, lr 1e-3, cosine annealing, one batch per mesh and stage)."""

    epochs: int = 14
    lr: float = 1e-3
    weight_decay: float = 1e-2
    """AdamW's decoupled weight decay (the shipped recipe's)."""
    seed: int = 0
    device: str = "auto"
    """``auto`` (CUDA when torch sees it), ``cpu`` or ``cuda``."""
    stage_weights: tuple[tuple[int, float], ...] = ()
    """``(stage, weight)`` pairs: the loss of a batch of that capture stage (views captured before
    the decision) is multiplied by the weight, to put the fit's effort on the decisions of a view
    budget (stages not listed: 1; empty: every batch alike, as the paper). The logged losses are
    unweighted."""
    labels: str = "rri"
    """What the ordinal labels rank (:data:`nbvplan.dataset.LABEL_TARGETS`): ``rri``, the candidate's
    RRI binned over its stage (the paper, the shipped weights), or ``remaining``, its remaining error
    against the best candidate of its decision (:class:`nbvplan.dataset.LabelBinning`)."""
    val_every: int = 1
    """Validate on the held-out split after every this many epochs, and always after the last (0:
    after the last only, which saves the earlier epochs' validation passes; the weights are the
    same either way, only the log's earlier epochs lack their validation)."""
    stages: tuple[int, ...] = ()
    """Fit only the decisions taken at these capture stages (views captured before the decision);
    empty: every stage. The labels' bins and the input statistics are then those stages' own, and
    ``stage_weights`` do not apply (one stage has nothing to weigh against). An ensemble's members
    with stages of their own (:attr:`nbvplan.model.VINConfig.member_stages`) are fitted so."""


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


def _sources(dataset) -> tuple[str, ...]:
    """The dataset folders of ``fit``'s ``dataset``: one ``str | Path``, or a sequence of them."""
    if isinstance(dataset, (str, Path)):
        return (str(dataset),)
    return tuple(str(d) for d in dataset)


def _names(sources: tuple[str, ...]) -> str:
    """``'a'`` or ``'a', 'b'``: the dataset folders as error messages name them."""
    return ", ".join(f"'{s}'" for s in sources)


def _own_stages(cfg: VINConfig) -> tuple[tuple[int, ...], ...]:
    """The stages each member of ``cfg`` decides alone (``()``: every other stage), one per member."""
    return cfg.member_stages or ((),) * cfg.members


def _kept(beside: str | Path, cfg: VINConfig, manifest: dict) -> VINBundle:
    """The weights ``beside`` whose members :func:`fit` keeps as the first of ``cfg``'s, checked
    against ``cfg`` (the same network sizes and classes, more members, the first ones deciding the
    same stages) and the dataset's feature settings."""
    kept = load_weights(beside)
    shape = dataclasses.replace(cfg, members=1, member_stages=())
    if dataclasses.replace(kept.config, members=1, member_stages=()) != shape:
        raise InputError(f"weights '{beside}' have other network sizes or classes than the members to add; leave --hidden and --classes at theirs")
    if cfg.members <= kept.config.members or _own_stages(cfg)[: kept.config.members] != _own_stages(kept.config):
        raise InputError(f"the ensemble to fit must start with the {kept.config.members} members of '{beside}', deciding their stages, and add at least one")
    if kept.features != FeatureConfig(**manifest["settings"]["data"]["features"]):
        raise InputError(f"weights '{beside}' read other feature settings than the dataset; add members fitted on data made with the same settings")
    was = {mesh_path(k): e["split"] for k, e in kept.meta.get("data", {}).get("meshes", {}).items()}
    for key, entry in sorted(manifest["meshes"].items()):
        path = mesh_path(key)
        if was.get(path, entry["split"]) != entry["split"]:
            raise InputError(
                f"mesh '{path}' is in the {was[path]} split of the weights '{beside}' but the {entry['split']} split of the dataset; "
                "roll the data out with the list of meshes those weights were fitted on, so that each keeps its split"
            )
    return kept


def fit(
    dataset: str | Path | Sequence[str | Path],
    model_config: VINConfig | None = None,
    config: FitConfig = FitConfig(),
    on_epoch: Callable[[dict], None] | None = None,
    workers: int = 1,
    loss: Callable | None = None,
    beside: str | Path | None = None,
) -> VINBundle:
    """Train VIN on the dataset folder ``dataset`` (or several, read as one: :func:`nbvplan.dataset.read_datasets`);
    returns a :class:`nbvplan.model.VINBundle` with its training log.

    Under ``torchrun`` (``WORLD_SIZE`` > 1) it trains data-parallel with torch DDP, on one or many
    machines: every rank takes its share of each epoch's (mesh, stage) batches, gradients are
    averaged over the ranks at each step (gloo on CPU, NCCL on CUDA, one GPU per local rank), and
    rank 0 validates; the bundle of every rank holds the same weights.

    An ensemble (``model_config.members`` = M > 1) is M independent fits, member k with seed
    ``config.seed + k`` (its own initial weights and batch order), each at one torch thread, so
    member k is bit for bit ``fit`` of that seed run at one thread, whatever ``workers`` is;
    ``workers`` > 1 fits members side by side in that many processes. A member with stages of its
    own (``model_config.member_stages``) is fitted on those stages' decisions alone
    (:attr:`FitConfig.stages`). Its log holds every member's epochs (``"member"`` in each entry)
    and its ``validation`` is the ensemble's, each decision scored by the members that decide it.

    ``beside``: a weights file of M members that are the first M of ``model_config``'s, kept as
    they are; only the members after them are fitted (member k still with ``config.seed + k``).
    The result's JSON names the file in ``added_to`` (path, SHA-256, members, command); its
    ``member_labels`` and ``validation`` are the whole ensemble's, on ``dataset``.

    ``loss``: ``(logits (B, K-1), labels (B,) int64) -> scalar tensor``, the CORAL loss
    (:func:`nbvplan.model.coral_loss`) by default; a top-level function, so that member processes
    can run it.
    """
    cfg = model_config or VINConfig()
    loss = loss or coral_loss
    sources = _sources(dataset)
    manifest = read_datasets(sources)  # refused here, before any member starts
    check_label_target(config.labels)
    kept = _kept(beside, cfg, manifest) if beside is not None else None
    if cfg.members == 1:
        return _fit_one(sources, manifest, cfg, config, on_epoch, loss)
    offset = kept.config.members if kept is not None else 0
    single = dataclasses.replace(cfg, members=1, member_stages=())
    own = _own_stages(cfg)
    tasks = [
        (sources, single, dataclasses.replace(config, seed=config.seed + k, stages=own[k] or config.stages), loss)
        for k in range(offset, cfg.members)
    ]
    parts: list = [None] * len(tasks)
    ddp = int(os.environ.get("WORLD_SIZE", "1")) > 1
    if ddp or workers == 1:  # in this process, one after another, logged live
        for k, task in enumerate(tasks):
            show = None if on_epoch is None else (lambda e, k=k: on_epoch(e | {"member": offset + k}))
            parts[k] = _fit_member(task, show)
    else:  # side by side; each member's epochs are logged when it finishes
        for k, part in run_tasks(_fit_member, tasks, workers, ordered=True):
            parts[k] = part
            for entry in part[1]["log"]:
                if on_epoch is not None:
                    on_epoch(entry | {"member": offset + k})
    for k, (_, m) in enumerate(parts):
        for entry in m["log"]:
            entry["member"] = offset + k
    if ddp:
        import torch.distributed as dist

        dist.destroy_process_group()
    labels = [m["labels"] for _, m in parts]
    if kept is not None:
        labels = list(kept.meta.get("member_labels") or [kept.meta["labels"]] * offset) + labels
        parts = [(net.state_dict(), None) for net in networks(kept.model)] + parts
    model = build_model(cfg)
    for net, (state, _) in zip(networks(model), parts):
        net.load_state_dict(state)
    model.eval()
    first = parts[offset][1]
    meta = dict(first)
    meta["fit"] = first["fit"] | {"seed": config.seed, "member_seeds": [t[2].seed for t in tasks]}
    meta["log"] = [e for _, m in parts[offset:] for e in m["log"]]
    if cfg.member_stages:
        meta["fit"]["member_stages"] = [list(m) for m in cfg.member_stages]
        meta["member_labels"] = labels
    if kept is not None:
        meta["added_to"] = {"path": str(beside), "sha256": file_digest(beside).hex(), "members": offset, "command": kept.meta.get("command", "")}
        meta["labels"] = labels[0]
        meta["data"] = meta["data"] | {"meshes": dict(sorted((kept.meta.get("data", {}).get("meshes", {}) | meta["data"]["meshes"]).items()))}
    if first["data"]["val_samples"]:
        dev = _fit_device(config)
        binnings = [LabelBinning.from_dict(d) for d in labels]
        val = load_split(sources[0], manifest, "val", stages=config.stages)
        for g in val:  # each decision labelled with the bins of the members that decide it
            g["label"] = binnings[cfg.members_at(int(g["base"][0]))[0]].labels(g["rri"], g["base"])
        meta["validation"] = _validate(model.to(dev), val, dev, loss, cfg)
        model.cpu()
    features = FeatureConfig(**manifest["settings"]["data"]["features"])
    return VINBundle(model, cfg, features, meta)


def _fit_device(config: FitConfig):
    """The torch device of ``config.device``: ``"auto"`` is CUDA when torch sees it, else the CPU."""
    import torch

    return default_device() if config.device == "auto" else torch.device(config.device)


def _labelled(groups: list[dict], binning: LabelBinning) -> list[dict]:
    """``groups`` with each one's ordinal ``label`` ((n,) int64) from ``binning``."""
    for g in groups:
        g["label"] = binning.labels(g["rri"], g["base"])
    return groups


def _fit_member(args, on_epoch: Callable[[dict], None] | None = None):
    """One ensemble member (a top-level task for :func:`nbvplan.parallel.run_tasks`), at one thread:
    ``(dataset folders, VINConfig, FitConfig, loss)`` -> ``(state_dict, meta)``."""
    import torch

    sources, cfg, config, loss = args
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        bundle = _fit_one(sources, read_datasets(sources), cfg, config, on_epoch, loss, keep_group=True)
    finally:
        torch.set_num_threads(threads)
    return bundle.model.state_dict(), bundle.meta


def _validates(config: FitConfig, epoch: int) -> bool:
    """Whether the fit validates after epoch ``epoch`` (0-based) under ``config.val_every``."""
    last = epoch + 1 == config.epochs
    return last or (config.val_every > 0 and (epoch + 1) % config.val_every == 0)


def _tensors(g, device):
    """``(grid, empty, base, label)`` of one group on ``device`` (the grid cast from float16 by
    torch: the same float32 values as NumPy's cast, 4x faster)."""
    import torch

    return (
        torch.from_numpy(np.ascontiguousarray(g["grid"])).to(device=device, dtype=torch.float32),
        torch.as_tensor(g["empty"], device=device),
        torch.as_tensor(g["base"].astype(np.float32), device=device),
        torch.as_tensor(g["label"], device=device),
    )


def _validate(model, groups: list[dict], device, loss: Callable, cfg: VINConfig | None = None) -> dict:
    """Held-out metrics of ``model`` on labelled (mesh, stage) ``groups``: loss (per member),
    Spearman of the expected rank against the oracle RRI (per stage too), how often the top choice
    is in the oracle's top 5, and its RRI over the best (per stage too). With ``cfg``, an
    ensemble's decision at each stage is scored by the members that decide it."""
    import torch

    was_training = model.training
    model.eval()
    losses, rhos, hits, shares = [], [], [], []
    by_stage: dict[int, list[float]] = {}
    share_by_stage: dict[int, list[float]] = {}
    with torch.no_grad():
        for g in groups:
            grid, empty, base, label = _tensors(g, device)
            logits = model(grid, empty, base)
            if logits.ndim == 3 and cfg is not None:
                logits = logits[cfg.members_at(int(g["base"][0]))]
            losses.append(float(loss(logits, label)) / (len(logits) if logits.ndim == 3 else 1))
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


def _fit_one(sources: tuple[str, ...], manifest: dict, cfg: VINConfig, config: FitConfig, on_epoch, loss: Callable, keep_group: bool = False) -> VINBundle:
    """One VIN on the datasets ``sources`` (their ``manifest``, :func:`nbvplan.dataset.read_datasets`;
    see :func:`fit`); ``keep_group`` leaves a DDP process group up for the next member."""
    import torch

    dataset = _names(sources)
    train = load_split(sources[0], manifest, "train", stages=config.stages)
    val = load_split(sources[0], manifest, "val", stages=config.stages)
    if config.stages:
        config = dataclasses.replace(config, stage_weights=())
        if not train:
            raise InputError(f"dataset {dataset} has no training decisions at stages {list(config.stages)}; its stages are the views captured, 2 to {1 + manifest['settings']['data']['stages']}")
    if not train:
        raise InputError(f"dataset {dataset} has no training samples; run 'nbvplan train data' on some meshes first")
    channels = int(train[0]["grid"].shape[1])
    if channels != cfg.in_channels:
        raise InputError(f"dataset {dataset} has {channels} feature channels, the VIN reads {cfg.in_channels}; rebuild it with 'nbvplan train data'")
    binning = LabelBinning.from_groups(train, cfg.classes, config.labels)
    _labelled(train + val, binning)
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
            grid, empty, base, label = _tensors(train[i], device)
            batch_loss = loss(net(grid, empty, base), label)
            opt.zero_grad()
            (batch_loss * stage_weight.get(int(train[i]["base"][0]), 1.0)).backward()
            opt.step()
            sched.step()
            batch_losses.append(batch_loss.item())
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
            "val": _validate(model, val, device, loss) if val and rank == 0 and _validates(config, epoch) else None,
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
    splits = {s: sorted(k for k, e in manifest["meshes"].items() if e["split"] == s) for s in ("train", "val")}
    meta = {
        "nbvplan_version": __version__,
        "labels": binning.to_dict(),
        "fit": dataclasses.asdict(config) | {"world_size": world},
        "data": {
            "settings": manifest["settings"],
            "train_meshes": len(splits["train"]),
            "val_meshes": len(splits["val"]),
            "train_samples": int(sum(len(g["rri"]) for g in train)),
            "val_samples": int(sum(len(g["rri"]) for g in val)),
            "val_mesh_list": splits["val"],
            **({"sources": list(sources)} if len(sources) > 1 else {}),
            **({"captures": manifest["captures"]} if "captures" in manifest else {}),
            "meshes": {k: {"category": e["category"], "split": e["split"]} for k, e in sorted(manifest["meshes"].items())},
        },
        "log": log,
        "validation": log[-1]["val"] if log else None,
    }
    feats = FeatureConfig(**manifest["settings"]["data"]["features"])
    return VINBundle(model, cfg, feats, meta)


@dataclass(frozen=True)
class TrainAllConfig:
    """Everything ``nbvplan train all`` does; the shipped weights record the values used."""

    houses: int = 120
    """Procedural houses generated for training (seeds 0..houses-1)."""
    real_root: str | None = None
    """Folder of real meshes (e.g. ../shared/meshes); None for houses only."""
    real_count: int = 36
    """Real meshes taken from it (category-balanced, see :func:`nbvplan.mesh_files.sample_meshes`)."""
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

    def scene_config(self) -> SceneConfig:
        """The :class:`nbvplan.scene.SceneConfig` of the recipe's data (a small scene when ``quick``)."""
        scene = SceneConfig(gt_max_points=self.gt_max_points, accuracy=self.accuracy)
        return dataclasses.replace(scene, width=128, height=128, shells=ShellConfig(count=40)) if self.quick else scene


def train_all(
    config: TrainAllConfig, out: str | Path, weights: str | Path, model_config: VINConfig | None = None,
    command: str = "", on_event: Callable[[dict], None] | None = None,
) -> VINBundle:
    """Generate houses, roll out oracle data, fit VIN and write ``weights``; returns the bundle."""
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
    build_dataset(listed, out / "dataset", config.data_config(), config.workers, on_event, config.scene_config())
    t2 = time.perf_counter()
    fit_cfg = dataclasses.replace(config.fit, epochs=1) if config.quick else config.fit
    bundle = fit(out / "dataset", model_config, fit_cfg, on_event, config.workers)
    t3 = time.perf_counter()
    bundle.meta["command"] = command
    bundle.meta["train_all"] = json.loads(json.dumps(dataclasses.asdict(config)))
    bundle.meta["seconds"] = {"generate": t1 - t0, "data": t2 - t1, "fit": t3 - t2, "total": t3 - t0}
    save_weights(bundle, weights)
    return bundle
