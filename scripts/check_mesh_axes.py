"""Which meshes nbvplan would warn about (units, axes): the check behind its unit and axis warnings.

Usage: python scripts/check_mesh_axes.py MESH_OR_DIR... [--count N] [--seed S] [--turn y|-y]

For up to ``--count`` meshes (a seeded sample of the files found), prints the warnings
``nbvplan plan`` would print, what ``--up auto`` would pick, and a count. Run over meshes known
to be Z-up and in metres (``../shared/meshes`` is), it should warn about none. With ``--turn y``
(or ``-y``) each mesh is first turned so that its up is +Y (-Y), as a Y-up file would hold it,
and the count is of the meshes ``--up auto`` stands upright again.
"""

from __future__ import annotations

import argparse

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--turn", choices=("y", "-y"))
    args = ap.parse_args(argv)

    from nbvplan.mesh import Mesh, guess_up, load_mesh, mesh_warnings, picked_up
    from nbvplan.mesh_files import find_meshes_with_categories

    files = [p for p, _ in find_meshes_with_categories(args.paths)]
    rng = np.random.default_rng(args.seed)
    pick = sorted(rng.choice(len(files), size=min(args.count, len(files)), replace=False))
    warned = upright = 0
    for i in pick:
        m = load_mesh(files[i])
        if args.turn is not None:  # the inverse of reading with --up y (or -y)
            v = m.vertices
            turned = np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1) if args.turn == "y" else np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
            m = Mesh(turned, m.faces, m.name)
            upright += picked_up(m) == args.turn
        w = mesh_warnings(m)
        warned += bool(w)
        up, cue = guess_up(m.vertices, m.faces)
        print(f"{files[i]}: diagonal {m.diagonal:.2f} m, up {up or 'unclear'} {f'({cue})' if cue else ''}, --up auto reads it as {picked_up(m)}; "
              + ("; ".join(w) if w else "no warning"))
    print(f"{warned} of {len(pick)} meshes warned about")
    if args.turn is not None:
        print(f"--up auto stands {upright} of {len(pick)} turned meshes upright")
    return warned if args.turn is None else 0


if __name__ == "__main__":
    raise SystemExit(0 if main() == 0 else 1)
