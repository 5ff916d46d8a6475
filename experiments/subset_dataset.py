"""A dataset made of some meshes of another, for a learning curve of VIN's fit or an in-sample fit.

Usage: python experiments/subset_dataset.py DATASET --out DIR (--keep-every 2 | --train-on-val) [--stages 3,4,5] [--force]

``--keep-every n``: within each category (the manifest's), the training meshes in sorted order are
kept at positions 0, n, 2n, ...; every validation mesh is kept, so the fit's held-out figures are
on the same meshes as the full dataset's. ``--train-on-val``: only the validation meshes, each
twice: as itself in the validation split and, under the key ``KEY (train)``, in the training split,
reading the same shard; a fit of DIR then learns the very decisions its validation figures score
(an in-sample fit: what the network can fit at all, not what it generalises to). DIR gets a
``manifest.json`` (the source's settings and format, the kept meshes' entries) and ``shards``, a
symbolic link to the source's shard folder, so ``nbvplan train fit DIR`` reads the kept shards
without copying them. ``--stages 3,4,5`` also keeps only the decisions taken with that many views
captured (the groups whose ``base`` is one of them): ``shards`` is then a real folder of shards cut
to those groups, every other array of a kept row copied as it is, and each entry's ``samples`` is
its kept row count (a fit of it spends every step on those decisions). Exit 2 with one line for a folder that is not a dataset, a bad
``--keep-every`` or ``--stages``, neither or both of the two modes, or an existing ``--out``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def subset_meshes(meshes: dict[str, dict], keep_every: int) -> dict[str, dict]:
    """The entries of ``meshes`` (a manifest's ``meshes``: ``{key: {"category", "split", ...}}``)
    that a subset keeps: every validation mesh, and per category every ``keep_every``-th training
    mesh in sorted key order, starting with the first."""
    if keep_every < 1:
        raise ValueError("keep_every must be >= 1")
    kept: dict[str, dict] = {}
    position: dict[str, int] = {}
    for key in sorted(meshes):
        entry = meshes[key]
        if entry["split"] != "train":
            kept[key] = entry
            continue
        i = position.get(entry["category"], 0)
        position[entry["category"]] = i + 1
        if i % keep_every == 0:
            kept[key] = entry
    return kept


def validation_twice(meshes: dict[str, dict]) -> dict[str, dict]:
    """The validation entries of ``meshes``, each also under ``"KEY (train)"`` with split ``train``
    (the same shard, category and counts): a training split equal to the validation split."""
    kept: dict[str, dict] = {}
    for key in sorted(meshes):
        entry = meshes[key]
        if entry["split"] == "val":
            kept[key] = entry
            kept[f"{key} (train)"] = dict(entry, split="train")
    return kept


def _rows_at(shard: Path, stages: set[int]):
    """(N,) bool: the rows of ``shard`` whose ``base`` (views captured) is in ``stages``."""
    import numpy as np

    with np.load(shard) as d:
        return np.isin(d["base"].astype(np.int64), sorted(stages))


def cut_shard(src: Path, dst: Path, stages: set[int]) -> int:
    """Write the rows of shard ``src`` whose ``base`` (views captured) is in ``stages`` to ``dst``
    (atomically; every array of the shard cut alike); returns the number of rows kept."""
    import numpy as np

    from nbvplan.io import write_npz_atomic

    with np.load(src) as d:
        arrays = {k: d[k] for k in d.files}
    keep = _rows_at(src, stages)
    write_npz_atomic(dst, {k: v[keep] for k, v in arrays.items()})
    return int(keep.sum())


def write_subset(source: Path, out: Path, keep_every: int | None, stages: set[int] | None = None) -> dict:
    """Write the subset of ``source`` to ``out`` (see the module doc; ``keep_every`` None: the
    validation meshes twice, :func:`validation_twice`; ``stages``: only those decisions, in shards
    of their own); returns its manifest.

    Raises :class:`nbvplan.errors.InputError` where ``source`` is not a dataset, ``out/shards`` is a
    real folder while linking or a link while cutting, or no row is at ``stages``."""
    from nbvplan.errors import InputError
    from nbvplan.io import write_json_atomic
    from nbvplan.dataset import read_manifest

    manifest = read_manifest(source)
    link = out / "shards"
    if stages is None and link.exists() and not link.is_symlink():
        raise InputError(f"'{link}' is a real folder, not a link; give another --out")
    if stages is not None and link.is_symlink():
        raise InputError(f"'{link}' is a link to another dataset's shards; give another --out")
    sub = dict(manifest)
    if keep_every is None:
        sub["meshes"] = validation_twice(manifest["meshes"])
        if not sub["meshes"]:
            raise InputError(f"dataset '{source}' has no validation meshes to fit in sample; make it with --val-every")
    else:
        sub["meshes"] = subset_meshes(manifest["meshes"], keep_every)
    if stages is not None and not any(_rows_at(source / e["shard"], stages).any() for e in sub["meshes"].values()):
        raise InputError(f"dataset '{source}' has no decisions at stages {sorted(stages)}; its stages are the views captured, 2 to 10 by default")
    out.mkdir(parents=True, exist_ok=True)
    if stages is None:
        if link.is_symlink():
            link.unlink()
        os.symlink((source / "shards").resolve(), link, target_is_directory=True)
    else:
        link.mkdir(exist_ok=True)
        rows: dict[str, int] = {}
        for key, entry in sub["meshes"].items():
            if entry["shard"] not in rows:
                rows[entry["shard"]] = cut_shard(source / entry["shard"], out / entry["shard"], stages)
        sub["meshes"] = {k: dict(e, samples=rows[e["shard"]]) for k, e in sub["meshes"].items() if rows[e["shard"]]}
        sub["stages_kept"] = sorted(stages)
    write_json_atomic(out / "manifest.json", sub)
    return sub


def main(argv: list[str] | None = None) -> int:
    from nbvplan.errors import InputError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--keep-every", type=int, help="keep every n-th training mesh of each category")
    ap.add_argument("--train-on-val", action="store_true", help="only the validation meshes, in both splits")
    ap.add_argument("--stages", help="keep only the decisions at these views captured, e.g. 3,4,5")
    ap.add_argument("--force", action="store_true", help="replace an existing --out")
    args = ap.parse_args(argv)
    stages = None
    if args.stages is not None:
        try:
            stages = {int(x) for x in args.stages.split(",")}
        except ValueError:
            stages = set()
        if not stages or min(stages) < 1:
            print(f"error: --stages takes views captured as integers >= 1, e.g. 3,4,5; got '{args.stages}'", file=sys.stderr)
            return 2
    if (args.keep_every is None) == (not args.train_on_val):
        print("error: give exactly one of --keep-every N and --train-on-val", file=sys.stderr)
        return 2
    if args.keep_every is not None and args.keep_every < 1:
        print(f"error: --keep-every must be at least 1, got {args.keep_every}", file=sys.stderr)
        return 2
    if (args.out / "manifest.json").exists() and not args.force:
        print(f"error: '{args.out}' already holds a dataset; pass --force to replace it or give another --out", file=sys.stderr)
        return 2
    try:
        sub = write_subset(args.dataset, args.out, args.keep_every, stages)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from lab import print_dataset_counts

    print_dataset_counts(sub, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
