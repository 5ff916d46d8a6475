"""The ``nbvplan`` command line: one module per command, each parsing its options into a library
config, calling the library and printing; library errors become one ``error:`` line and exit 2."""

from ..parallel import keep_freed_memory
from . import capture, evaluate, generate, next, plan, train  # noqa: F401  (each registers its command)
from .app import app

__all__ = ["app", "main"]


def main() -> None:
    keep_freed_memory()
    app()
