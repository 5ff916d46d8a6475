"""Finding mesh files: folders searched for meshes, their categories, deterministic samples."""

from __future__ import annotations

from pathlib import Path

from .errors import InputError, MeshError
from .io import read_json
from .mesh import MESH_SUFFIXES


def sample_meshes(root: Path, count: int, offset: int = 0) -> list[Path]:
    """A deterministic, category-balanced sample of ``count`` meshes from the sub-folders of ``root``.

    Meshes are taken round-robin over the sub-folders, evenly spaced through each one's sorted
    file list; ``offset`` shifts the picks (a different offset below the spacing gives a disjoint
    sample).
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"mesh folder '{root}' does not exist; give a folder of mesh sub-folders")
    folders = sorted(p for p in root.iterdir() if p.is_dir())
    if not folders:
        raise InputError(f"'{root}' has no sub-folders of meshes")
    per = [count // len(folders) + (1 if i < count % len(folders) else 0) for i in range(len(folders))]
    out: list[Path] = []
    for f, n in zip(folders, per):
        fs = folder_meshes(f)
        if n == 0 or not fs:
            continue
        out.extend(fs[j] for j in spaced_indices(len(fs), n, offset))
    return out


def folder_meshes(folder: Path) -> list[Path]:
    """The mesh files directly in ``folder`` (by suffix), sorted by path."""
    return sorted(q for q in Path(folder).iterdir() if q.suffix.lower() in MESH_SUFFIXES)


def spaced_indices(length: int, n: int, offset: int = 0) -> list[int]:
    """``n`` indices evenly spaced through ``range(length)``, shifted by ``offset`` (modulo
    ``length``): the picks of :func:`sample_meshes` within one folder."""
    if n <= 0:
        return []
    step = length / n
    return [(int(i * step) + offset) % length for i in range(n)]


def read_categories(path: str | Path) -> dict[Path, str]:
    """Categories from a manifest: a JSON list of ``{"file": ..., "category": ...}`` entries (as
    ``../shared/meshes/manifest.json``) or an object ``{file: category}``; files are relative to
    the manifest's folder. Returns resolved path -> category."""
    path = Path(path)
    doc = read_json(path, "categories manifest", 'a list of {"file": ..., "category": ...}')
    pairs = doc.items() if isinstance(doc, dict) else ((e.get("file"), e.get("category")) for e in doc if isinstance(e, dict)) if isinstance(doc, list) else None
    if pairs is None:
        raise InputError(f"categories manifest '{path}' is neither a list nor an object; give a list of {{\"file\": ..., \"category\": ...}}")
    out = {(path.parent / str(f)).resolve(): str(c) for f, c in pairs if f and c}
    if not out:
        raise InputError(f"categories manifest '{path}' names no file with a category; give entries with \"file\" and \"category\"")
    return out


def find_meshes_with_categories(paths: list[str | Path], categories: str | Path | None = None) -> list[tuple[Path, str]]:
    """Mesh files under ``paths`` with a category: from the ``categories`` manifest when it names
    the file, else the sub-folder under a given folder, else the parent folder's name."""
    found: list[tuple[Path, str]] = []
    for p in map(Path, paths):
        if p.is_dir():
            for q in sorted(p.rglob("*")):
                if q.is_file() and q.suffix.lower() in MESH_SUFFIXES:
                    rel = q.relative_to(p)
                    found.append((q, rel.parts[0] if len(rel.parts) > 1 else (p.resolve().name or "meshes")))
        elif p.is_file():
            found.append((p, p.resolve().parent.name))
        else:
            raise MeshError(f"'{p}' does not exist; give mesh files or folders that hold them")
    if not found:
        raise MeshError(f"no mesh files ({', '.join(MESH_SUFFIXES)}) found in {', '.join(map(str, paths))}")
    if categories is not None:
        table = read_categories(categories)
        found = [(p, table.get(p.resolve(), c)) for p, c in found]
    return found
