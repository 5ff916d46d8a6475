"""Run several policies over many meshes with the same seeds, and tabulate the mean per step."""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__
from .errors import InputError, MeshError
from .io import output_dir, write_json_atomic, write_text_atomic
from .mesh import MESH_SUFFIXES, load_mesh
from .pipeline import MeshOptions
from .policy import check_max_views, plan
from .report import json_safe
from .scene import Scene, SceneConfig
from .scoring import POLICIES, make_scorer

EVALUATE_OUTPUTS = ("evaluate.json", "evaluate.md")
TABLE_METRICS = (("chamfer_cm", "Chamfer distance (cm)", 2), ("chamfer_rel", "Chamfer distance / bbox diagonal (per mille)", 2), ("coverage", "coverage %", 1), ("f1", "F1", 3))


@dataclass(frozen=True)
class EvaluateConfig:
    """Settings of ``nbvplan evaluate``."""

    policies: tuple[str, ...] = ("vin", "coverage", "random", "uniform", "oracle")
    """Policies to compare; each runs on every mesh with every seed."""
    seeds: tuple[int, ...] = (0,)
    """Seeds (base views) shared by all policies."""
    max_views: int = 20
    mesh: MeshOptions = field(default_factory=MeshOptions)
    scene: SceneConfig = field(default_factory=SceneConfig)
    weights: str | None = None
    """VIN weights file (None: the shipped ones)."""
    time_budgets: tuple[float, ...] = ()
    """A time-budget sweep (seconds; the paper's Fig. 5): each plan runs until no candidate is
    reachable, with no cap on the number of views. Empty: plans of ``max_views`` views."""
    clearances: tuple[float, ...] = (0.0,)
    """Clearances compared in the sweep, metres (0: none; the paper's Fig. 6 uses 1 m)."""
    selects: tuple[str, ...] = ("gain",)
    """Selection rules compared in the sweep."""
    speed_mps: float = 4 * 0.44704
    capture_s: float = 0.0
    vin_mirror: bool = False
    """VIN scores each view as the mean over it and its mirror image (off: one pass, as the paper)."""


def _budget_runs(config: EvaluateConfig):
    """(label, Budget or None) for every plan variant of one policy."""
    from .budget import Budget

    if not config.time_budgets:
        return [(None, None)]
    out = []
    for tb in config.time_budgets:
        for c in config.clearances:
            for sel in config.selects:
                b = Budget(time_s=tb, speed_mps=config.speed_mps, capture_s=config.capture_s, clearance_m=c or None, select=sel)
                out.append(({"time_s": tb, "clearance_m": c, "select": sel}, b))
    return out


def sample_meshes(root: Path, count: int, offset: int = 0) -> list[Path]:
    """A deterministic, category-balanced sample of ``count`` meshes from the sub-folders of ``root``.

    Meshes are taken round-robin over the sub-folders, evenly spaced through each one's sorted
    file list; ``offset`` shifts the picks (a different offset below the spacing gives a disjoint
    sample).
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"mesh folder '{root}' does not exist; give a folder of mesh sub-folders")
    folders = sorted(p for p in root.iterdir() if p.is_dir())
    if not folders:
        raise InputError(f"'{root}' has no sub-folders of meshes")
    per = [count // len(folders) + (1 if i < count % len(folders) else 0) for i in range(len(folders))]
    out: list[Path] = []
    for f, n in zip(folders, per):
        fs = folder_meshes(f)
        if n == 0 or not fs:
            continue
        out.extend(fs[j] for j in spaced_indices(len(fs), n, offset))
    return out


def folder_meshes(folder: Path) -> list[Path]:
    """The mesh files directly in ``folder`` (by suffix), sorted by path."""
    return sorted(q for q in Path(folder).iterdir() if q.suffix.lower() in MESH_SUFFIXES)


def spaced_indices(length: int, n: int, offset: int = 0) -> list[int]:
    """``n`` indices evenly spaced through ``range(length)``, shifted by ``offset`` (modulo
    ``length``): the picks of :func:`sample_meshes` within one folder."""
    if n <= 0:
        return []
    step = length / n
    return [(int(i * step) + offset) % length for i in range(n)]


def parse_policies(text: str) -> tuple[str, ...]:
    names = tuple(p.strip() for p in text.split(",") if p.strip())
    if not names:
        raise InputError("--policies is empty; give a comma-separated list such as coverage,random,oracle")
    for n in names:
        if n not in POLICIES:
            raise InputError(f"unknown policy '{n}'; choose one of: {', '.join(POLICIES)}")
    return names


def read_categories(path: str | Path) -> dict[Path, str]:
    """Categories from a manifest: a JSON list of ``{"file": ..., "category": ...}`` entries (as
    ``../shared/meshes/manifest.json``) or an object ``{file: category}``; files are relative to
    the manifest's folder. Returns resolved path -> category."""
    from .io import read_json

    path = Path(path)
    doc = read_json(path, "categories manifest", 'a list of {"file": ..., "category": ...}')
    pairs = doc.items() if isinstance(doc, dict) else ((e.get("file"), e.get("category")) for e in doc if isinstance(e, dict)) if isinstance(doc, list) else None
    if pairs is None:
        raise InputError(f"categories manifest '{path}' is neither a list nor an object; give a list of {{\"file\": ..., \"category\": ...}}")
    out = {(path.parent / str(f)).resolve(): str(c) for f, c in pairs if f and c}
    if not out:
        raise InputError(f"categories manifest '{path}' names no file with a category; give entries with \"file\" and \"category\"")
    return out


def find_meshes_with_categories(paths: list[str | Path], categories: str | Path | None = None) -> list[tuple[Path, str]]:
    """Mesh files under ``paths`` with a category: from the ``categories`` manifest when it names
    the file, else the sub-folder under a given folder, else the parent folder's name."""
    found: list[tuple[Path, str]] = []
    for p in map(Path, paths):
        if p.is_dir():
            for q in sorted(p.rglob("*")):
                if q.is_file() and q.suffix.lower() in MESH_SUFFIXES:
                    rel = q.relative_to(p)
                    found.append((q, rel.parts[0] if len(rel.parts) > 1 else (p.resolve().name or "meshes")))
        elif p.is_file():
            found.append((p, p.resolve().parent.name))
        else:
            raise MeshError(f"'{p}' does not exist; give mesh files or folders that hold them")
    if not found:
        raise MeshError(f"no mesh files ({', '.join(MESH_SUFFIXES)}) found in {', '.join(map(str, paths))}")
    if categories is not None:
        table = read_categories(categories)
        found = [(p, table.get(p.resolve(), c)) for p, c in found]
    return found


_SCORERS: dict = {}


def _weights_digest(weights: str | None) -> bytes:
    """Digest of VIN's weights file and the JSON beside it (the shipped ones for None)."""
    from .scoring.vin import default_weights

    path = Path(weights) if weights is not None else default_weights()
    return _file_digest(path) + _file_digest(path.with_suffix(".json"))


def _scorer(policy: str, weights: str | None, mirror: bool = False):
    """One scorer per policy and process (VIN's weights load once per worker, again if their files change)."""
    key = (policy, weights, mirror, _weights_digest(weights) if policy == "vin" else None)
    if key not in _SCORERS:
        _SCORERS[key] = make_scorer(policy, weights=weights, mirror=mirror)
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
        result = plan(scene, _scorer(policy, config.weights, config.vin_mirror), views, seed, budget=budget)
        run = run_record(path, mesh, category, policy, seed, result, time.perf_counter() - t)
        if label is not None:
            run |= {"budget": label, "flight_s": result.flight_seconds, "travel_m": result.steps[-1].travel, "unsafe_legs": result.unsafe_legs()}
        runs.append(json_safe(run))
    return {"mesh": str(path), "runs": runs, "skipped": None}


def _file_digest(path: str | Path) -> bytes:
    from .io import file_digest

    try:
        return file_digest(path)
    except OSError:
        return b"missing"


def _fingerprint(settings: dict, path: str, category: str, weights_digest: bytes | None) -> str:
    """What a stored per-mesh result must match to be reused: ``settings`` (the config as a dict),
    version, mesh file and category, and the digest of the VIN weights and their JSON (None when
    VIN does not run)."""
    import hashlib

    h = hashlib.sha256()
    h.update(json.dumps([settings, __version__, str(path), category], sort_keys=True, default=str).encode())
    h.update(_file_digest(path))
    if weights_digest is not None:
        h.update(weights_digest)
    return h.hexdigest()


def _store_path(store: Path, path: str) -> Path:
    import zlib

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
    from .parallel import check_backend, run_tasks

    for p in config.policies:
        if p not in POLICIES:
            raise InputError(f"unknown policy '{p}'; choose one of: {', '.join(POLICIES)}")
    check_backend(workers, ray_address)
    meshes = find_meshes_with_categories(paths, categories)
    weights_digest = None
    if "vin" in config.policies:  # bad weights fail before any work
        _scorer("vin", config.weights, config.vin_mirror)
        weights_digest = _weights_digest(config.weights)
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


def _series(run: dict, key: str, max_views: int) -> np.ndarray:
    """Metric after 1..max_views views; a plan that stopped early keeps its last value."""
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
            arr = np.stack([_series(r, key, max_views) for r in rs])
            entry[key] = arr.mean(axis=0)[1:]
            if key == "chamfer_cm":
                entry["chamfer_cm_std"] = arr.std(axis=0)[1:]
        rel = np.stack([_series(r, "chamfer", max_views) / r["diagonal_m"] * 1000.0 for r in rs])
        entry["chamfer_rel"] = rel.mean(axis=0)[1:]
        out[policy] = entry
    return out


def summarize_sweep(runs: list[dict]) -> list[dict]:
    """Per policy, clearance, selection rule and time budget: mean final metrics over meshes and seeds."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        b = r["budget"]
        groups.setdefault((r["policy"], b["clearance_m"], b["select"], b["time_s"]), []).append(r)
    out = []
    for (policy, clearance, select, tb), rs in groups.items():
        out.append({
            "policy": policy, "clearance_m": clearance, "select": select, "time_s": tb, "runs": len(rs),
            "chamfer_cm": float(np.mean([r["steps"][-1]["chamfer_cm"] for r in rs])),
            "coverage": float(np.mean([r["steps"][-1]["coverage"] for r in rs])),
            "views": float(np.mean([len(r["steps"]) for r in rs])),
            "flight_s": float(np.mean([r["flight_s"] for r in rs])),
            "unsafe_legs": int(sum(r["unsafe_legs"] for r in rs)),
        })
    return out


def sweep_markdown(sweep: list[dict]) -> str:
    """Rows: time budgets; columns: policy (with clearance and selection rule); cells: mean final
    Chamfer distance in cm with the mean number of views in brackets."""
    cols = sorted({(e["policy"], e["clearance_m"], e["select"]) for e in sweep}, key=lambda c: (c[0], c[1], c[2]))
    budgets = sorted({e["time_s"] for e in sweep})
    cell = {(e["policy"], e["clearance_m"], e["select"], e["time_s"]): e for e in sweep}
    name = lambda c: c[0] + (f", {c[1]:g} m clearance" if c[1] else "") + (", gain/s" if c[2] == "gain-per-second" else "")  # noqa: E731
    lines = ["| time budget (s) | " + " | ".join(name(c) for c in cols) + " |", "|---:|" + "---:|" * len(cols)]
    for tb in budgets:
        lines.append(f"| {tb:g} | " + " | ".join(
            f"{cell[c + (tb,)]['chamfer_cm']:.2f} [{cell[c + (tb,)]['views']:.1f}]" if c + (tb,) in cell else "-" for c in cols
        ) + " |")
    unsafe = [f"{name(c)}: {sum(cell[c + (tb,)]['unsafe_legs'] for tb in budgets if c + (tb,) in cell)}" for c in cols]
    lines += ["", "Legs that came closer than the clearance to the true mesh (all budgets): " + "; ".join(unsafe)]
    return "\n".join(lines)


def markdown_table(summary: dict, key: str, digits: int) -> str:
    policies = list(summary)
    views = summary[policies[0]]["views"]
    lines = ["| views | " + " | ".join(policies) + " |", "|---:|" + "---:|" * len(policies)]
    for i, v in enumerate(views):
        lines.append(f"| {v} | " + " | ".join(f"{summary[p][key][i]:.{digits}f}" for p in policies) + " |")
    return "\n".join(lines)


def evaluate_markdown(doc: dict) -> str:
    s = doc["settings"]
    views = f"time budgets {s['time_budgets']} s at {s['speed_mps']:.3f} m/s, no view cap" if s.get("time_budgets") else f"{s['max_views']} views"
    lines = [
        "# nbvplan evaluate",
        "",
        f"- {doc['meshes']} meshes, policies {', '.join(s['policies'])}, seeds {s['seeds']}, "
        f"{views}; mean over meshes and seeds; nbvplan {doc['nbvplan_version']}, {doc['seconds']:.0f} s",
    ]
    if doc["skipped"]:
        lines.append(f"- skipped {len(doc['skipped'])} unreadable meshes (see evaluate.json)")
    if doc.get("sweep"):
        lines += ["", "## Time-budget sweep: mean final Chamfer distance (cm) [mean views]", "", sweep_markdown(doc["sweep"])]
    for key, title, digits in TABLE_METRICS if doc["summary"] else ():
        lines += ["", f"## {title}", "", markdown_table(doc["summary"], key, digits)]
    for cat, summary in doc["by_category"].items():
        lines += ["", f"## {cat}: Chamfer distance (cm)", "", markdown_table(summary, "chamfer_cm", 2)]
    return "\n".join(lines) + "\n"


def evaluate_outputs(html: bool = True) -> tuple[str, ...]:
    """The names an evaluation writes into its output folder."""
    return EVALUATE_OUTPUTS + (("report.html", "plots") if html else ())


def write_evaluation(doc: dict, out: str | Path, force: bool = False, html: bool = True) -> Path:
    """Write evaluate.json and evaluate.md (and with ``html``, report.html and plots/*.png) into ``out``."""
    names = evaluate_outputs(html)
    with output_dir(out, names, force) as tmp:
        write_json_atomic(tmp / "evaluate.json", doc)
        write_text_atomic(tmp / "evaluate.md", evaluate_markdown(doc))
        if html:
            from .html_report import evaluation_html
            from .plots import evaluation_plots

            plots = evaluation_plots(doc)
            (tmp / "plots").mkdir()
            for name, png in plots.items():
                (tmp / "plots" / f"{name}.png").write_bytes(png)
            write_text_atomic(tmp / "report.html", evaluation_html(doc, plots))
    return Path(out)
