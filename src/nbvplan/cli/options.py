"""Options several commands share, each declared once.

typer has no option groups, so a group is a list of parameters plus a function that turns their
values into one library config; :func:`option_group` adds the parameters to a command's signature
and hands the command the config instead. The choices of the enums come from the library's own
tables (:data:`nbvplan.scoring.SCORERS`, the noise models, the depth formats).
"""

import functools
import inspect
import math
from collections.abc import Callable
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, Optional, get_args

import typer

from ..budget import Budget, BudgetMode, Fly, Select, parse_speed
from ..candidates import FreeSpaceConfig, ShellConfig
from ..capture.depth_files import DEPTH_FORMATS
from ..capture.formats import FORMATS
from ..capture.frame import CameraAxes, ReadOptions
from ..capture.noise import NOISE_MODELS
from ..errors import InputError
from ..groundtruth import Accuracy, GTMode
from ..mesh import MeshOptions, UpAxis
from ..scene import SceneConfig, SceneKind
from ..scoring import SCORERS
from ..tour import Order
from ..world_frame import UP_CHOICES


def choices(name: str, values) -> type[Enum]:
    """A str Enum of ``values`` (a tuple or a ``Literal``), so that ``--help`` lists them."""
    return Enum(name, {v: v for v in (get_args(values) or values)}, type=str)


Up = choices("Up", UpAxis)
GTChoice = choices("GTChoice", GTMode)
AccuracyChoice = choices("AccuracyChoice", Accuracy)
NoiseChoice = choices("NoiseChoice", NOISE_MODELS)
SelectChoice = choices("SelectChoice", Select)
BudgetModeChoice = choices("BudgetModeChoice", BudgetMode)
DepthFormat = choices("DepthFormat", DEPTH_FORMATS)
Policy = choices("Policy", tuple(SCORERS))
FrameFormat = choices("FrameFormat", tuple(FORMATS))
UpChoice = choices("UpChoice", UP_CHOICES)
OrderChoice = choices("OrderChoice", Order)
CameraAxesChoice = choices("CameraAxesChoice", CameraAxes)
SceneChoice = choices("SceneChoice", SceneKind)
NextSceneChoice = choices("NextSceneChoice", (*get_args(SceneKind), "auto"))
FlyChoice = choices("FlyChoice", Fly)


def parse_numbers(text: str, what: str, kind: type = float) -> tuple:
    """``"1.5,2,2.5"`` -> ``(1.5, 2.0, 2.5)`` (``kind`` int or float); an :class:`InputError` naming ``what``."""
    example = "0,1,2" if kind is int else "1.5,2.0,2.5"
    noun = "integers" if kind is int else "numbers"
    try:
        vals = tuple(kind(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise InputError(f"{what} '{text}' is not a comma-separated list of {noun}; give e.g. {example}") from None
    if not vals:
        raise InputError(f"{what} is empty; give e.g. {example}")
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"{what} '{text}' holds a value that is not a finite number; give e.g. {example}")
    return vals


def parse_box(text: str, what: str) -> tuple:
    """``"xmin,ymin,zmin,xmax,ymax,zmax"`` -> six finite numbers, each min below its max; an
    :class:`InputError` naming ``what`` otherwise."""
    box = parse_numbers(text, what)
    if len(box) != 6 or not all(lo < hi for lo, hi in zip(box[:3], box[3:])):
        raise InputError(f"{what} '{text}' needs six numbers xmin,ymin,zmin,xmax,ymax,zmax with each min below its max")
    return box


def positive_length(value: float | None, flag: str, example: str = "0.05") -> None:
    """Refuse a length option that is set but not a positive finite number of metres."""
    if value is not None and not (value > 0 and math.isfinite(value)):
        raise InputError(f"{flag} {value} is not a positive length; give metres, e.g. {example}")


def option_group(params: dict[str, tuple[Any, Any]], build: Callable[..., Any], name: str):
    """A decorator adding the options ``params`` (``{name: (Annotated type, default)}``) to a command
    and calling it with ``name=build(**their values)`` instead of them."""

    def decorate(fn):
        sig = inspect.signature(fn)
        extra = [inspect.Parameter(k, inspect.Parameter.KEYWORD_ONLY, default=d, annotation=a) for k, (a, d) in params.items()]
        kept = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) if p.kind == p.POSITIONAL_OR_KEYWORD and p.default is not p.empty else p
                for p in sig.parameters.values() if p.name != name]
        positional = [p for p in kept if p.kind != p.KEYWORD_ONLY]
        keyword = [p for p in kept if p.kind == p.KEYWORD_ONLY]

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            values = {k: kwargs.pop(k) for k in params}
            return fn(*args, **kwargs, **{name: build(**values)})

        wrapper.__signature__ = sig.replace(parameters=positional + keyword + extra)
        wrapper.__annotations__ = {**fn.__annotations__, **{k: a for k, (a, _) in params.items()}}
        return wrapper

    return decorate


# --------------------------------------------------------------------------------- mesh file

MESH_OPTIONS = {
    "up": (Annotated[Up, typer.Option("--up", help="Up axis of the mesh file, turned onto +Z (y: +Y onto +Z); auto picks y or -y where the shape clearly says so.")], Up.z),
    "scale_to": (Annotated[Optional[float], typer.Option("--scale-to", help="Rescale so the longest side is this many metres.")], None),
}


def _mesh_options(up: Up, scale_to: float | None) -> MeshOptions:
    positive_length(scale_to, "--scale-to", "20")
    return MeshOptions(up.value, scale_to)


mesh_options = option_group(MESH_OPTIONS, _mesh_options, "mesh_options")
"""Adds --up and --scale-to; the command receives ``mesh_options: MeshOptions``."""

# ----------------------------------------------------------------------- candidates and scene

_SHELL_HELP = {
    "candidates": "Number of candidate views.",
    "shells": "Number of hemispherical shells.",
    "radii": "Shell radii as multiples of the bounding-sphere radius.",
    "elevation": "Elevation range of the candidates in degrees, MIN,MAX.",
}
_SHELLS, _SCENE = ShellConfig(), SceneConfig()
_SHELL_DEFAULTS = {
    "candidates": _SHELLS.count, "shells": _SHELLS.shells, "radii": ",".join(f"{r:g}" for r in _SHELLS.radii),
    "elevation": f"{_SHELLS.min_elevation_deg:g},{_SHELLS.max_elevation_deg:g}",
}


def _shell_param(key: str, kind: type, default: bool) -> tuple[Any, Any]:
    flag = f"--{key}"
    if default:
        return Annotated[kind, typer.Option(flag, help=_SHELL_HELP[key])], _SHELL_DEFAULTS[key]
    return Annotated[Optional[kind], typer.Option(flag, help=f"{_SHELL_HELP[key]} [default: {_SHELL_DEFAULTS[key]} unless the frames say]")], None


SHELL_TYPES = {"candidates": int, "shells": int, "radii": str, "elevation": str}


def shell_config(candidates: int | None, shells: int | None, radii: str | None, elevation: str | None) -> ShellConfig:
    """The candidate shells from the option values (None: the default)."""
    d = _SHELLS
    elev = parse_numbers(elevation, "--elevation") if elevation is not None else (d.min_elevation_deg, d.max_elevation_deg)
    if len(elev) != 2:
        raise InputError(f"--elevation '{elevation}' needs two numbers MIN,MAX in degrees, e.g. 10,80")
    return ShellConfig(
        d.count if candidates is None else candidates, d.shells if shells is None else shells,
        d.radii if radii is None else parse_numbers(radii, "--radii"), elev[0], elev[1],
    )


SHELL_OPTIONS = {k: _shell_param(k, t, True) for k, t in SHELL_TYPES.items()}
SENSOR_OPTIONS = {
    "width": (Annotated[int, typer.Option("--width", help="Image width, pixels.")], _SCENE.width),
    "height": (Annotated[int, typer.Option("--height", help="Image height, pixels.")], _SCENE.height),
    "fov": (Annotated[float, typer.Option("--fov", help="Horizontal field of view, degrees.")], _SCENE.fov_deg),
}
GRID_OPTIONS = {
    "voxel": (Annotated[Optional[float], typer.Option("--voxel", help="Reconstruction voxel edge in metres (default: bbox diagonal / 500).")], None),
    "score_voxel": (Annotated[Optional[float], typer.Option("--score-voxel", help="Voxel edge of the planning cloud the scorers read, metres (default: bbox diagonal / 200; at least --voxel).")], None),
}
METRIC_OPTIONS = {
    "tau": (Annotated[Optional[float], typer.Option("--tau", help="Metric threshold in metres (default: bbox diagonal / 100).")], None),
    "gt": (Annotated[GTChoice, typer.Option("--gt", help="Ground truth: surface visible from above the ground, or all of it.")], GTChoice(_SCENE.gt)),
    "accuracy": (Annotated[AccuracyChoice, typer.Option("--accuracy", help="Accuracy of a reconstruction point: distance to the mesh surface (exact), or to the nearest ground-truth sample (the paper's point-cloud Chamfer).")], AccuracyChoice(_SCENE.accuracy)),
}
INTERIOR_OPTIONS = {
    "scene": (Annotated[SceneChoice, typer.Option("--scene", help="object: candidates on shells around the mesh; interior: candidates in its enclosed free space, looking around, and ground truth seen from inside.")], SceneChoice("object")),
    "standoff": (Annotated[float, typer.Option("--standoff", help="Least distance of an interior's candidates from any surface, metres.")], FreeSpaceConfig().standoff_m),
}
NOISE_OPTIONS = {
    "depth_noise": (Annotated[NoiseChoice, typer.Option("--depth-noise", help="Simulated depth noise.")], NoiseChoice(_SCENE.depth_noise)),
    "noise_seed": (Annotated[int, typer.Option("--noise-seed", help="Seeds the depth noise (fixed per view and pose).")], _SCENE.noise_seed),
}


def check_grid(voxel: float | None, score_voxel: float | None) -> None:
    """Refuse a set --voxel or --score-voxel that is not a positive length."""
    positive_length(voxel, "--voxel")
    positive_length(score_voxel, "--score-voxel", "0.1")


def _scene_config(
    candidates: int, shells: int, radii: str, elevation: str, width: int, height: int, fov: float,
    voxel: float | None, score_voxel: float | None, depth_noise: NoiseChoice, noise_seed: int,
    tau: float | None = None, gt: GTChoice = GTChoice.visible, accuracy: AccuracyChoice = AccuracyChoice.surface,
    scene: SceneChoice = SceneChoice.object, standoff: float = FreeSpaceConfig().standoff_m,
) -> SceneConfig:
    check_grid(voxel, score_voxel)
    positive_length(tau, "--tau")
    if not (standoff >= 0 and math.isfinite(standoff)):
        raise InputError(f"--standoff {standoff} is not a distance; give metres, e.g. 0.6")
    per = FreeSpaceConfig().yaws * len(FreeSpaceConfig().pitches_deg)
    free = FreeSpaceConfig(positions=max(1, candidates // per), standoff_m=standoff)
    return SceneConfig(
        width=width, height=height, fov_deg=fov, shells=shell_config(candidates, shells, radii, elevation), tau=tau,
        gt=gt.value, voxel=voxel, score_voxel=score_voxel, depth_noise=depth_noise.value, noise_seed=noise_seed,
        accuracy=accuracy.value, scene=scene.value, free_space=free,
    )


scene_options = option_group(
    {**SHELL_OPTIONS, **SENSOR_OPTIONS, **GRID_OPTIONS, **METRIC_OPTIONS, **INTERIOR_OPTIONS, **NOISE_OPTIONS}, _scene_config, "scene_config"
)
"""Adds the candidate, sensor, voxel, metric and noise options; the command receives ``scene_config: SceneConfig``."""

sensor_scene_options = option_group({**SHELL_OPTIONS, **SENSOR_OPTIONS, **GRID_OPTIONS, **INTERIOR_OPTIONS, **NOISE_OPTIONS}, _scene_config, "scene_config")
"""As :data:`scene_options` without the metric options (for ``capture``, which measures nothing)."""

NEXT_SHELL_OPTIONS = {k: _shell_param(k, t, False) for k, t in SHELL_TYPES.items()}


def _next_shells(candidates: int | None, shells: int | None, radii: str | None, elevation: str | None) -> ShellConfig | None:
    if (candidates, shells, radii, elevation) == (None, None, None, None):
        return None  # the frames' own shells, else the defaults
    return shell_config(candidates, shells, radii, elevation)


next_shell_options = option_group(NEXT_SHELL_OPTIONS, _next_shells, "shell_config")
"""Adds the candidate options with no default of their own; the command receives ``shell_config: ShellConfig | None``."""

# ------------------------------------------------------------------------------------- budget

SPEED_OPTION = (Annotated[str, typer.Option("--speed", help="Flight speed: 4mph, 1.8m/s, 6.5km/h.")], "4mph")
CAPTURE_TIME_OPTION = (Annotated[float, typer.Option("--capture-time", help="Seconds each capture costs against the time budget.")], 0.0)
BUDGET_OPTIONS = {
    "time_budget": (Annotated[Optional[float], typer.Option("--time-budget", help="Flight time budget in seconds (plus capture times).")], None),
    "distance_budget": (Annotated[Optional[float], typer.Option("--distance-budget", help="Travel distance budget in metres.")], None),
    "speed": SPEED_OPTION,
    "capture_time": CAPTURE_TIME_OPTION,
    "clearance": (Annotated[Optional[float], typer.Option("--clearance", help="Least distance each leg keeps from the reconstruction (--fly known-free: from anything not known free), metres.")], None),
    "select": (Annotated[SelectChoice, typer.Option("--select", help="gain, or gain-per-second (score over leg and capture time).")], SelectChoice.gain),
    "fly": (Annotated[Optional[FlyChoice], typer.Option("--fly", help="recon: legs keep --clearance from the points reconstructed so far; known-free: only through space the depth has shown free, keeping --clearance from anything occupied or unknown, routed around where the straight leg is not [default: recon for plans, known-free for next on recorded frames].")], None),
    "budget_mode": (Annotated[BudgetModeChoice, typer.Option("--budget-mode", help="Spend the time and distance budgets leg by leg in greedy order, or on the tour the plan is flown as.")], BudgetModeChoice("leg")),
}


def _budget(time_budget: float | None, distance_budget: float | None, speed: str, capture_time: float, clearance: float | None, select: SelectChoice, fly=None, budget_mode=None) -> Budget:
    mode = "leg" if budget_mode is None else budget_mode.value
    return Budget(time_budget, distance_budget, parse_speed(speed), capture_time, clearance, select.value, mode, None if fly is None else fly.value)


budget_options = option_group(BUDGET_OPTIONS, _budget, "budget")
"""Adds the time, distance, speed, clearance and selection options; the command receives ``budget: Budget``."""

# ------------------------------------------------------------------------- recorded frames

READ_OPTIONS = {
    "frame_format": (Annotated[Optional[FrameFormat], typer.Option("--format", help="Format of FRAMES (default: told from what the path holds).")], None),
    "poses": (Annotated[Optional[Path], typer.Option("--poses", help="Pose file: [t] tx ty tz qx qy qz qw (TUM), KITTI 3x4 rows, 4x4 matrices or an Open3D .log; relative to the working directory or to FRAMES.")], None),
    "intrinsics": (Annotated[Optional[str], typer.Option("--intrinsics", help="fx,fy,cx,cy in pixels, freiburg1|freiburg2|freiburg3, or a file (Open3D JSON, COLMAP cameras.txt, 3x3 K).")], None),
    "poses_invert": (Annotated[bool, typer.Option("--poses-invert", help="The pose file holds world-to-camera matrices.")], False),
    "camera_axes": (Annotated[CameraAxesChoice, typer.Option("--camera-axes", help="Camera axes of the pose file: opencv (y down, z forward) or opengl (y up, z back).")], CameraAxesChoice("opencv")),
    "depth_scale": (Annotated[Optional[float], typer.Option("--depth-scale", help="Integer depth units per metre (default: the format's own: 5000 for TUM, else 1000).")], None),
}


def _read_options(frame_format, poses, intrinsics, poses_invert, camera_axes, depth_scale) -> ReadOptions:
    return ReadOptions(
        format=None if frame_format is None else frame_format.value, depth_scale=depth_scale, poses=poses,
        intrinsics=intrinsics, poses_invert=poses_invert, camera_axes=camera_axes.value,
    )


read_options = option_group(READ_OPTIONS, _read_options, "read_options")
"""Adds --format, --poses, --intrinsics, --poses-invert, --camera-axes and --depth-scale; the command receives ``read_options: ReadOptions``."""

# -------------------------------------------------------------------------- single options

WeightsOpt = Annotated[Optional[Path], typer.Option("--weights", help="VIN weights: a .safetensors file with its .json, or shipped ones by name: default (noise-free views), realsense (for noisy depth-sensor captures of objects within its range) [default: realsense with --depth-noise realsense or frames captured with it, else default].", show_default=False)]
WorkersOpt = Annotated[int, typer.Option("--workers", help="Meshes run in this many parallel processes.")]
RayOpt = Annotated[Optional[str], typer.Option("--ray", help="Run the meshes on Ray: local (a private instance), auto, or a cluster address (needs nbvplan[ray]).")]
ForceOpt = Annotated[bool, typer.Option("--force", help="Overwrite results already in --out.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print a one-line JSON summary to stdout.")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress display.")]
DepthFormatOpt = Annotated[DepthFormat, typer.Option("--depth-format", help="Depth files written: npy (exact float), png (16-bit) or exr.")]
WrittenDepthScaleOpt = Annotated[float, typer.Option("--depth-scale", help="Depth units per metre of --depth-format png.")]
