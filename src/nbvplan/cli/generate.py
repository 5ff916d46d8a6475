"""``nbvplan generate houses``: procedural houses to plan over or train on."""

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from ..errors import InputError
from ..houses import generate_house, write_mesh
from ..io import output_dir
from .app import console, generate_app, handle_errors

MeshFormat = Enum("MeshFormat", {n: n for n in ("obj", "ply", "stl", "off", "glb")}, type=str)


@generate_app.command("houses")
@handle_errors
def generate_houses(
    count: Annotated[int, typer.Option("--count", help="How many houses.")] = 10,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("houses"),
    seed: Annotated[int, typer.Option("--seed", help="Seed of the first house; house i uses seed + i.")] = 0,
    fmt: Annotated[MeshFormat, typer.Option("--format", help="File format.")] = MeshFormat.obj,
    force: Annotated[bool, typer.Option("--force", help="Overwrite houses already in --out.")] = False,
) -> None:
    """Write COUNT procedural houses (with fences, walls and trees around them) to OUT."""
    if count < 1:
        raise InputError(f"--count {count} is not positive; give at least 1")
    names = tuple(f"house_{seed + i:04d}.{fmt.value}" for i in range(count))
    with output_dir(out, names, force) as tmp:
        for i, name in enumerate(names):
            write_mesh(generate_house(seed + i), tmp / name)
    console().print(f"{count} houses -> {out}")
