"""A dataset whose labels rank each candidate by its remaining error against the best of its decision.

Usage: python experiments/remaining_labels.py DATASET --out DIR [--force]

``nbvplan train fit`` bins the RRI of every candidate over its capture stage into equal-frequency
classes. Where the best candidate of a decision gains nearly everything (RRI 0.99), one at 0.89
sits in the same top class yet leaves 11 times the error. DIR is a copy of DATASET whose ``rri`` of
each candidate is replaced by

    -log((1 - rri) / (1 - max rri of its decision))        (<= 0; 0 for the decision's best)

so that ``train fit DIR`` bins candidates by how many times the best one's remaining error they
leave (a decision is one ``group`` of a shard: one mesh, one capture stage). ``1 - rri`` is
clipped at 1e-6 from below. Every other array of a shard is copied as it is; the manifest is the
source's with ``labels_from`` added. The fit's validation figures then read the new values: its
Spearman is against them, and its share of the best gain is not defined (every decision's best is
0); score the fit by planning. ``nbvplan train fit --labels remaining`` now bins the same values
within the fit (computed there in float64 from the stored RRI, so its bins can differ from a fit
of DIR in the last digits); this script remains for the commands of ``vin-experiments.md``. Exit 2 with one line for a folder that is not a dataset or an
existing ``--out`` without ``--force``.
"""

from __future__ import annotations

import sys
from pathlib import Path

FLOOR = 1e-6
"""The smallest remaining error ``1 - rri`` taken, so that a perfect candidate has a finite label."""


def remaining_values(rri, group):
    """``(N,) float32``: each candidate's ``-log((1 - rri) / (1 - best))`` with ``best`` the largest
    ``rri`` of its ``group`` (``rri`` ``(N,)`` float, ``group`` ``(N,)`` int)."""
    import numpy as np

    rri = np.asarray(rri, dtype=np.float64)
    group = np.asarray(group)
    out = np.empty(len(rri), np.float64)
    for gid in np.unique(group):
        m = group == gid
        left = np.maximum(1.0 - rri[m], FLOOR)
        out[m] = np.log(left.min()) - np.log(left)
    return out.astype(np.float32)


def relabel(source: Path, out: Path) -> dict:
    """Write the relabelled copy of dataset ``source`` to ``out`` (see the module doc); returns its manifest."""
    import numpy as np

    from nbvplan.dataset import read_manifest
    from nbvplan.io import write_json_atomic, write_npz_atomic

    manifest = read_manifest(source)
    (out / "shards").mkdir(parents=True, exist_ok=True)
    done: set[str] = set()
    for entry in manifest["meshes"].values():
        if entry["shard"] in done:
            continue
        done.add(entry["shard"])
        with np.load(source / entry["shard"]) as d:
            arrays = {k: d[k] for k in d.files}
        arrays["rri"] = remaining_values(arrays["rri"], arrays["group"])
        write_npz_atomic(out / entry["shard"], arrays)
    relabelled = dict(manifest, labels_from=f"remaining error against the best of each decision, from {source}")
    write_json_atomic(out / "manifest.json", relabelled)
    return relabelled


def main(argv: list[str] | None = None) -> int:
    from lab import dataset_writer_main

    return dataset_writer_main(argv, __doc__, lambda sources, out: relabel(sources[0], out))


if __name__ == "__main__":
    sys.exit(main())
