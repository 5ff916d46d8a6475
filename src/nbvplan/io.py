"""Atomic writes: outputs appear complete or not at all, and results are never overwritten unasked;
and file digests, to know an input again by its content."""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, OutputExistsError


def json_safe(x: Any) -> Any:
    """JSON-safe copy: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def file_digest(path: str | Path) -> bytes:
    """``(32,) bytes`` SHA-256 of a file's bytes, read in 1 MiB blocks. OSError if it cannot be read."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.digest()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_atomic(path: str | Path, writer) -> None:
    """Call ``writer(tmp_path)`` on a temporary file beside ``path``, then rename it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        writer(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_npz_atomic(path: str | Path, arrays: dict) -> None:
    """Write ``arrays`` (name -> numpy array) to ``path`` as a compressed ``.npz``, atomically
    (:func:`write_atomic`): a reader sees the old file or the whole new one, never a part."""
    write_atomic(path, lambda tmp: np.savez_compressed(tmp, **arrays))


def read_json(path: str | Path, what: str, expected: str):
    """The JSON document at ``path``; a missing or broken file is an :class:`InputError` that names
    ``what`` it was (e.g. ``"pose file"``) and the ``expected`` content."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"{what} '{path}' cannot be read ({exc.strerror}); check the path") from None
    except ValueError as exc:
        raise InputError(f"{what} '{path}' is not valid JSON ({exc}); give {expected}") from None


def write_json_atomic(path: str | Path, obj) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    write_text_atomic(path, json.dumps(obj, indent=2, allow_nan=True) + "\n")


def check_creatable(path: str | Path, flag: str = "--out") -> None:
    """Refuse an output folder that cannot be made or written: inside a file, or under a folder
    this process cannot write (tried by making and removing an empty folder there)."""
    path = Path(path)
    probe = path if path.is_dir() else next((p for p in path.absolute().parents if p.exists()), Path("/"))
    if not probe.is_dir():
        raise InputError(f"{flag} '{path}' lies inside the file '{probe}'; give a folder path")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".nbvplan-probe-", dir=probe))
    except OSError as exc:
        raise InputError(f"{flag} '{path}' cannot be written ({exc.strerror or exc} in '{probe}'); give a folder you can write") from None


def check_output_dir(path: str | Path, names: tuple[str, ...], force: bool, flag: str = "--out") -> None:
    """Refuse an output folder that already holds any of ``names`` (unless ``force``), is a file,
    or cannot be made or written."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputExistsError(f"output '{path}' is a file, not a folder; give another {flag}")
    check_creatable(path, flag)
    if not force and path.is_dir():
        existing = [n for n in names if (path / n).exists()]
        if existing:
            raise OutputExistsError(
                f"output folder '{path}' already holds results ({', '.join(existing)}); "
                "pass --force to overwrite them or give another --out"
            )


@contextmanager
def output_dir(path: str | Path, names: tuple[str, ...], force: bool) -> Iterator[Path]:
    """Yield a temporary folder to write results into; on success move them to ``path``.

    A new ``path`` appears whole with one rename. Into an existing folder (allowed by ``force``
    or holding none of ``names``) each file is moved with its own atomic rename, and files of
    other names there are left alone. On an error or Ctrl-C nothing reaches ``path``.
    """
    path = Path(path)
    check_output_dir(path, names, force)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    os.chmod(tmp, 0o777 & ~_umask())
    try:
        yield tmp
        check_output_dir(path, names, force)
        if not path.exists():
            os.rename(tmp, path)
            return
        for item in tmp.iterdir():
            dest = path / item.name
            if dest.is_dir() and not item.is_dir():
                shutil.rmtree(dest)
            if item.is_dir():
                if dest.exists():
                    shutil.rmtree(dest)
                os.rename(item, dest)
            else:
                os.replace(item, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
