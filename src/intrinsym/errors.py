"""Exceptions raised at the public boundary.

Every problem with what the user gave (a file, an option, a parameter) is an
:class:`InputError`. The command line turns it into one line on stderr and
exit status 2; anything else that escapes is an internal error (status 1).
"""

from __future__ import annotations

__all__ = ["IntrinsymError", "InputError"]


class IntrinsymError(Exception):
    """Base class of the package's own exceptions."""


class InputError(IntrinsymError, ValueError):
    """The input or a parameter is not what the package accepts.

    The message says what was expected and what came, on one line, e.g.
    ``faces index vertex 99 but the mesh has 3 vertices``.
    """
