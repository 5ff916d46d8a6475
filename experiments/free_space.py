"""Does VIN decide the early views better when it sees the space no capture has looked through?

Usage: python experiments/free_space.py DATASET --out DIR [--stages 3,4,5] [--rays 32] [--workers 2]
       [--epochs 14 --seeds 0,1] [--carve exact|grid]
       python experiments/free_space.py plan RUN WEIGHTS [WEIGHTS...] --out DIR [--max-views N] [--workers 2]
       [--carve exact|grid] [--cells 128] [--samples 32] [--surface raster|features]

VIN's image features (:mod:`nbvplan.features`) see only the reconstructed surface. They cannot
tell a candidate that looks at a gap with nothing behind it from one that looks into a pocket no
view has reached. Space carving can: a point in the scene is *known free* once some captured view
looked through it, that is, it lies in that view's frustum nearer than the surface the view saw
at its pixel (a pixel with no surface looked through all the way). Everything else in the scene's
bounding ball that no view looked through is *unknown*; an unseen surface can only be there.

Per candidate, rays through a ``rays x rays`` grid of pixel centres are sampled at ``samples``
depths across the scene's ball, each ray only up to the first reconstructed surface it meets (what
lies behind it the candidate would not see). The samples are tested against every captured view's
depth image, the planning cloud z-buffered into that view at ``depth_raster`` pixels
(:func:`nbvplan.raster.nearest_point_index`), with a margin of 1.5 voxels so that the
surface itself does not count as free. Frames: Z up, metres, camera-to-world 4x4, OpenCV axes.
:func:`free_space_features` sums that up in 4 numbers per candidate (F_free), and
:func:`free_space_maps` gives 2 numbers per ray: with ``rays`` equal to the feature grid (32),
one per cell of VIN's input, at the cell's centre.

That test of every sample against every captured view costs more with each view. ``--carve grid``
(:attr:`FreeSpaceConfig.carve`) keeps the known-free space instead in a :class:`CarvedSpace`, a
boolean grid over the ball's bounding cube carved once per captured view, as a planner would, and
looks the samples up in it; the replay and the plans carve it at every step alike. Its unknown
shares differ from the exact ones by the cells the surfaces cut, and by views carved with the
cloud of their own step rather than the current one (``benchmarks/bench_features.py
--free-space`` prints how far apart they are, and both costs).

The script replays each mesh's stored trajectory of DATASET
(:func:`lab.replay_trajectory`) and writes two datasets of the decisions at
``--stages`` (views captured): ``DIR/without``, those rows of the source as they are, and
``DIR/with``, the same rows with the 2 maps appended to the feature grid as channels 12 and 13
(float16, as the grid is stored). A rerun resumes. With ``--epochs`` it then fits a VIN of each
(``nbvplan.training.fit``, the CLI's defaults but for the input channels; each seed of ``--seeds``
for both) and prints, per stage of the validation split, the share of the best RRI its top choice
gets, its Spearman correlation and its validation loss: an A/B of the input at the decision level.
Each fit's weights go to ``DIR/weights/ARM-seedS.safetensors`` and ``.json``, as ``nbvplan train
fit`` writes them, never over existing ones. ``nbvplan`` itself will not load a 13-channel VIN (the
maps are not part of the product), so ``plan`` does: it plans every VIN run of an ``nbvplan
evaluate`` folder RUN (the same meshes, categories, seeds, view count and scene settings) with
WEIGHTS, computing the maps at every step when the weights read 13 channels, and writes
``DIR/evaluate.json`` with those runs, for ``vin_target.py RUN --vin-from DIR``. Several WEIGHTS
files plan as one ensemble of all their networks, so an 11-channel VIN and a 13-channel one can be
averaged (each network counts once; the files must share their feature settings). Exit 2 with one
line for a folder that is not a dataset, a bad ``--stages`` or ``--rays``, an ``--out`` made from
another dataset or with other settings, or weights of a seed already fitted; and, for ``plan``, for
a RUN that is not an evaluate folder, missing weights, an existing ``--out`` or a ``--max-views``
outside 1 to the run's view count.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from nbvplan.camera import Intrinsics

FREE_FEATURES = 4
"""F_free: unknown volume seen, mean unknown share of a ray, share of rays meeting unknown space,
known-free volume seen."""


@dataclass(frozen=True)
class FreeSpaceConfig:
    """Sampling of F_free."""

    rays: int = 16
    """Side of the grid of rays per candidate (over the sensor's field of view; the script's maps
    use VIN's feature grid, 32)."""
    samples: int = 32
    """Samples per ray across the scene's ball."""
    depth_raster: int = 64
    """Side of the captured views' depth images, pixels."""
    carve: str = "exact"
    """How the known-free space is found: ``"exact"`` tests every ray sample against every captured
    view's depth image, made from the current planning cloud (its cost grows with the views);
    ``"grid"`` looks the samples up in a :class:`CarvedSpace`, carved once per captured view with
    the planning cloud of the step that first sees it (its cost does not grow)."""
    cells: int = 128
    """Side of the :class:`CarvedSpace` grid over the scene's ball's bounding cube (``carve="grid"``)."""
    surface: str = "raster"
    """Where each ray stops: ``"raster"``, at the planning cloud z-buffered into the candidate at
    ``rays x rays`` pixels (a second z-buffer of every candidate); ``"features"``, at the nearest
    surface in the ray's cell of VIN's own z-buffer (:func:`lab.cell_depth`,
    passed as ``hit=``), which the image features have computed already."""

    def to_dict(self) -> dict:
        return asdict(self)


def _depth_images(points, voxel_size, poses, intrinsics: Intrinsics, device):
    """(V, H, W) float32 tensor: camera-z depth of the nearest point per pixel, +inf where none."""
    import torch

    from nbvplan.raster import nearest_point_index

    idx = torch.as_tensor(nearest_point_index(points, voxel_size, poses, intrinsics), device=device)
    pts = torch.as_tensor(np.asarray(points, dtype=np.float32), device=device)
    poses_t = torch.as_tensor(np.asarray(poses, dtype=np.float32), device=device)
    v, h, w = idx.shape
    p = pts[idx.clamp_min(0).view(v, -1)]  # (V, HW, 3)
    z = torch.einsum("vnk,vk->vn", p - poses_t[:, None, :3, 3], poses_t[:, :3, 2])
    z = torch.where(idx.view(v, -1) >= 0, z, torch.full_like(z, float("inf")))
    return z.view(v, h, w)


def _project(x, pose, k):
    """Pixel of each world point in a view: ``(u, v, z, inside)``, (N,) long, long, float and bool
    tensors, for ``x`` (N, 3) float32 tensor, ``pose`` (4, 4) float32 tensor (camera-to-world) and
    intrinsics ``k``; ``inside`` is in front of the camera and on the sensor."""
    import torch

    xc = (x - pose[:3, 3]) @ pose[:3, :3]  # camera frame
    zc = xc[:, 2]
    front = zc > 1e-6
    zs = torch.where(front, zc, torch.ones_like(zc))
    u = torch.floor(k.fx * xc[:, 0] / zs + k.cx + 0.5).long()
    w = torch.floor(k.fy * xc[:, 1] / zs + k.cy + 0.5).long()
    inside = front & (u >= 0) & (u < k.width) & (w >= 0) & (w < k.height)
    return u.clamp(0, k.width - 1), w.clamp(0, k.height - 1), zc, inside


class CarvedSpace:
    """The known-free space of a capture so far, as a boolean grid carved once per view.

    The grid has ``cells ** 3`` cells over the bounding cube of the scene's ball (``center``
    (3,) float, ``radius`` float, metres, world frame: Z up). A cell is free once its centre lies in
    a captured view's frustum nearer than that view's depth image (the planning cloud z-buffered
    into it at ``depth_raster`` pixels) by more than 1.5 voxels; a pixel with no surface looks
    through all the way. :meth:`update` carves the views it has not seen yet with the cloud it is
    given, so each view is carved with the cloud of the first step that has it (the exact method
    redraws every view's depth from the current cloud at every step). :meth:`free` looks points up
    in the grid (outside the cube: not free)."""

    def __init__(self, center: np.ndarray, radius: float, cells: int = 128, device=None) -> None:
        import torch

        from nbvplan.model import default_device

        self.device = device or default_device()
        self.cells = int(cells)
        self.lo = torch.as_tensor(np.asarray(center, dtype=np.float32) - float(radius), device=self.device)
        self.step = 2.0 * float(radius) / self.cells
        self.grid = torch.zeros(self.cells ** 3, dtype=torch.bool, device=self.device)
        self.carved = 0
        axis = (torch.arange(self.cells, device=self.device, dtype=torch.float32) + 0.5) * self.step
        gx, gy, gz = torch.meshgrid(axis, axis, axis, indexing="ij")
        self._centres = torch.stack([gx.flatten(), gy.flatten(), gz.flatten()], 1) + self.lo  # (cells^3, 3)

    def update(self, points: np.ndarray, voxel_size: float, captured_poses: np.ndarray, intrinsics: Intrinsics,
               depth_raster: int = 64) -> int:
        """Carve the captured views past the ones already carved: ``points`` (M, 3) float, the
        planning cloud; ``voxel_size`` its voxel edge, metres; ``captured_poses`` (V, 4, 4) float,
        every view captured so far, in capture order (camera-to-world). Returns the views carved."""
        import torch

        from nbvplan.features import raster_intrinsics

        cap = np.asarray(captured_poses, dtype=np.float64).reshape(-1, 4, 4)[self.carved:]
        if not len(cap):
            return 0
        kd = raster_intrinsics(intrinsics, depth_raster)
        if len(points):
            depth = _depth_images(points, voxel_size, cap, kd, self.device)
        else:
            depth = torch.full((len(cap), kd.height, kd.width), float("inf"), device=self.device)
        margin = 1.5 * float(voxel_size)
        cap_t = torch.as_tensor(cap, dtype=torch.float32, device=self.device)
        for v in range(len(cap)):
            u, w, zc, inside = _project(self._centres, cap_t[v], kd)
            self.grid |= inside & (zc < depth[v][w, u] - margin)
        self.carved += len(cap)
        return len(cap)

    def free(self, x):
        """(N,) bool tensor: whether each point of ``x`` (N, 3) float32 tensor lies in a free cell."""
        import torch

        ijk = torch.floor((x - self.lo) / self.step).long()
        ok = ((ijk >= 0) & (ijk < self.cells)).all(1)
        ijk = ijk.clamp(0, self.cells - 1)
        flat = (ijk[:, 0] * self.cells + ijk[:, 1]) * self.cells + ijk[:, 2]
        return ok & self.grid[flat]


def free_space_features(*args, **kwargs) -> np.ndarray:
    """F_free of every candidate: (C, 4) float32 (see :func:`free_space_rays` for the arguments):
    the unknown volume the candidate sees (over the ball's volume), the mean over its rays of the
    unknown share of the ray's chord through the ball, the share of its rays that meet unknown
    space, and the known-free volume it sees (over the ball's volume)."""
    return free_space_rays(*args, **kwargs)[0]


def free_space_maps(*args, **kwargs) -> np.ndarray:
    """Per ray of every candidate (see :func:`free_space_rays` for the arguments): (C, 2, R, R)
    float32, the unknown share and the visible share of the ray's chord through the ball (0 for a
    ray that misses the ball), with ``R = config.rays``."""
    return free_space_rays(*args, **kwargs)[1]


def free_space_rays(
    points: np.ndarray,
    voxel_size: float,
    captured_poses: np.ndarray,
    poses: np.ndarray,
    intrinsics: Intrinsics,
    center: np.ndarray,
    radius: float,
    config: FreeSpaceConfig = FreeSpaceConfig(),
    device=None,
    carved: CarvedSpace | None = None,
    hit: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """F_free and the free-space maps of every candidate.

    Parameters
    ----------
    points : (M, 3) float
        The planning cloud, world frame, metres.
    voxel_size : float
        Its voxel edge, metres (footprint of each point, and the carving margin).
    captured_poses : (V, 4, 4) float
        Camera-to-world matrices of the views captured so far.
    poses : (C, 4, 4) float
        Candidate camera-to-world matrices.
    intrinsics : Intrinsics
        The sensor (its field of view is sampled at ``config.rays`` and ``config.depth_raster``).
    center : (3,) float, radius : float
        The scene's bounding ball, metres.
    carved : CarvedSpace, optional
        With ``config.carve == "grid"``: the capture's carved grid, updated here with the captured
        views it lacks (a new one of the ball is made where None: every view carved with this
        cloud). Ignored for ``"exact"``.
    hit : (C, R, R) float, optional
        Camera-z depth (metres) of the first surface along each ray, +inf for none; needed with
        ``config.surface == "features"`` (:func:`lab.cell_depth`).

    Returns
    -------
    features : (C, 4) float32
        :func:`free_space_features`.
    maps : (C, 2, R, R) float32
        :func:`free_space_maps`.
    """
    import torch

    from nbvplan.features import raster_intrinsics
    from nbvplan.model import default_device

    device = device or default_device()
    c = len(poses)
    out = np.zeros((c, FREE_FEATURES), dtype=np.float32)
    if c == 0:
        return out, np.zeros((0, 2, config.rays, config.rays), dtype=np.float32)
    kq = raster_intrinsics(intrinsics, config.rays)
    poses_t = torch.as_tensor(np.asarray(poses, dtype=np.float32), device=device)
    rot, trans = poses_t[:, :3, :3], poses_t[:, :3, 3]
    jj, ii = torch.meshgrid(torch.arange(kq.height, device=device), torch.arange(kq.width, device=device), indexing="ij")
    d_cam = torch.stack([(ii.flatten() - kq.cx) / kq.fx, (jj.flatten() - kq.cy) / kq.fy, torch.ones(ii.numel(), device=device)], 1).float()
    d = torch.einsum("ckl,nl->cnk", rot, d_cam)  # (C, R, 3) world direction per unit camera depth
    ctr = torch.as_tensor(np.asarray(center, dtype=np.float32), device=device)
    oc = trans - ctr  # (C, 3)
    a = (d * d).sum(-1)
    b = 2.0 * torch.einsum("cnk,ck->cn", d, oc)
    cc = (oc * oc).sum(-1)[:, None] - float(radius) ** 2
    disc = b * b - 4 * a * cc
    root = torch.sqrt(disc.clamp_min(0.0))
    z0 = ((-b - root) / (2 * a)).clamp_min(0.0)
    z1 = (-b + root) / (2 * a)
    meets = (disc > 0) & (z1 > z0)
    s = config.samples
    frac = (torch.arange(s, device=device, dtype=torch.float32) + 0.5) / s
    z = z0[..., None] + frac * (z1 - z0)[..., None]  # (C, R, S) camera depths
    dz = ((z1 - z0) / s).clamp_min(0.0)
    margin = 1.5 * float(voxel_size)
    if config.surface == "features":
        if hit is None or np.shape(hit) != (c, kq.height, kq.width):
            raise ValueError(f"surface 'features' needs hit= of shape ({c}, {kq.height}, {kq.width})")
        hit = torch.as_tensor(np.asarray(hit, dtype=np.float32), device=device).view(c, -1)
    elif config.surface != "raster":
        raise ValueError(f"surface {config.surface!r}: use 'raster' or 'features'")
    elif len(points):
        hit = _depth_images(points, voxel_size, poses, kq, device).view(c, -1)  # (C, R)
    else:
        hit = torch.full(z0.shape, float("inf"), device=device)
    visible = meets[..., None] & (z < hit[..., None] - margin)
    x = trans[:, None, None, :] + d[:, :, None, :] * z[..., None]  # (C, R, S, 3)
    free = torch.zeros_like(visible)
    cap = np.asarray(captured_poses, dtype=np.float64).reshape(-1, 4, 4)
    if config.carve == "grid":
        if carved is None:
            carved = CarvedSpace(center, radius, config.cells, device)
        carved.update(points, voxel_size, cap, intrinsics, config.depth_raster)
        free = carved.free(x.reshape(-1, 3)).view(free.shape)
    elif config.carve != "exact":
        raise ValueError(f"carve {config.carve!r}: use 'exact' or 'grid'")
    elif len(cap):
        kd = raster_intrinsics(intrinsics, config.depth_raster)
        if len(points):
            depth = _depth_images(points, voxel_size, cap, kd, device)
        else:
            depth = torch.full((len(cap), kd.height, kd.width), float("inf"), device=device)
        cap_t = torch.as_tensor(cap, dtype=torch.float32, device=device)
        flat = x.reshape(-1, 3)
        for v in range(len(cap)):
            u, w, zc, inside = _project(flat, cap_t[v], kd)
            free |= (inside & (zc < depth[v][w, u] - margin)).view(free.shape)
    unknown = visible & ~free
    # Volume of a sample: the pixel's solid angle times z^2 dz (camera depth parametrisation).
    vol = z * z * dz[..., None] / (kq.fx * kq.fy)
    ball = 4.0 / 3.0 * np.pi * float(radius) ** 3
    rays = meets.sum(1).clamp_min(1).float()
    out[:, 0] = ((unknown.float() * vol).sum((1, 2)) / ball).cpu().numpy()
    out[:, 1] = ((unknown.float().mean(2) * meets.float()).sum(1) / rays).cpu().numpy()
    out[:, 2] = (unknown.any(2).float().sum(1) / rays).cpu().numpy()
    out[:, 3] = (((visible & free).float() * vol).sum((1, 2)) / ball).cpu().numpy()
    maps = torch.stack([unknown.float().mean(2), visible.float().mean(2)], 1).view(c, 2, kq.height, kq.width)
    return out, maps.cpu().numpy().astype(np.float32)


def replay(args) -> tuple[dict, dict, float]:
    """``(mesh path, shard path, dataset settings, stages, free-space settings dict)`` -> ``(rows,
    rows with maps, seconds)``: the stored shard's rows at ``stages`` as they are, and the same rows
    with the grid ``(N, 13, G, G)`` float16 (:func:`free_space_maps` appended), along the stored
    trajectory (with ``carve="grid"``, one :class:`CarvedSpace` carved at every stage, as a plan
    carves it)."""
    path, shard, settings, stages, fs = args
    config = FreeSpaceConfig(**fs)
    rays = config.rays
    import time

    import torch

    torch.set_num_threads(1)
    from lab import replay_trajectory

    t = time.perf_counter()
    stored = dict(np.load(shard))
    rows, maps = [], []
    carved = None
    for state, at, keep in replay_trajectory(path, stored, settings):
        stage, scene = state.views, state.scene
        cs = scene.candidates
        if config.carve == "grid":
            carved = carved or CarvedSpace(scene.center, scene.radius, config.cells)
            carved.update(state.score_recon.points, scene.score_voxel_size, cs.poses[state.order], cs.intrinsics, config.depth_raster)
        if stage in stages:
            rows.append(np.flatnonzero(at))
            maps.append(free_space_maps(
                state.score_recon.points, scene.score_voxel_size, cs.poses[state.order], cs.poses[keep],
                cs.intrinsics, scene.center, scene.radius, config, carved=carved,
            ))
        if stage >= max(stages):
            break
    idx = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
    plain = {k: v[idx] for k, v in stored.items()}
    extra = np.concatenate(maps) if maps else np.zeros((0, 2, rays, rays), np.float32)
    return plain, dict(plain, grid=np.concatenate([plain["grid"], extra.astype(np.float16)], axis=1)), time.perf_counter() - t


def build(source: Path, out: Path, stages: set[int], rays: int, workers: int, carve: str = "exact") -> None:
    """Write ``out/without`` and ``out/with`` (see the module doc); resumes a stopped run."""
    import copy
    import json
    import time

    from nbvplan.errors import InputError
    from nbvplan.io import write_json_atomic, write_npz_atomic
    from nbvplan.parallel import run_tasks
    from nbvplan.dataset import read_manifest

    manifest = read_manifest(source)
    grid = manifest["settings"]["data"]["features"]["grid"]
    if rays != grid:
        raise InputError(f"--rays {rays} must equal the dataset's feature grid ({grid}) for the maps to be channels")
    fs = FreeSpaceConfig(rays=rays, carve=carve).to_dict()
    del fs["surface"]  # always the raster here (a replay has no features of its own to stop at)
    if carve == "exact":  # the settings of datasets made before the grid, so that they still resume
        fs = {k: v for k, v in fs.items() if k not in ("carve", "cells")}
    job = {"source": str(source), "settings": manifest["settings"], "stages": sorted(stages), "free_space": fs}
    started = out / "free_space.json"
    if started.exists():
        if json.loads(started.read_text()) != job:
            raise InputError(f"'{out}' was made from another dataset or with other settings; give a new --out")
    else:
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(started, job)
    for arm in ("with", "without"):
        (out / arm / "shards").mkdir(parents=True, exist_ok=True)
    keys = sorted(manifest["meshes"])
    todo = [k for k in keys if not (out / "with" / manifest["meshes"][k]["shard"]).exists()]
    args = [(k, source / manifest["meshes"][k]["shard"], manifest["settings"], stages, fs) for k in todo]
    t0 = time.perf_counter()
    for i, (plain, extra, sec) in run_tasks(replay, args, workers, None, ordered=True):
        for arm, data in (("without", plain), ("with", extra)):  # "with" last: it marks the mesh done
            dst = out / arm / manifest["meshes"][todo[i]]["shard"]
            write_npz_atomic(dst, data)
        print(f"{i + 1}/{len(todo)} {Path(todo[i]).name}: {sec:.1f} s", flush=True)
    counts = {}
    for k in keys:
        with np.load(out / "with" / manifest["meshes"][k]["shard"]) as d:
            counts[k] = len(d["rri"])
    if not sum(counts.values()):
        raise InputError(f"dataset '{source}' has no decisions at stages {sorted(stages)}")
    for arm in ("without", "with"):
        sub = copy.deepcopy(manifest)
        sub["meshes"] = {k: dict(e, samples=counts[k]) for k, e in manifest["meshes"].items() if counts[k]}
        sub["stages_kept"] = sorted(stages)
        if arm == "with":
            sub["free_space"] = job["free_space"]
        write_json_atomic(out / arm / "manifest.json", sub)
    print(f"{len(todo)} meshes replayed in {time.perf_counter() - t0:.0f} s wall clock -> {out}/with, {out}/without")


def _fit_arm(args) -> dict:
    """``(dataset, input channels, epochs, seed, weights path)`` -> the fit's validation figures;
    the weights are written to the path (safetensors and JSON, as ``nbvplan train fit`` writes)."""
    import torch

    torch.set_num_threads(1)
    from nbvplan.model import VINConfig, save_weights
    from nbvplan.training import FitConfig, fit

    path, channels, epochs, seed, out = args
    bundle = fit(path, VINConfig(in_channels=channels), FitConfig(epochs=epochs, seed=seed))
    bundle.meta["command"] = f"experiments/free_space.py: fit of {path}, {epochs} epochs, seed {seed}"
    save_weights(bundle, out)
    return bundle.meta["validation"]


class MapsVINScorer:
    """VIN's expected rank from the image features, with the free-space maps appended as channels
    12 and 13 for each VIN that reads 13 channels (a :class:`nbvplan.scoring.Scorer`).

    Several bundles (``bundles``, a list of :class:`nbvplan.model.VINBundle` of the same feature
    settings) score as one ensemble of all their networks: each bundle's expected rank (the mean
    over its members) weighted by its number of members, so that an 11-channel VIN and a
    13-channel one, which cannot share one weights file, can be averaged.
    """

    name = "vin"
    needs_ground_truth = False

    def __init__(self, bundles, carve: str = "exact", samples: int = 32, surface: str = "raster", cells: int = 128) -> None:
        from nbvplan.errors import InputError
        from nbvplan.features import CHANNELS
        from nbvplan.model import networks

        self.bundles = list(bundles) if isinstance(bundles, (list, tuple)) else [bundles]
        first = self.bundles[0].features
        if any(b.features != first for b in self.bundles[1:]):
            raise InputError("the weights were trained on other feature settings; average only VINs of one feature grid and raster")
        self.reads_maps = [b.config.in_channels == CHANNELS + 2 for b in self.bundles]
        self.maps = any(self.reads_maps)
        self.sizes = [len(networks(b.model)) for b in self.bundles]
        self.config = FreeSpaceConfig(rays=first.grid, carve=carve, samples=samples, surface=surface, cells=cells)
        self.carved: CarvedSpace | None = None

    def reset(self, scene, seed: int) -> None:
        grid = self.maps and self.config.carve == "grid"  # an 11-channel VIN reads no maps: nothing to carve
        self.carved = CarvedSpace(scene.center, scene.radius, self.config.cells) if grid else None

    def score(self, state) -> np.ndarray:
        """``(C,) float64``: the networks' mean expected rank of each candidate."""
        from lab import cell_depth

        from nbvplan.features import candidate_features
        from nbvplan.model import score_features

        at_cells = self.maps and self.config.surface == "features"
        feats = candidate_features(state, self.bundles[0].features)
        hit = cell_depth(state, self.bundles[0].features) if at_cells else None
        grid = feats.grid
        if self.maps:
            scene = state.scene
            cs = scene.candidates
            extra = free_space_maps(
                state.score_recon.points, scene.score_voxel_size, cs.poses[state.order], cs.poses, cs.intrinsics,
                scene.center, scene.radius, self.config, carved=self.carved, hit=hit,
            )
            full = np.concatenate([grid, extra], axis=1)
        ranks = [
            score_features(b, full if maps else grid, feats.empty, feats.base)
            for b, maps in zip(self.bundles, self.reads_maps)
        ]
        if len(ranks) == 1:
            return ranks[0]
        return sum(r * n for r, n in zip(ranks, self.sizes)) / sum(self.sizes)


def plan_mesh(args) -> list[dict]:
    """``(mesh path, category, seeds, evaluate settings, weights paths, carve, samples, surface, cells)`` -> the mesh's run
    records, as ``nbvplan evaluate`` writes them, planned with :class:`MapsVINScorer` (one
    ensemble of every network in the weights files)."""
    import time

    import torch

    torch.set_num_threads(1)
    from nbvplan.evaluation import run_record
    from nbvplan.mesh import load_mesh
    from lab import load_any_weights

    from nbvplan.io import json_safe
    from nbvplan.policy import plan
    from nbvplan.scene import Scene, SceneConfig

    path, category, seeds, settings, weights, carve, samples, surface, cells = args
    mesh = load_mesh(path, settings["mesh"]["up"], settings["mesh"]["scale_to"])
    scene = Scene(mesh, SceneConfig.from_dict(settings["scene"]))
    bundles = [load_any_weights(Path(w)) for w in weights]  # any channel count, every other check
    scorer = MapsVINScorer(bundles, carve, samples, surface, cells)
    runs = []
    for seed in seeds:
        t = time.perf_counter()
        result = plan(scene, scorer, settings["max_views"], seed)
        runs.append(json_safe(run_record(path, mesh, category, "vin", seed, result, time.perf_counter() - t)))
    return runs


def plan_like(run: Path, weights, out: Path, workers: int, max_views: int | None = None, carve: str = "exact",
              samples: int = 32, surface: str = "raster", cells: int = 128) -> int:
    """Plan RUN's VIN runs with ``weights`` (a path, or a list of paths whose networks are
    averaged, :class:`MapsVINScorer`) into ``out/evaluate.json`` (see the module doc), to
    ``max_views`` views (None: the run's own; more than the run's is refused), the maps carved by
    ``carve`` (:attr:`FreeSpaceConfig.carve`; use the one the weights' dataset was made with), with
    ``samples`` per ray, the rays stopped as ``surface`` says (:attr:`FreeSpaceConfig.surface`),
    a carved grid of ``cells`` per side; returns the number of plans."""
    import json

    from lab import load_any_weights

    from nbvplan.errors import InputError
    from nbvplan.io import write_json_atomic
    from nbvplan.parallel import run_tasks

    try:
        doc = json.loads((run / "evaluate.json").read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"'{run}' is not an 'nbvplan evaluate' folder ({exc}); give the --out of an evaluate run") from None
    weights = [Path(w) for w in (weights if isinstance(weights, (list, tuple)) else [weights])]
    MapsVINScorer([load_any_weights(w) for w in weights])  # refused here with its own message, before any plan starts
    if (out / "evaluate.json").exists():
        raise InputError(f"'{out}' already holds a run; give a new --out")
    views = doc["settings"]["max_views"]
    if max_views is not None and not 1 <= max_views <= views:
        raise InputError(f"--max-views {max_views} must be between 1 and the run's {views}; give e.g. --max-views 6")
    settings = doc["settings"] | {"max_views": max_views or views}
    meshes: dict[str, tuple[str, list[int]]] = {}
    for r in doc["runs"]:
        if r["policy"] == "vin":
            meshes.setdefault(r["mesh"], (r["category"], []))[1].append(int(r["seed"]))
    if not meshes:
        raise InputError(f"'{run}' has no VIN runs to plan again; evaluate with --policies vin")
    if samples < 1 or cells < 2:
        raise InputError(f"--samples {samples} and --cells {cells} must be at least 1 and 2; give e.g. --samples 32 --cells 128")
    tasks = [(m, c, sorted(seeds), settings, [str(w) for w in weights], carve, samples, surface, cells) for m, (c, seeds) in sorted(meshes.items())]
    runs = [r for _, part in run_tasks(plan_mesh, tasks, workers, None, ordered=True) for r in part]
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "evaluate.json", {"settings": settings | {"weights": ",".join(map(str, weights)), "carve": carve, "samples": samples, "surface": surface, "cells": cells}, "runs": runs, "source": str(run)})
    return len(runs)


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["plan"]:
        from nbvplan.errors import NbvplanError

        ap = argparse.ArgumentParser(description="Plan an evaluate run's VIN runs again with other weights.")
        ap.add_argument("run", type=Path)
        ap.add_argument("weights", type=Path, nargs="+", help="one or more weights files; several are averaged as one ensemble")
        ap.add_argument("--out", type=Path, required=True)
        ap.add_argument("--workers", type=int, default=2)
        ap.add_argument("--max-views", type=int, help="plan to this many views (default: the run's)")
        ap.add_argument("--carve", choices=("exact", "grid"), default="exact", help="how the maps find free space (as the weights' dataset)")
        ap.add_argument("--samples", type=int, default=32, help="samples per ray of the maps")
        ap.add_argument("--cells", type=int, default=128, help="side of the carved grid (--carve grid)")
        ap.add_argument("--surface", choices=("raster", "features"), default="raster",
                        help="where the maps' rays stop: a z-buffer of their own, or the image features' (no second z-buffer)")
        a = ap.parse_args(argv[1:])
        try:
            n = plan_like(a.run, a.weights, a.out, a.workers, a.max_views, a.carve, a.samples, a.surface, a.cells)
        except NbvplanError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"{n} plans -> {a.out / 'evaluate.json'}")
        return 0

    from nbvplan.errors import NbvplanError
    from nbvplan.features import CHANNELS
    from nbvplan.parallel import run_tasks

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--stages", default="3,4,5", help="decisions at these views captured")
    ap.add_argument("--rays", type=int, default=32, help="rays per side of a candidate's view (the feature grid)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--epochs", type=int, default=0, help="also fit each arm for this many epochs (0: only build)")
    ap.add_argument("--seeds", default="0", help="fit seeds, e.g. 0,1")
    ap.add_argument("--carve", choices=("exact", "grid"), default="exact",
                    help="how the maps find free space: every sample against every view, or a grid carved once per view")
    a = ap.parse_args(argv)
    try:
        stages = {int(x) for x in a.stages.split(",")}
        seeds = [int(x) for x in a.seeds.split(",")]
    except ValueError:
        print(f"error: --stages and --seeds take integers, e.g. 3,4,5 and 0,1; got '{a.stages}' and '{a.seeds}'", file=sys.stderr)
        return 2
    if min(stages) < 1:
        print(f"error: --stages takes views captured, integers >= 1; got '{a.stages}'", file=sys.stderr)
        return 2
    try:
        build(a.dataset, a.out, stages, a.rays, a.workers, a.carve)
    except NbvplanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if a.epochs < 1:
        return 0
    arms = [("without", CHANNELS), ("with", CHANNELS + 2)]
    tasks = [(a.out / arm, ch, a.epochs, seed, a.out / "weights" / f"{arm}-seed{seed}.safetensors") for seed in seeds for arm, ch in arms]
    done = [str(t[4]) for t in tasks if t[4].exists()]
    if done:
        print(f"error: '{done[0]}' exists; fit other --seeds, or move the weights away to refit", file=sys.stderr)
        return 2
    results = dict(run_tasks(_fit_arm, tasks, a.workers, None, ordered=True))
    print(f"# validation decisions of {a.dataset} at stages {sorted(stages)}; {a.epochs} epochs; share of the best RRI / Spearman per stage, validation loss")
    print("| input | seed | " + " | ".join(f"share {s}" for s in sorted(stages)) + " | " + " | ".join(f"Spearman {s}" for s in sorted(stages)) + " | loss |")
    print("|---|---:|" + "---:|" * (2 * len(stages) + 1))
    for i, (path, ch, _, seed, _) in enumerate(tasks):
        v = results[i]
        share = " | ".join(f"{v['top1_rri_share_by_stage'][str(s)]:.3f}" for s in sorted(stages))
        rho = " | ".join(f"{v['spearman_by_stage'][str(s)]:.3f}" for s in sorted(stages))
        print(f"| {'F_p, F_v + free-space maps' if ch > CHANNELS else 'F_p, F_v (shipped input)'} | {seed} | {share} | {rho} | {v['loss']:.3f} |")
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
