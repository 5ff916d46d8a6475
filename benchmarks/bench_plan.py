"""Planning speed and memory: time per step for each scorer, fast vs naive oracle, whole-plan time.

Usage: python benchmarks/bench_plan.py [--steps 6] [--naive-candidates 120] [--baseline REV]

For the shipped example (examples/house.obj) and a generated 200k-face mesh it prints, each
measured in its own process so that peak memory is per mesh:

- scene set-up and ground-truth time;
- the median time of one planning step (scoring all 120 candidates) for every scorer;
- the fast oracle against the naive oracle (fuse each candidate, recompute Chamfer from scratch)
  at the same plan state, in the same run, and their ratio;
- peak resident memory of the process.

Then it times a whole 20-view ``nbvplan plan`` of the example through the installed CLI (VIN, the
default policy), start-up and set-up included. With ``--baseline REV`` (a git revision, e.g.
``HEAD~5``) every measurement is also made with that revision's code, checked out in a temporary
worktree and put first on ``PYTHONPATH``, in the same run, and the ratios new / baseline are printed. Targets on the 2-core CI machine: a coverage step
<= 0.10 s and a VIN step <= 0.15 s (or, as this machine's speed varies from day to day, about 0.5x
and 0.35x of ``1fdaf3a``'s in the same run), fast/naive oracle >= 100x, the whole plan <= 8 s and
``--help`` < 0.5 s.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
IMPORTS = (
    "import nbvplan.cli, nbvplan.pipeline, nbvplan.scoring.vin, open3d, trimesh, scipy.spatial; import importlib.util as u; "
    "u.find_spec('numba') and __import__('numba'); u.find_spec('nbvplan.inference') or __import__('torch')"
)
"""What a plan imports before it plans (Numba only where the code has it; torch only where VIN scores with it)."""


def rock_200k(path: Path) -> Path:
    """A rock-like displaced UV sphere with about 200k faces, 3 m across, resting on z = 0."""
    import trimesh

    s = trimesh.creation.uv_sphere(radius=1.5, count=[224, 224])
    d = s.vertices / np.linalg.norm(s.vertices, axis=1, keepdims=True)
    bump = 1.0 + 0.08 * np.sin(5 * d[:, 0]) * np.cos(7 * d[:, 1]) + 0.05 * np.sin(11 * d[:, 2])
    v = s.vertices * bump[:, None] * [1.0, 0.8, 0.6]
    v[:, 2] -= v[:, 2].min()
    trimesh.Trimesh(v, s.faces, process=False).export(str(path))
    return path


def one(mesh_path: str, steps: int, naive_candidates: int) -> dict:
    from nbvplan.mesh import load_mesh
    from nbvplan.policy import plan
    from nbvplan.scene import Scene
    from nbvplan.scoring import SCORERS, make_scorer
    from nbvplan.scoring.oracle import naive_rri

    out: dict = {"mesh": Path(mesh_path).name}
    t = time.perf_counter()
    mesh = load_mesh(mesh_path)
    scene = Scene(mesh)
    out["faces"] = len(mesh.faces)
    out["setup_s"] = time.perf_counter() - t
    t = time.perf_counter()
    _ = scene.gt
    out["gt_s"] = time.perf_counter() - t
    out["gt_points"] = len(scene.gt)
    step_s = {}
    for name in tuple(SCORERS):
        scorer = make_scorer(name)
        t = time.perf_counter()
        result = plan(scene, scorer, steps + 2, seed=0, track_metrics=True)
        reset_s = time.perf_counter() - t - sum(sum(s.timings.values()) for s in result.steps)
        nbv = [s.timings["score"] for s in result.steps if s.kind == "nbv"]
        step_s[name] = {"score_s": float(np.median(nbv)), "reset_s": max(reset_s, 0.0), "points": len(result.recon)}
        if name == "oracle":
            oracle_result = result
    out["step_s"] = step_s
    # Fast vs naive oracle at the same state: after the plan's last step.
    from nbvplan.state import PlanState

    state = PlanState.start(scene, [s.candidate for s in oracle_result.steps])
    oracle = make_scorer("oracle")
    oracle.reset(scene, 0)
    fast = oracle.score(state)  # the first call catches up with the state; later steps are incremental
    t = time.perf_counter()
    reps = 5
    for _ in range(reps):
        fast = oracle.score(state)
    fast_s = (time.perf_counter() - t) / reps
    cands = list(range(min(naive_candidates, len(scene.candidates))))
    t = time.perf_counter()
    slow = naive_rri(state, cands)
    naive_s = (time.perf_counter() - t) * len(scene.candidates) / len(cands)
    out["oracle"] = {
        "fast_s": fast_s,
        "naive_s": naive_s,
        "ratio": naive_s / fast_s,
        "max_abs_diff": float(np.nanmax(np.abs(fast[cands] - slow[cands]))),
        "naive_candidates_timed": len(cands),
    }
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=6, help="NBV steps timed per scorer")
    ap.add_argument("--naive-candidates", type=int, default=120, help="candidates the naive oracle is timed on")
    ap.add_argument("--baseline", help="a git revision whose code is measured beside this one, in the same run")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        print(json.dumps(one(a.one, a.steps, a.naive_candidates)))
        return
    tmp = Path(tempfile.mkdtemp(prefix="nbvbench"))
    meshes = [ROOT / "examples" / "house.obj", rock_200k(tmp / "rock200k.ply")]
    plain = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}  # as an installed package runs: from bytecode
    envs = {"this": plain}
    if a.baseline:
        tree = tmp / "baseline"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), a.baseline], check=True, capture_output=True)
        envs["baseline"] = {**plain, "PYTHONPATH": str(tree / "src")}
    rows, base_rows = [], []
    for m in meshes:
        for name, env in envs.items():
            r = subprocess.run(
                [sys.executable, __file__, "--one", str(m), "--steps", str(a.steps), "--naive-candidates", str(a.naive_candidates)],
                capture_output=True, text=True, check=True, env=env,
            )
            (rows if name == "this" else base_rows).append(json.loads(r.stdout.strip().splitlines()[-1]))
    import torch

    print(f"# nbvplan planning benchmark (torch {torch.__version__}, {torch.get_num_threads()} threads, 120 candidates, 512x512)")
    for r in rows:
        print(f"\n## {r['mesh']}: {r['faces']} faces, {r['gt_points']} GT points")
        print(f"set-up {r['setup_s']:.2f} s, ground truth {r['gt_s']:.2f} s, peak RSS {r['peak_rss_mb']:.0f} MB")
        print("| scorer | median time per step (s) | one-off reset (s) | points after plan |")
        print("|---|---:|---:|---:|")
        for name, s in r["step_s"].items():
            print(f"| {name} | {s['score_s']:.3f} | {s['reset_s']:.2f} | {s['points']} |")
        o = r["oracle"]
        print(
            f"oracle step: fast {o['fast_s'] * 1000:.1f} ms vs naive {o['naive_s']:.2f} s "
            f"(timed on {o['naive_candidates_timed']} candidates) -> {o['ratio']:.0f}x; max |fast - naive| RRI {o['max_abs_diff']:.2e}"
        )
        cov = r["step_s"]["coverage"]["score_s"]
        print(f"coverage step {cov:.3f} s (target <= 0.10 s: {'met' if cov <= 0.10 else 'NOT met'})")
        if "vin" in r["step_s"]:
            vin = r["step_s"]["vin"]["score_s"]
            print(f"VIN step {vin:.3f} s = {vin / cov:.2f}x the coverage step (target <= 0.15 s: {'met' if vin <= 0.15 else 'NOT met'})")
    for r, b in zip(rows, base_rows):
        print(f"\n## {r['mesh']}: this code / baseline {a.baseline}, median step time")
        print("| scorer | this (s) | baseline (s) | ratio | points this / baseline |")
        print("|---|---:|---:|---:|---:|")
        for name, s in r["step_s"].items():
            if name in b["step_s"]:
                o = b["step_s"][name]
                print(f"| {name} | {s['score_s']:.3f} | {o['score_s']:.3f} | {s['score_s'] / o['score_s']:.2f}x | {s['points']} / {o['points']} |")
    wholes = {}
    for name, env in envs.items():
        out = tmp / f"plan_{name}"
        t = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "nbvplan.cli", "plan", str(ROOT / "examples" / "house.obj"), "--max-views", "20", "--out", str(out), "--quiet"],
            check=True, env=env,
        )
        wholes[name] = time.perf_counter() - t
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "nbvplan.cli", "--help"], check=True, env=env, capture_output=True)
        wholes[name + "_help"] = time.perf_counter() - t
        t = time.perf_counter()  # what the first planning command imports before it plans
        subprocess.run([sys.executable, "-c", IMPORTS], check=True, env=env, capture_output=True)
        wholes[name + "_imports"] = time.perf_counter() - t
    whole = wholes["this"]
    print(f"\nwhole `nbvplan plan examples/house.obj --max-views 20` (vin): {whole:.1f} s (target <= 8 s: {'met' if whole <= 8 else 'NOT met'}); "
          f"`nbvplan --help` {wholes['this_help']:.2f} s (target < 0.5 s: {'met' if wholes['this_help'] < 0.5 else 'NOT met'}); "
          f"a plan's imports (the CLI, Open3D, trimesh, SciPy, Numba; torch where VIN scores with it) {wholes['this_imports']:.2f} s")
    if a.baseline:
        print(f"baseline {a.baseline}: whole plan {wholes['baseline']:.1f} s ({whole / wholes['baseline']:.2f}x), `--help` {wholes['baseline_help']:.2f} s, "
              f"imports {wholes['baseline_imports']:.2f} s")
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tmp / "baseline")], check=False, capture_output=True)


if __name__ == "__main__":
    main()
