"""One dataset made of several, for a fit on the meshes of all of them.

Usage: python experiments/merge_datasets.py DATASET [DATASET ...] --out DIR [--force]

``nbvplan train fit A B`` now fits several dataset folders as one, bit for bit as a fit of their
merged folder; this script remains for the commands of ``vin-experiments.md``. It writes DIR with a ``manifest.json`` holding
every mesh entry of the sources (each keeps its category, split and counts) and a ``shards`` folder
of symbolic links, one per source shard, so nothing is copied. The sources must have been made
with the same settings (the data step's and the scene's: same features, stages, shares and
labels' metric), or their decisions would not be one training distribution; a mesh in two sources
or two shards of one name are refused. Exit 2 with one ``error:`` line for a folder that is not a
dataset, settings that differ, a mesh or shard in two sources, or an existing DIR without
``--force``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


def merge(sources: list[Path], out: Path) -> dict:
    """Write the merged dataset of ``sources`` to ``out`` (see the module doc); returns its
    manifest. Raises :class:`nbvplan.errors.InputError` for the refusals listed there."""
    from nbvplan.dataset import read_manifest
    from nbvplan.errors import InputError
    from nbvplan.io import write_json_atomic

    manifests = [read_manifest(s) for s in sources]
    first = manifests[0]
    for source, manifest in zip(sources[1:], manifests[1:]):
        if manifest["settings"] != first["settings"]:
            raise InputError(f"dataset '{source}' was made with other settings than '{sources[0]}'; roll it out again with the same 'nbvplan train data' options")
    meshes: dict[str, dict] = {}
    links: dict[str, Path] = {}
    for source, manifest in zip(sources, manifests):
        for key, entry in manifest["meshes"].items():
            if key in meshes:
                raise InputError(f"mesh '{key}' is in two of the datasets; merge datasets of different meshes")
            name = Path(entry["shard"]).name
            if name in links:
                raise InputError(f"shard name '{name}' is in two of the datasets; merge datasets of different meshes")
            meshes[key] = dict(entry, shard=f"shards/{name}")
            links[name] = (source / entry["shard"]).resolve()
    shards = out / "shards"
    shards.mkdir(parents=True, exist_ok=True)
    for name, target in links.items():
        link = shards / name
        if link.is_symlink() or link.exists():
            link.unlink()
        os.symlink(target, link)
    merged = dict(first, meshes=meshes, merged_from=[str(s) for s in sources])
    write_json_atomic(out / "manifest.json", merged)
    return merged


def main(argv: list[str] | None = None) -> int:
    from lab import dataset_writer_main

    return dataset_writer_main(argv, __doc__, merge, several=True)


if __name__ == "__main__":
    sys.exit(main())
