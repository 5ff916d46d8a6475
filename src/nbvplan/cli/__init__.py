"""The ``nbvplan`` command line: one module per command, each parsing its options into a library
config, calling the library and printing; library errors become one ``error:`` line and exit 2."""

from ..parallel import keep_freed_memory
from .app import app

# isort: off
# Each module registers its command on import; --help lists them in this order.
from . import plan, evaluate, next, capture, generate, train  # noqa: F401
# isort: on

__all__ = ["app", "main"]


def main() -> None:
    keep_freed_memory()
    app()
