"""Run several policies over many meshes with the same seeds, and tabulate the mean per step."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .budget import Budget
from .errors import InputError, MeshError
from .io import file_digest, json_safe, write_json_atomic
from .mesh import MeshOptions, load_mesh
from .mesh_files import find_meshes_with_categories
from .parallel import check_backend, run_tasks
from .policy import check_max_views, plan
from .scene import Scene, SceneConfig
from .scoring import SCORERS, make_scorer
from .scoring.vin import resolve_weights


@dataclass(frozen=True)
class EvaluateConfig:
    """Settings of ``nbvplan evaluate``."""

    policies: tuple[str, ...] = tuple(SCORERS)
    """Policies to compare; each runs on every mesh with every seed."""
    seeds: tuple[int, ...] = (0,)
    """Seeds (base views) shared by all policies."""
    max_views: int = 20
    mesh: MeshOptions = field(default_factory=MeshOptions)
    scene: SceneConfig = field(default_factory=SceneConfig)
    weights: str | None = None
    """VIN weights file (None: the shipped ones for ``scene.depth_noise``, the sensor's noise model)."""
    time_budgets: tuple[float, ...] = ()
    """A time-budget sweep (seconds; the paper's Fig. 5): each plan runs until no candidate is
    reachable, with no cap on the number of views. Empty: plans of ``max_views`` views."""
    clearances: tuple[float, ...] = (0.0,)
    """Clearances compared in the sweep, metres (0: none; the paper's Fig. 6 uses 1 m)."""
    selects: tuple[str, ...] = ("gain",)
    """Selection rules compared in the sweep."""
    budget_modes: tuple[str, ...] = ("leg",)
    """Budget modes compared in the sweep: ``leg`` (greedy legs) and/or ``tour`` (the tour flown)."""
    speed_mps: float = 4 * 0.44704
    capture_s: float = 0.0
    fly: str | None = None
    """Where legs may go (``--fly``); None: the plans' default (``recon``). Without a time-budget
    sweep, ``known-free`` plans keep the first of ``clearances``."""


def _budget_runs(config: EvaluateConfig):
    """(label, Budget or None) for every plan variant of one policy."""
    if not config.time_budgets:
        if config.fly is None:
            return [(None, None)]
        c = config.clearances[0]
        return [({"fly": config.fly, "clearance_m": c}, Budget(clearance_m=c or None, fly=config.fly))]
    out = []
    for tb in config.time_budgets:
        for c in config.clearances:
            for sel in config.selects:
                for mode in config.budget_modes:
                    b = Budget(time_s=tb, speed_mps=config.speed_mps, capture_s=config.capture_s, clearance_m=c or None, select=sel, mode=mode, fly=config.fly)
                    label = {"time_s": tb, "clearance_m": c, "select": sel}
                    if mode != "leg":  # leg-mode labels stay as before, so stored results still match
                        label["mode"] = mode
                    if config.fly is not None:
                        label["fly"] = config.fly
                    out.append((label, b))
    return out


def parse_policies(text: str) -> tuple[str, ...]:
    """``"vin,coverage"`` -> ``("vin", "coverage")``; an :class:`InputError` naming an unknown policy."""
    names = tuple(p.strip() for p in text.split(",") if p.strip())
    if not names:
        raise InputError("--policies is empty; give a comma-separated list such as coverage,random,oracle")
    for n in names:
        if n not in SCORERS:
            raise InputError(f"unknown policy '{n}'; choose one of: {', '.join(SCORERS)}")
    return names


_SCORERS: dict = {}


def _weights_digest(weights: str | None, depth_noise: str = "none") -> bytes:
    """Digest of VIN's weights file and the JSON beside it (None: the shipped ones for the sensor's
    noise model ``depth_noise``)."""
    path = resolve_weights(weights, depth_noise)
    return _file_digest(path) + _file_digest(path.with_suffix(".json"))


def _scorer(policy: str, weights: str | None, depth_noise: str = "none"):
    """One scorer per policy and process (VIN's weights load once per worker, again if their files change)."""
    key = (policy, weights, depth_noise, _weights_digest(weights, depth_noise) if policy == "vin" else None)
    if key not in _SCORERS:
        _SCORERS[key] = make_scorer(policy, weights=weights, depth_noise=depth_noise)
    return _SCORERS[key]


def run_record(path, mesh, category: str, policy: str, seed: int, result, seconds: float) -> dict:
    """One plan's entry in ``evaluate.json``'s ``runs`` (before :func:`json_safe`): the mesh file,
    name, category and diagonal, the policy and seed, the stop reason, the seconds it took and
    each step's candidate and metrics (``result`` a :class:`nbvplan.policy.PlanResult`)."""
    return {
        "mesh": str(path),
        "name": mesh.name,
        "category": category,
        "policy": policy,
        "seed": seed,
        "diagonal_m": mesh.diagonal,
        "stop_reason": result.stop_reason,
        "seconds": seconds,
        "steps": [{"step": s.step, "candidate": s.candidate, **s.metrics.to_dict()} for s in result.steps],
    }


def evaluate_mesh(task: tuple[str, str, EvaluateConfig]) -> dict:
    """Every policy, seed and budget of one mesh: ``{"mesh", "runs": [...], "skipped": None}``, or
    ``{"mesh", "runs": [], "skipped": {"mesh", "reason"}}`` when the file cannot be read.

    A top-level function of one argument, so that worker processes and Ray can run it.
    """
    path, category, config = task
    try:
        mesh = load_mesh(path, config.mesh.up, config.mesh.scale_to)
    except MeshError as exc:
        return {"mesh": str(path), "runs": [], "skipped": {"mesh": str(path), "reason": str(exc)}}
    scene = Scene(mesh, config.scene)
    check_max_views(config.max_views, len(scene.candidates))
    views = len(scene.candidates) if config.time_budgets else config.max_views
    runs = []
    for seed, policy, (label, budget) in ((sd, po, bu) for sd in config.seeds for po in config.policies for bu in _budget_runs(config)):
        t = time.perf_counter()
        result = plan(scene, _scorer(policy, config.weights, config.scene.depth_noise), views, seed, budget=budget)
        run = run_record(path, mesh, category, policy, seed, result, time.perf_counter() - t)
        if label is not None:
            if result.tour_length is not None:  # flown as the plan's tour
                flight, travel = budget.tour_seconds(result.tour_length, len(result.steps) - 1), result.tour_length
            else:
                flight, travel = result.flight_seconds, result.steps[-1].travel
            run |= {"budget": label, "flight_s": flight, "travel_m": travel, "unsafe_legs": result.unsafe_legs()}
        runs.append(json_safe(run))
    return {"mesh": str(path), "runs": runs, "skipped": None}


def _file_digest(path: str | Path) -> bytes:
    try:
        return file_digest(path)
    except OSError:
        return b"missing"


def _fingerprint(settings: dict, path: str, category: str, weights_digest: bytes | None) -> str:
    """What a stored per-mesh result must match to be reused: ``settings`` (the config as a dict),
    version, mesh file and category, and the digest of the VIN weights and their JSON (None when
    VIN does not run)."""
    h = hashlib.sha256()
    h.update(json.dumps([settings, __version__, str(path), category], sort_keys=True, default=str).encode())
    h.update(_file_digest(path))
    if weights_digest is not None:
        h.update(weights_digest)
    return h.hexdigest()


def _store_path(store: Path, path: str) -> Path:
    return store / f"{zlib.crc32(str(path).encode()):08x}_{Path(path).stem}.json"


def _load_stored(store: Path | None, path: str, fingerprint: str) -> dict | None:
    if store is None:
        return None
    f = _store_path(store, path)
    try:
        doc = json.loads(f.read_text())
    except (OSError, ValueError):
        return None
    return doc.get("result") if doc.get("fingerprint") == fingerprint else None


def evaluate(
    paths: list[str | Path],
    config: EvaluateConfig,
    on_run: Callable[[dict], None] | None = None,
    on_skip: Callable[[dict], None] | None = None,
    workers: int = 1,
    ray_address: str | None = None,
    store: str | Path | None = None,
    on_mesh: Callable[[dict], None] | None = None,
    categories: str | Path | None = None,
) -> dict:
    """Plan with every policy and seed over every mesh; returns the ``evaluate.json`` document.

    Meshes run in ``workers`` processes, or on Ray at ``ray_address`` (see
    :mod:`nbvplan.parallel`); the document is the same whatever the backend, apart from timings.
    With ``store`` (a folder), each mesh's result is written there as it finishes, and results
    already there from the same settings, nbvplan version, weights and mesh file are reused, so an
    interrupted evaluation resumes. A mesh that cannot be read is skipped and listed under
    ``skipped`` with its reason. ``on_run`` is called with each finished run, ``on_skip`` with each
    skipped mesh, ``on_mesh`` with each mesh's result (``"resumed": True`` if it was reused).
    ``categories``: a manifest naming each file's category (:func:`read_categories`).
    """
    for p in config.policies:
        if p not in SCORERS:
            raise InputError(f"unknown policy '{p}'; choose one of: {', '.join(SCORERS)}")
    check_backend(workers, ray_address)
    meshes = find_meshes_with_categories(paths, categories)
    weights_digest = None
    if "vin" in config.policies:  # bad weights fail before any work
        _scorer("vin", config.weights, config.scene.depth_noise)
        weights_digest = _weights_digest(config.weights, config.scene.depth_noise)
    store = Path(store) if store is not None else None
    if store is not None:
        store.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results: dict[int, dict] = {}
    tasks, todo = [], []
    settings = dataclasses.asdict(config)
    for i, (path, category) in enumerate(meshes):
        fp = _fingerprint(settings, str(path), category, weights_digest)
        stored = _load_stored(store, str(path), fp)
        if stored is not None:
            results[i] = stored
            _report(stored, on_run, on_skip, on_mesh, resumed=True)
        else:
            tasks.append((str(path), category, config))
            todo.append((i, fp))
    for j, res in run_tasks(evaluate_mesh, tasks, workers, ray_address):
        i, fp = todo[j]
        results[i] = res
        if store is not None:
            write_json_atomic(_store_path(store, res["mesh"]), {"fingerprint": fp, "result": res})
        _report(res, on_run, on_skip, on_mesh, resumed=False)
    ordered = [results[i] for i in range(len(meshes))]
    runs = [r for res in ordered for r in res["runs"]]
    skipped = [res["skipped"] for res in ordered if res["skipped"]]
    if not runs:
        raise MeshError("none of the meshes could be read; " + "; ".join(s["reason"] for s in skipped[:3]))
    categories = sorted({r["category"] for r in runs})
    doc = {
        "nbvplan_version": __version__,
        "settings": dataclasses.asdict(config),
        "meshes": len({r["mesh"] for r in runs}),
        "skipped": skipped,
        "seconds": time.perf_counter() - t0,
        "summary": {} if config.time_budgets else summarize(runs, config.policies, config.max_views),
        "by_category": {c: summarize([r for r in runs if r["category"] == c], config.policies, config.max_views) for c in categories}
        if len(categories) > 1 and not config.time_budgets
        else {},
        "sweep": summarize_sweep(runs) if config.time_budgets else [],
        "runs": runs,
    }
    return json_safe(doc)


def without_timings(doc: dict) -> dict:
    """A copy of an evaluate document without its wall times, the only part that may differ
    between backends, worker counts and resumed runs."""
    d = json.loads(json.dumps(doc))
    d.pop("seconds", None)
    for r in d["runs"]:
        r.pop("seconds", None)
    return d


def _report(res: dict, on_run, on_skip, on_mesh, resumed: bool) -> None:
    if res["skipped"] and on_skip is not None:
        on_skip(res["skipped"])
    for run in res["runs"]:
        if on_run is not None:
            on_run(run)
    if on_mesh is not None:
        on_mesh({**res, "resumed": resumed})


def metric_series(run: dict, key: str, max_views: int) -> np.ndarray:
    """``(max_views,) float64`` metric ``key`` of one run after 1..max_views views; a plan that
    stopped early keeps its last value (NaN before its first step)."""
    vals = {s["step"]: s[key] for s in run["steps"]}
    out = np.full(max_views, np.nan)
    last = np.nan
    for k in range(1, max_views + 1):
        if k in vals:
            last = np.nan if vals[k] is None else float(vals[k])  # None: a non-finite value in JSON
        out[k - 1] = last
    return out


def summarize(runs: list[dict], policies: tuple[str, ...], max_views: int) -> dict:
    """Per policy, the mean over runs of each table metric after each number of views (2..max)."""
    out: dict = {}
    for policy in policies:
        rs = [r for r in runs if r["policy"] == policy]
        if not rs:
            continue
        entry = {"runs": len(rs), "views": list(range(2, max_views + 1))}
        for key in ("chamfer_cm", "coverage", "f1", "accuracy", "completeness"):
            arr = np.stack([metric_series(r, key, max_views) for r in rs])
            entry[key] = arr.mean(axis=0)[1:]
            if key == "chamfer_cm":
                entry["chamfer_cm_std"] = arr.std(axis=0)[1:]
        rel = np.stack([metric_series(r, "chamfer", max_views) / r["diagonal_m"] * 1000.0 for r in rs])
        entry["chamfer_rel"] = rel.mean(axis=0)[1:]
        out[policy] = entry
    return out


def summarize_sweep(runs: list[dict]) -> list[dict]:
    """Per policy, clearance, selection rule and time budget: mean final metrics over meshes and seeds."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        b = r["budget"]
        groups.setdefault((r["policy"], b["clearance_m"], b["select"], b.get("mode", "leg"), b["time_s"]), []).append(r)
    out = []
    for (policy, clearance, select, mode, tb), rs in groups.items():
        out.append({
            "policy": policy, "clearance_m": clearance, "select": select, "mode": mode, "time_s": tb, "runs": len(rs),
            "chamfer_cm": float(np.mean([r["steps"][-1]["chamfer_cm"] for r in rs])),
            "coverage": float(np.mean([r["steps"][-1]["coverage"] for r in rs])),
            "views": float(np.mean([len(r["steps"]) for r in rs])),
            "flight_s": float(np.mean([r["flight_s"] for r in rs])),
            "unsafe_legs": int(sum(r["unsafe_legs"] for r in rs)),
        })
    return out


