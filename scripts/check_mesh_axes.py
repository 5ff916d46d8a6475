"""Which meshes nbvplan would warn about (units, axes): the check behind its unit and axis warnings.

Usage: python scripts/check_mesh_axes.py MESH_OR_DIR... [--count N] [--seed S]

For up to ``--count`` meshes (a seeded sample of the files found), prints the warnings
``nbvplan plan`` would print, what ``--up auto`` would pick, and a count. Run over meshes known
to be Z-up and in metres (``../shared/meshes`` is), it must warn about none.
"""

from __future__ import annotations

import argparse

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from nbvplan.mesh import guess_up, load_mesh, mesh_warnings, picked_up
    from nbvplan.mesh_files import find_meshes_with_categories

    files = [p for p, _ in find_meshes_with_categories(args.paths)]
    rng = np.random.default_rng(args.seed)
    pick = sorted(rng.choice(len(files), size=min(args.count, len(files)), replace=False))
    warned = 0
    for i in pick:
        m = load_mesh(files[i])
        w = mesh_warnings(m)
        warned += bool(w)
        up, cue = guess_up(m.vertices, m.faces)
        print(f"{files[i]}: diagonal {m.diagonal:.2f} m, up {up or 'unclear'} {f'({cue})' if cue else ''}, --up auto reads it as {picked_up(m)}; "
              + ("; ".join(w) if w else "no warning"))
    print(f"{warned} of {len(pick)} meshes warned about")
    return warned


if __name__ == "__main__":
    raise SystemExit(0 if main() == 0 else 1)
