"""The typer application, the one rich console and the error handling every command shares."""

import functools
from typing import Annotated

import typer
from rich.console import Console

from .. import __version__
from ..errors import NbvplanError

app = typer.Typer(
    name="nbvplan",
    help="Next-best-view planning for 3D reconstruction (VIN-NBV and its baselines).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
generate_app = typer.Typer(help="Generate meshes (procedural houses).", no_args_is_help=True)
app.add_typer(generate_app, name="generate")
train_app = typer.Typer(help="Train VIN: oracle data, fitting, or the whole recipe.", no_args_is_help=True)
app.add_typer(train_app, name="train")

_console: Console | None = None


def console() -> Console:
    """The one rich console; human output goes to stderr so stdout stays clean for --json."""
    global _console
    if _console is None:
        _console = Console(stderr=True, highlight=False)
    return _console


def handle_errors(fn):
    """Turn the library's errors into one red line and the error's exit code (2 for bad input)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except NbvplanError as exc:
            console().print(f"[bold red]error:[/] {exc}", markup=True, soft_wrap=True)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            console().print("[red]interrupted; nothing half-written was left (evaluate and train data resume on a rerun)[/]", markup=True)
            raise typer.Exit(130) from None

    return wrapper


def _version(value: bool) -> None:
    if value:
        typer.echo(f"nbvplan {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")] = False,
) -> None:
    """Next-best-view planning for 3D reconstruction."""
