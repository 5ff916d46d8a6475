"""``nbvplan generate houses`` and ``rooms``: procedural houses to plan over or train on, interiors to plan inside."""

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import InputError
from ..houses import COMPOUNDS, generate_compound, generate_house, write_mesh
from ..io import output_dir
from ..mesh import check_mesh_path, load_mesh
from ..rooms import KINDS, generate_room
from .app import console, generate_app, handle_errors

MeshFormat = Enum("MeshFormat", {n: n for n in ("obj", "ply", "stl", "off", "glb")}, type=str)


HouseKind = Enum("HouseKind", {n: n for n in ("house", "compound", *COMPOUNDS)}, type=str)


@generate_app.command("houses")
@handle_errors
def generate_houses(
    count: Annotated[int, typer.Option("--count", help="How many houses.")] = 10,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("houses"),
    seed: Annotated[int, typer.Option("--seed", help="Seed of the first house; house i uses seed + i.")] = 0,
    kind: Annotated[HouseKind, typer.Option("--kind", help="house (one house in its garden), compound (several buildings around a yard, the layout drawn per seed) or one layout: farmstead, courtyard, cluster.")] = HouseKind.house,
    fmt: Annotated[MeshFormat, typer.Option("--format", help="File format.")] = MeshFormat.obj,
    force: Annotated[bool, typer.Option("--force", help="Overwrite houses already in --out.")] = False,
) -> None:
    """Write COUNT procedural houses (with fences, walls and trees around them) or farm compounds to OUT."""
    if count < 1:
        raise InputError(f"--count {count} is not positive; give at least 1")
    prefix = "house" if kind.value == "house" else "compound"
    names = tuple(f"{prefix}_{seed + i:04d}.{fmt.value}" for i in range(count))
    with output_dir(out, names, force) as tmp:
        for i, name in enumerate(names):
            if kind.value == "house":
                mesh = generate_house(seed + i)
            else:
                mesh = generate_compound(seed + i, None if kind.value == "compound" else kind.value)
            write_mesh(mesh, tmp / name)
    console().print(f"{count} {'houses' if prefix == 'house' else 'compounds'} -> {out}")


RoomKind = Enum("RoomKind", {n: n for n in ("mixed", *KINDS)}, type=str)


@generate_app.command("rooms")
@handle_errors
def generate_rooms(
    count: Annotated[int, typer.Option("--count", help="How many interiors.")] = 10,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("rooms"),
    seed: Annotated[int, typer.Option("--seed", help="Seed of the first interior; interior i uses seed + i.")] = 0,
    kind: Annotated[RoomKind, typer.Option("--kind", help="room (one rectangle), flat (two wings joined by a door) or mixed (drawn per seed).")] = RoomKind.mixed,
    furniture: Annotated[Optional[list[Path]], typer.Option("--furniture", help="A mesh file to place in every interior, among the primitive furniture (repeat for several).")] = None,
    fmt: Annotated[MeshFormat, typer.Option("--format", help="File format.")] = MeshFormat.obj,
    force: Annotated[bool, typer.Option("--force", help="Overwrite interiors already in --out.")] = False,
) -> None:
    """Write COUNT furnished interiors (rooms and L-shaped flats; plan inside them with --scene interior) to OUT."""
    if count < 1:
        raise InputError(f"--count {count} is not positive; give at least 1")
    for f in furniture or ():
        check_mesh_path(f)
    names = tuple(f"room_{seed + i:04d}.{fmt.value}" for i in range(count))
    with output_dir(out, names, force) as tmp:
        pieces = tuple(load_mesh(f) for f in furniture or ())
        for i, name in enumerate(names):
            write_mesh(generate_room(seed + i, None if kind.value == "mixed" else kind.value, pieces), tmp / name)
    console().print(f"{count} interiors -> {out}")
