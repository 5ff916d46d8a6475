"""Peak memory of the fit's input normalisation: concatenating the training set against ``channel_stats``.

Usage: python benchmarks/fit_memory.py DATASET

``nbvplan train fit`` normalises each feature channel by its mean and standard deviation over the
training split. It used to take them from one float32 concatenation of every training grid (the
shards hold float16), whose ``std`` allocates a temporary of the same size again; it now calls
``nbvplan.training.channel_stats``, one (mesh, stage) group at a time. Each way runs in its own
process after loading the split as ``fit`` does; the script prints the peak resident memory of
each (``ru_maxrss``), the loaded split alone, the ratio, and whether the two give the same
statistics bit for bit (they must: the shipped weights depend on them).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

CHILD = r"""
import json, resource, sys, time
import numpy as np
from nbvplan.dataset import load_split, read_manifest
from nbvplan.training import channel_stats

dataset, way = sys.argv[1], sys.argv[2]
train = load_split(dataset, read_manifest(dataset), "train")
loaded = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
if way == "concatenate":
    allg = np.concatenate([g["grid"] for g in train]).astype(np.float32)
    mean, std = allg.mean(axis=(0, 2, 3)), allg.std(axis=(0, 2, 3))
else:
    mean, std = channel_stats([g["grid"] for g in train])
print(json.dumps({"loaded_kb": loaded, "peak_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  "seconds": time.perf_counter() - t, "samples": int(sum(len(g["grid"]) for g in train)),
                  "mean": mean.tobytes().hex(), "std": std.tobytes().hex()}))
"""


def run(dataset: str, way: str) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, dataset, way], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"error: the {way} run failed: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    a = ap.parse_args()
    t = time.perf_counter()
    base, new = run(a.dataset, "concatenate"), run(a.dataset, "channel_stats")
    gb = 1024 * 1024
    print(f"# fit normalisation memory: {a.dataset}, {base['samples']} training samples ({time.perf_counter() - t:.0f} s)\n")
    print("| way | split loaded (GiB) | peak (GiB) | added by the statistics (GiB) | seconds |")
    print("|---|---:|---:|---:|---:|")
    for name, r in (("concatenate (before)", base), ("channel_stats (now)", new)):
        print(f"| {name} | {r['loaded_kb'] / gb:.2f} | {r['peak_kb'] / gb:.2f} | {(r['peak_kb'] - r['loaded_kb']) / gb:.2f} | {r['seconds']:.1f} |")
    print(f"\npeak now / before: {new['peak_kb'] / base['peak_kb']:.2f}")
    same = base["mean"] == new["mean"] and base["std"] == new["std"]
    print(f"statistics identical bit for bit: {'yes' if same else 'NO'}")
    if not same:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
