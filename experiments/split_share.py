"""How well does a VIN pick on the meshes it was fitted on, against the meshes it was not? Per category.

Usage: python experiments/split_share.py DATASET [DATASET...] --weights W [--stages 3,4,5]

For every (mesh, stage) decision of the datasets' training and validation splits at ``--stages``
(views captured), VIN's top choice by expected rank is compared with the oracle: its RRI over
the best RRI of the decision (as ``nbvplan train fit`` logs ``top1_rri_share``, leaving out
decisions where no candidate improves). Prints one row per split and category (the manifest's)
with the mean share at each stage, the decisions behind it and the mean over the stages. The
training split's rows are in sample for weights fitted on that dataset: the gap to the
validation rows is how far the fit carries over to new meshes, and a low training row says the
fit does not reach those decisions even on the meshes it saw.

Exit 2 with one line for a folder that is not a dataset, weights that do not load, or a bad
``--stages``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def shares(datasets: list[Path], weights: Path, stages: set[int]) -> dict[tuple[str, str, int], list[float]]:
    """``(split, category, stage)`` -> the shares of the best RRI of VIN's top choice, one per decision."""
    import torch

    from lab import dataset_categories, dataset_groups

    from nbvplan.model import load_weights, score_features

    bundle = load_weights(weights, device=torch.device("cpu"))
    category = dataset_categories(datasets)
    out: dict[tuple[str, str, int], list[float]] = {}
    for split in ("train", "val"):
        for g in dataset_groups(datasets, split):
            stage = int(g["base"][0])
            if stage not in stages or g["rri"].max() <= 0:
                continue
            score = score_features(bundle, g["grid"].astype(np.float32), g["empty"], float(stage))
            out.setdefault((split, category[g["mesh"]], stage), []).append(float(g["rri"][int(np.argmax(score))] / g["rri"].max()))
    return out


def main(argv: list[str] | None = None) -> int:
    from nbvplan.errors import NbvplanError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", type=Path, nargs="+")
    ap.add_argument("--weights", type=Path, default=Path("weights/vin.safetensors"))
    ap.add_argument("--stages", default="3,4,5", help="decisions at these views captured")
    a = ap.parse_args(argv)
    try:
        stages = sorted({int(x) for x in a.stages.split(",")})
    except ValueError:
        stages = []
    if not stages or stages[0] < 1:
        print(f"error: --stages takes views captured, integers >= 1 such as 3,4,5; got '{a.stages}'", file=sys.stderr)
        return 2
    try:
        got = shares(a.datasets, a.weights, set(stages))
    except NbvplanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"# share of the best RRI of VIN's top choice ({a.weights}), per split and category; (decisions)")
    print("| split | category | " + " | ".join(f"stage {s}" for s in stages) + " | mean |")
    print("|---|---|" + "---:|" * (len(stages) + 1))
    for split in ("train", "val"):
        for cat in sorted({k[1] for k in got if k[0] == split}):
            cells = [got.get((split, cat, s), []) for s in stages]
            row = " | ".join(f"{np.mean(c):.3f} ({len(c)})" if c else "-" for c in cells)
            print(f"| {split} | {cat} | {row} | {np.mean(sum(cells, [])):.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
