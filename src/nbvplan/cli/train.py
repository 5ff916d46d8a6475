"""``nbvplan train data|fit|all``: VIN's oracle data, its fit, and the whole recipe of the shipped weights."""

import math
import os
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..dataset import LABEL_TARGETS, DataConfig, assign_splits, build_dataset
from ..errors import InputError, OutputExistsError
from ..mesh_files import find_meshes_with_categories
from ..model import VINConfig, check_weights, save_weights
from ..parallel import check_backend
from ..scene import SceneConfig
from ..training import FitConfig, TrainAllConfig, fit, train_all
from .app import console, handle_errors, train_app
from .options import AccuracyChoice, NoiseChoice, RayOpt, choices

EpochsOpt = Annotated[int, typer.Option("--epochs", help="Training epochs.")]
ValEveryOpt = Annotated[int, typer.Option("--val-every", help="Validate after every this many epochs and after the last (0: after the last only, saving the earlier validation passes; the same weights).")]
HiddenOpt = Annotated[int, typer.Option("--hidden", help="Encoder channels (paper 256).")]
ClassesOpt = Annotated[int, typer.Option("--classes", help="Ordinal classes of the labels, equal-frequency (the paper and the shipped weights: 15).")]
MembersOpt = Annotated[int, typer.Option("--members", help="An ensemble of this many VINs, member k fitted on its own at one thread with the fit's seed + k (train all: seed 0); the policy averages their scores (1: one VIN, as the paper).")]
LrOpt = Annotated[float, typer.Option("--lr", help="AdamW learning rate (cosine annealed).")]
StageWeightOpt = Annotated[str, typer.Option("--stage-weight", help="Loss weights of capture stages, e.g. '3=3,4=3,5=3' (the shipped recipe's; stage = views before the decision; others 1).")]
StageMembersOpt = Annotated[str, typer.Option("--stage-members", help="More members, each fitted on the decisions of one capture stage alone and deciding it, e.g. '2=2': two members for the third view, the decision with 2 views captured; member k still takes seed + k.")]
LabelsChoice = choices("LabelsChoice", LABEL_TARGETS)
LabelsOpt = Annotated[LabelsChoice, typer.Option("--labels", help="What the ordinal labels rank: each candidate's RRI over its capture stage (the paper, the shipped weights), or its remaining error against the best candidate of its decision, -log((1 - RRI) / (1 - best RRI)).")]
AccuracyOpt = Annotated[AccuracyChoice, typer.Option("--accuracy", help="Accuracy of the labels' metric: distance to the mesh surface, or to the nearest ground-truth sample.")]


def _check_fit_settings(epochs: int, hidden: int, members: int, lr: float, classes: int, val_every: int = 1) -> None:
    """The sizes, number of classes and learning rate ``train fit`` and ``train all`` share."""
    if epochs < 1 or hidden < 8 or members < 1:
        raise InputError("--epochs and --members must be at least 1 and --hidden at least 8")
    if val_every < 0:
        raise InputError(f"--val-every {val_every} is negative; give 0 (validate after the last epoch only) or more")
    if classes < 2:
        raise InputError(f"--classes {classes} leaves nothing to rank; give at least 2 (the paper: 15)")
    if not (lr > 0 and math.isfinite(lr)):
        raise InputError(f"--lr {lr} is not a positive number; give e.g. --lr 1e-3")


def _stage_pairs(text: str, option: str, convert, valid, form: str) -> list[tuple[int, object]]:
    """``'3=3,4=2'`` -> ``[(3, convert('3')), (4, convert('2'))]`` in the order given: the
    STAGE=VALUE lists of ``option``; an :class:`InputError` naming a part that is not ``form``
    (stage an integer >= 1, ``valid(value)``), or a stage named twice."""
    pairs = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, _, value = part.partition("=")
        try:
            stage, v = int(name.strip()), convert(value)
        except ValueError:
            stage, v = 0, None
        if stage < 1 or v is None or not valid(v):
            raise InputError(f"{option} part {part!r} is not {form}")
        pairs.append((stage, v))
    if len({k for k, _ in pairs}) < len(pairs):
        raise InputError(f"{option} names a stage twice; give each once")
    return pairs


def parse_stage_weights(text: str) -> tuple[tuple[int, float], ...]:
    """``'3=3,4=2'`` -> ``((3, 3.0), (4, 2.0))``, sorted; an :class:`InputError` naming the bad part."""
    form = "STAGE=WEIGHT (stage an integer >= 1, weight a number >= 0), e.g. '3=3,4=3'"
    return tuple(sorted(_stage_pairs(text, "--stage-weight", float, lambda w: w >= 0 and math.isfinite(w), form)))


def parse_stage_members(text: str) -> tuple[tuple[int, ...], ...]:
    """``'2=2'`` -> ``((2,), (2,))``: the stages of the members ``--stage-members`` adds, in the
    order they are named; an :class:`InputError` naming the bad part."""
    pairs = _stage_pairs(text, "--stage-members", int, lambda n: n >= 1, "STAGE=COUNT (both integers >= 1), e.g. '2=2'")
    return tuple((stage,) for stage, n in pairs for _ in range(n))


def _model_config(hidden: int, members: int, classes: int, stage_members: str, kept: VINConfig | None = None) -> VINConfig:
    """The VIN of ``--members`` members for every stage and the ``--stage-members`` after them;
    with ``kept`` (``train fit --add-to``), those after its members and their stages."""
    added = parse_stage_members(stage_members)
    first = (kept.member_stages or ((),) * kept.members) if kept is not None else ()
    stages = first + ((),) * members + added
    return VINConfig(hidden=hidden, members=len(stages), classes=classes, member_stages=stages if any(stages) else ())


def _epoch_printer(con):
    def show(e):
        if "epoch" not in e:
            con.print(f"data: {e['mesh']} ({e['split']}) {e['samples']} samples, {e['seconds']:.0f} s")
            return
        v = e["val"]
        member = f"member {e['member']} " if "member" in e else ""
        checked = "" if v is None else (
            f"; val loss {v['loss']:.3f}, Spearman {v['spearman']:.3f}, top-1 in oracle top-5 {v['top1_in_oracle_top5']:.2f}, "
            f"top-1 RRI / best {v['top1_rri_share']:.2f}"
        )
        con.print(
            f"{member}epoch {e['epoch']}: loss {e['train_loss']:.3f} (first quarter {e['train_loss_first_quarter']:.3f}, "
            f"last {e['train_loss_last_quarter']:.3f}){checked} [{e['seconds']:.0f} s]"
        )

    return show


@train_app.command("data")
@handle_errors
def train_data(
    meshes: Annotated[list[Path], typer.Argument(help="Mesh files or folders (searched recursively).")],
    out: Annotated[Path, typer.Option("--out", help="Dataset folder (shards and manifest.json); reruns resume.")] = Path("runs/dataset"),
    workers: Annotated[int, typer.Option("--workers", help="Parallel processes.")] = 2,
    stages: Annotated[int, typer.Option("--stages", help="Capture stages recorded per mesh.")] = 9,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the trajectories.")] = 0,
    accuracy: AccuracyOpt = AccuracyChoice.surface,
    depth_noise: Annotated[NoiseChoice, typer.Option("--depth-noise", help="Simulated depth noise of the captures (the shipped weights: none); data of several noise models can be fitted together.")] = NoiseChoice("none"),
    noise_seed: Annotated[int, typer.Option("--noise-seed", help="Seeds the depth noise (fixed per view and pose).")] = 0,
    scale_to: Annotated[Optional[float], typer.Option("--scale-to", help="Scale each mesh so its longest side is this many metres (default: as in its file), e.g. 1.5 for objects in a hand-held sensor's range.", show_default=False)] = None,
    ray: RayOpt = None,
) -> None:
    """Roll out oracle trajectories and store VIN features with exact oracle RRI labels.

    With --depth-noise the oracle's labels are the RRI of noisy captures against the clean mesh,
    so a VIN fitted on them ranks views as that sensor would see them.
    """
    if workers < 1:
        raise InputError(f"--workers {workers} is not positive; give at least 1")
    check_backend(workers, ray)
    data = DataConfig(stages=stages, seed=seed, scale_to=scale_to)
    listed = assign_splits(find_meshes_with_categories(meshes), TrainAllConfig.val_every)
    con = console()
    manifest = build_dataset(
        listed, out, data, workers,
        lambda e: con.print(f"{e['mesh']} ({e['split']}): {e['samples']} samples, {e['seconds']:.0f} s"),
        SceneConfig(accuracy=accuracy.value, depth_noise=depth_noise.value, noise_seed=noise_seed), ray_address=ray,
    )
    con.print(f"{len(manifest['meshes'])} meshes -> {out}")


@train_app.command("fit")
@handle_errors
def train_fit(
    datasets: Annotated[list[Path], typer.Argument(help="Dataset folders made by 'nbvplan train data'; several are fitted as one (the same settings but for --stages, --depth-noise, --noise-seed and --scale-to).")],
    out: Annotated[Path, typer.Option("--out", help="Weights file (.safetensors; a .json is written beside it).")] = Path("weights/vin.safetensors"),
    epochs: EpochsOpt = 14,
    val_every: ValEveryOpt = 1,
    lr: LrOpt = 1e-3,
    hidden: Annotated[Optional[int], typer.Option("--hidden", help="Encoder channels (paper 256; default 32, with --add-to that file's).", show_default=False)] = None,
    classes: Annotated[Optional[int], typer.Option("--classes", help="Ordinal classes of the labels, equal-frequency (default 15 as the paper and the shipped weights; with --add-to that file's).", show_default=False)] = None,
    members: Annotated[Optional[int], typer.Option("--members", help="An ensemble of this many VINs, member k fitted on its own at one thread with the fit's seed + k; the policy averages their scores (default 1, as the paper; with --add-to 0).", show_default=False)] = None,
    stage_weight: StageWeightOpt = "",
    stage_members: StageMembersOpt = "",
    labels: LabelsOpt = LabelsChoice("rri"),
    add_to: Annotated[Optional[Path], typer.Option("--add-to", help="Keep every member of these weights (e.g. weights/vin.safetensors) and add the members fitted here after them; the file written holds all.", show_default=False)] = None,
    workers: Annotated[int, typer.Option("--workers", help="Ensemble members fitted side by side in this many processes.")] = 1,
    device: Annotated[str, typer.Option("--device", help="auto, cpu or cuda.")] = "auto",
    seed: Annotated[int, typer.Option("--seed", help="Seeds the initial weights and the batch order.")] = 0,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing weights.")] = False,
) -> None:
    """Train VIN with the CORAL loss on a dataset and write the weights.

    Data-parallel over processes or machines with torch DDP: launch it with torchrun, e.g.
    torchrun --nproc-per-node 2 -m nbvplan.cli train fit DATASET (add --nnodes and --rdzv-endpoint
    for several machines).
    """
    if out.exists() and not force:
        raise OutputExistsError(f"weights '{out}' exist; pass --force to overwrite them or give another --out")
    if add_to is not None and add_to.resolve() == out.resolve():
        raise InputError(f"--add-to '{add_to}' is also --out; write the grown ensemble to another file")
    kept = check_weights(add_to)[0] if add_to is not None else None
    hidden = hidden if hidden is not None else (kept.hidden if kept else 32)
    classes = classes if classes is not None else (kept.classes if kept else 15)
    members = members if members is not None else (0 if kept else 1)
    if kept is not None and members == 0 and not stage_members.strip():
        raise InputError("--add-to with nothing to add; give --stage-members (e.g. '2=2') or --members")
    _check_fit_settings(epochs, hidden, max(members, 1) if kept else members, lr, classes, val_every)
    model = _model_config(hidden, members, classes, stage_members, kept)
    check_backend(workers, None)
    con = console()
    show = _epoch_printer(con) if os.environ.get("RANK", "0") == "0" else None
    fit_cfg = FitConfig(epochs=epochs, lr=lr, device=device, seed=seed, stage_weights=parse_stage_weights(stage_weight), labels=labels.value, val_every=val_every)
    bundle = fit(datasets, model, fit_cfg, show, workers, beside=add_to)
    bundle.meta["command"] = "nbvplan train fit " + " ".join(sys.argv[3:])
    if os.environ.get("RANK", "0") == "0":  # under torchrun, rank 0 writes
        save_weights(bundle, out)
        con.print(f"-> {out}")


@train_app.command("all")
@handle_errors
def train_all_cmd(
    out: Annotated[Path, typer.Option("--out", help="Working folder (houses, dataset); reruns resume.")] = Path("runs/train"),
    weights: Annotated[Path, typer.Option("--weights", help="Where to write the weights.")] = Path("weights/vin.safetensors"),
    real: Annotated[Optional[Path], typer.Option("--real", help="Folder of real mesh sub-folders to add (e.g. ../shared/meshes).")] = None,
    houses: Annotated[int, typer.Option("--houses", help="Procedural training houses.")] = 120,
    real_count: Annotated[int, typer.Option("--real-count", help="Real meshes taken from --real.")] = 36,
    workers: Annotated[int, typer.Option("--workers", help="Parallel processes for the data step and the ensemble members.")] = 2,
    epochs: EpochsOpt = 14,
    val_every: ValEveryOpt = 1,
    hidden: HiddenOpt = 32,
    classes: ClassesOpt = 15,
    members: MembersOpt = 1,
    stage_weight: StageWeightOpt = "",
    stage_members: StageMembersOpt = "",
    labels: LabelsOpt = LabelsChoice("rri"),
    lr: LrOpt = 1e-3,
    accuracy: AccuracyOpt = AccuracyChoice.surface,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the rollouts and the fit.")] = 0,
    quick: Annotated[bool, typer.Option("--quick", help="2 meshes, 1 epoch: a smoke test of the recipe.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing weights.")] = False,
) -> None:
    """Generate houses, roll out oracle data and fit VIN: the recipe of the shipped weights."""
    if weights.exists() and not force:
        raise OutputExistsError(f"weights '{weights}' exist; pass --force to overwrite them or give another --weights")
    _check_fit_settings(epochs, hidden, members, lr, classes, val_every)
    model = _model_config(hidden, members, classes, stage_members)
    cfg = TrainAllConfig(
        houses=houses, real_root=str(real) if real else None, real_count=real_count, workers=workers,
        accuracy=accuracy.value, data=DataConfig(seed=seed),
        fit=FitConfig(epochs=epochs, lr=lr, seed=seed, stage_weights=parse_stage_weights(stage_weight), labels=labels.value, val_every=val_every), quick=quick,
    )
    con = console()
    bundle = train_all(cfg, out, weights, model, "nbvplan train " + " ".join(sys.argv[2:]), _epoch_printer(con))
    sec = bundle.meta["seconds"]
    con.print(f"-> {weights} (generate {sec['generate']:.0f} s, data {sec['data']:.0f} s, fit {sec['fit']:.0f} s)")
