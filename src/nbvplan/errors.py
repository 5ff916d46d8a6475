"""The one exception family nbvplan raises; the CLI turns it into a one-line message."""

from __future__ import annotations


class NbvplanError(Exception):
    """Base class of every error nbvplan raises on purpose.

    The message is one line that names the bad value, the expected form and the fix.
    ``exit_code`` is what the CLI exits with.
    """

    exit_code = 1


class InputError(NbvplanError):
    """Bad user input: a file, an option value, a mesh that cannot be planned over."""

    exit_code = 2


class MeshError(InputError):
    """A mesh file that is missing, unreadable, empty, non-finite or degenerate."""


class OutputExistsError(InputError):
    """An output that already holds results and was not allowed to be overwritten."""


class PlanningError(NbvplanError):
    """The planner could not go on (for instance no candidate sees the object)."""
