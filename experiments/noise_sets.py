"""The meshes of the noise-aware training experiment: the recipe's training meshes, and a fresh
noisy test set.

Usage:
    python experiments/noise_sets.py train [--houses 60] [--root ../shared/meshes]
    python experiments/noise_sets.py fresh [--root ../shared/meshes]

``train`` prints the first ``--houses`` procedural training houses of ``nbvplan train all``
(seeds 0, 1, ..., written to ``runs/train/houses`` as ``train all`` does, kept if there) and its
36 real meshes (``sample_meshes(root, 36, offset=0)``): the paths the recipe's dataset names.

``fresh`` prints 12 meshes no earlier experiment looked at with depth noise: the generated
houses with seeds 1006 to 1011 (``runs/val_houses``; the noise set of ``docs/real-captures.md``
has 1000 to 1005; the README's 30 validation meshes hold all of them, at their real size without
noise), and 6 real meshes, 2 per folder, that are in none of the shipped weights' datasets, not
in that noise set (``scripts/validation_set.py``'s 6), not among the 48 real buildings
(``experiments/real_buildings.txt``) and so in no set an experiment has used.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

from validation_set import unseen_real  # noqa: E402

from nbvplan.dataset import mesh_path  # noqa: E402
from nbvplan.houses import generate_house, write_mesh  # noqa: E402
from nbvplan.mesh_files import folder_meshes, sample_meshes  # noqa: E402

HERE = Path(__file__).resolve().parent


def houses(folder: Path, seeds: range) -> list[Path]:
    """The generated houses of ``seeds`` in ``folder`` (written where missing)."""
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i in seeds:
        p = folder / f"house_{i:04d}.obj"
        if not p.exists():
            write_mesh(generate_house(i), p)
        out.append(p)
    return out


def fresh_real(root: Path, weights_json: Path) -> list[Path]:
    """6 real meshes, 2 per sub-folder of ``root``, seen by none of the listed sets (module docstring)."""
    seen = {str(Path(mesh_path(k)).resolve()) for k in json.loads(weights_json.read_text())["data"]["meshes"]}
    earlier = unseen_real(root, 6, seen)
    buildings = {str((root / line.strip()).resolve()) for line in (HERE / "real_buildings.txt").read_text().splitlines() if line.strip()}
    taken = seen | {str(p.resolve()) for p in earlier} | buildings
    out = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        pool = [p for p in folder_meshes(folder) if str(p.resolve()) not in taken]
        if len(pool) < 2:
            raise SystemExit(f"error: only {len(pool)} unseen meshes in {folder}")
        out += [pool[len(pool) // 3], pool[(2 * len(pool)) // 3]]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("which", choices=("train", "fresh"))
    ap.add_argument("--houses", type=int, default=60)
    ap.add_argument("--root", type=Path, default=Path("../shared/meshes"))
    ap.add_argument("--weights", type=Path, default=Path("weights/vin.json"))
    a = ap.parse_args()
    if a.which == "train":
        paths = houses(Path("runs/train/houses"), range(a.houses)) + sample_meshes(a.root, 36, offset=0)
    else:
        paths = houses(Path("runs/val_houses"), range(1006, 1012)) + fresh_real(a.root, a.weights)
    print(" ".join(str(p) for p in paths))


if __name__ == "__main__":
    main()
