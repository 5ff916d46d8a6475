"""How much of each decision's best gain the ordinal labels themselves can tell apart.

Usage: python experiments/label_ceiling.py DATASET [--classes 15,30,60]

VIN is fitted to classes, not to RRIs: with K equal-frequency classes a decision's best
candidate shares its class with every other candidate that falls in the same bin, and a VIN
that got every class right could still pick any of them. For each K the label binning is fitted
on the dataset's training split exactly as ``nbvplan train fit --classes K`` fits it; then, on
the validation split, per capture stage (views before the decision), the script prints the
expected share of the best RRI that a uniform pick among the candidates of the highest class
present gets (the ceiling of a perfect classifier that breaks ties at random) and how many
candidates that class holds on average. Reads only the shards' ``rri``, ``base`` and ``group``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def read_labels_only(dataset: Path, split: str) -> list[dict]:
    """The (mesh, stage) groups of ``split`` with only their ``rri`` and ``base`` read."""
    from nbvplan.dataset import load_split, read_manifest

    return load_split(dataset, read_manifest(dataset), split, keys=("base", "rri"))


def top_class_share(groups: list[tuple[np.ndarray, int]], binning) -> dict[int, tuple[float, float]]:
    """Per stage: (mean over the groups with a positive best RRI of the mean RRI of the
    candidates in the group's highest class over the best RRI, mean size of that class)."""
    share: dict[int, list[float]] = {}
    size: dict[int, list[int]] = {}
    for rri, stage in groups:
        if rri.max() <= 0:
            continue
        label = binning.labels(rri, np.full(len(rri), stage))
        top = label == label.max()
        share.setdefault(stage, []).append(float(rri[top].mean() / rri.max()))
        size.setdefault(stage, []).append(int(top.sum()))
    return {s: (float(np.mean(share[s])), float(np.mean(size[s]))) for s in sorted(share)}


def main(argv: list[str] | None = None) -> int:
    from nbvplan.errors import InputError
    from nbvplan.dataset import LabelBinning

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--classes", default="15,30,60", help="Comma-separated numbers of classes.")
    args = ap.parse_args(argv)
    try:
        ks = [int(k) for k in args.classes.split(",")]
    except ValueError:
        print(f"error: --classes {args.classes!r} is not a comma-separated list of integers; give e.g. 15,30,60", file=sys.stderr)
        return 2
    if min(ks) < 2:
        print(f"error: --classes {args.classes!r} holds a number below 2; give at least 2 classes", file=sys.stderr)
        return 2
    try:
        train = read_labels_only(args.dataset, "train")
        val = read_labels_only(args.dataset, "val")
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not train or not val:
        print(f"error: dataset '{args.dataset}' needs meshes in both splits; give a dataset made with --val-every", file=sys.stderr)
        return 2
    decisions = [(g["rri"].astype(np.float64), int(g["base"][0])) for g in val]
    print(f"# label ceiling: {args.dataset}, labels by stage, {len(train)} training and {len(val)} validation groups")
    print("# share of the best RRI of a uniform pick in the top class (its mean size), per stage")
    for k in ks:
        binning = LabelBinning.from_groups(train, k)
        table = top_class_share(decisions, binning)
        cells = "  ".join(f"{s}: {v:.3f} ({n:.1f})" for s, (v, n) in table.items())
        mean = np.mean([v for v, _ in table.values()])
        print(f"K={k:3d}  {cells}  | mean over stages {mean:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
