"""The typer application, the one rich console and the error handling every command shares."""

import functools
import re
import sys
from typing import Annotated

import typer
from rich.console import Console
from typer.core import TyperGroup
from typer.exceptions import TyperException

from .. import __version__
from ..errors import NbvplanError


class OneLineErrors(TyperGroup):
    """The root command group: a bad option value or a misspelt option is one ``error:`` line and exit 2,
    like the library's own errors, instead of click's usage block."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except TyperException as exc:  # click's usage errors, as typer vendors click
            console().print(f"[bold red]error:[/] {usage_message(exc, args if args is not None else sys.argv[1:])}", markup=True, soft_wrap=True)
            code = getattr(exc, "exit_code", 2)
        except typer.Abort:
            code = 130
        if not standalone_mode:
            return code
        sys.exit(code if isinstance(code, int) else 0)


def _given(args: list[str], opts: list[str]) -> str | None:
    """The value given on the command line for an option called any of ``opts``."""
    for i, a in enumerate(args):
        for o in opts:
            if a == o and i + 1 < len(args):
                return args[i + 1]
            if a.startswith(o + "="):
                return a[len(o) + 1 :]
    return None


def usage_message(exc: TyperException, args: list[str] | None = None) -> str:
    """One line for a parser error: the choices of a bad choice, a value that is not a number, else
    the parser's message and where to look."""
    message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    param, ctx = getattr(exc, "param", None), getattr(exc, "ctx", None)
    flag = param.opts[0] if param is not None and getattr(param, "opts", None) else None
    command = ctx.command_path.partition(" ")[2] if ctx is not None else ""
    see = f"(see 'nbvplan {command + ' ' if command else ''}--help')"
    found = re.search(r"'([^']*)' is not one of (.*)\.$", message)
    if found and flag:
        choices = ", ".join(re.findall(r"'([^']*)'", found.group(2)))
        return f"unknown {flag} '{found.group(1)}'; choose one of: {choices}"
    kind = re.search(r"valid (integer|number|float)|is not a valid (integer|float)", message)
    if kind and flag:
        value = _given(list(args or []), list(param.opts))
        noun = "an integer" if "integer" in kind.group(0) else "a number"
        return f"{flag}: {value!r} is not {noun} {see}" if value is not None else f"{flag}: the value is not {noun} {see}"
    message = re.sub(r"^Value error, ", "", message)
    if flag and not message.startswith(("Invalid value", "No such option", "Missing")):
        message = f"invalid value for {flag}: {message}"
    return f"{message} {see}"


app = typer.Typer(
    cls=OneLineErrors,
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
        # In a log (stderr not a terminal) every message stays on one line, however long.
        _console = Console(stderr=True, highlight=False, soft_wrap=not sys.stderr.isatty())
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
