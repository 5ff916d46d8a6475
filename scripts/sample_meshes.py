"""Print a deterministic, category-balanced sample of mesh paths from a mesh folder.

Usage: python scripts/sample_meshes.py ../shared/meshes --count 10 [--offset 0]
       python scripts/sample_meshes.py ../shared/meshes --per-folder buildings-flightgear=25,... (or =all)
           [--offset 3] [--exclude weights/vin.json] [--exclude runs/valset.txt]

The picks come from :func:`nbvplan.evaluation.sample_meshes` (round-robin over the sub-folders,
evenly spaced through each sorted file list; ``--offset`` shifts them for a disjoint sample). The
README's evaluation commands use it so anyone can rerun them on the same meshes.

``--per-folder`` names how many meshes to take from each sub-folder instead (the same even
spacing and offset within each; ``FOLDER=all`` takes every mesh of the folder that is not
excluded, in sorted order: a whole category, for a figure no draw of meshes can move), and
``--exclude`` (repeatable) skips meshes already used: the meshes of a weights JSON (its
``data.meshes``) or the paths of a text file (whitespace-separated, as ``validation_set.py``
prints them). A pick that is excluded, or already taken, moves on to the
next file of its folder. Used for the extra real training meshes of the "more real meshes"
trial and the later held-out sets in docs/vin-experiments.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from nbvplan.mesh_files import folder_meshes, sample_meshes, spaced_indices


def excluded(paths: list[Path]) -> set[str]:
    """Resolved mesh paths named by weights JSONs (``data.meshes``) or whitespace-separated lists."""
    seen: set[str] = set()
    for p in paths:
        text = p.read_text()
        if p.suffix == ".json":
            data = json.loads(text)
            data = data.get("data") if isinstance(data, dict) else None
            names = data.get("meshes") if isinstance(data, dict) else None
            if names is None:
                raise SystemExit(f"'{p}' has no data.meshes; --exclude takes a weights JSON or a path list")
        else:
            names = text.split()
        seen |= {str(Path(n).resolve()) for n in names}
    return seen


def per_folder_sample(root: Path, counts: dict[str, int | None], offset: int, seen: set[str]) -> list[Path]:
    """``counts[folder]`` evenly spaced meshes of each named sub-folder of ``root``, shifted by
    ``offset``; an excluded or repeated pick moves on to the folder's next file. A count of
    ``None`` takes every mesh of the folder that is not excluded, in sorted order."""
    out: list[Path] = []
    for name, n in counts.items():
        folder = root / name
        if not folder.is_dir():
            raise SystemExit(f"'{folder}' is not a folder; --per-folder names sub-folders of {root}")
        fs = folder_meshes(folder)
        free = [q for q in fs if str(q.resolve()) not in seen]
        if n is None:
            out += free
            continue
        if n > len(free):
            raise SystemExit(f"'{folder}' has only {len(free)} meshes not excluded; ask for fewer")
        picks: list[Path] = []
        for j in spaced_indices(len(fs), n, offset):
            while str(fs[j].resolve()) in seen or fs[j] in picks:
                j = (j + 1) % len(fs)
            picks.append(fs[j])
        out += picks
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--offset", type=int, default=0)
    ap.add_argument("--per-folder", default=None, help="FOLDER=N,... instead of --count")
    ap.add_argument("--exclude", type=Path, action="append", default=[])
    a = ap.parse_args()
    if a.per_folder is None:
        if a.exclude:
            raise SystemExit("--exclude needs --per-folder")
        picks = sample_meshes(a.root, a.count, a.offset)
    else:
        try:
            counts = {
                k.strip(): None if v.strip() == "all" else int(v)
                for k, v in (kv.split("=") for kv in a.per_folder.split(","))
            }
        except ValueError:
            raise SystemExit(  # noqa: B904 (argparse-style exit with the message alone)
                f"--per-folder '{a.per_folder}': give FOLDER=N,... such as furniture-cc0=25 (or furniture-cc0=all)"
            )
        picks = per_folder_sample(a.root, counts, a.offset, excluded(a.exclude))
    print(" ".join(str(p) for p in picks))
