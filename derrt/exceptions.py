"""Exceptions raised by derrt.

A failed plan is never an exception: it is a :class:`derrt.Status` on the result.
Exceptions are for input the library cannot make sense of::

    DerrtError                 base class of everything derrt raises on purpose
    ├── InvalidInputError      a value is out of range or malformed (also a ValueError)
    ├── InvalidTypeError       an argument has the wrong type (also a TypeError)
    ├── NotFittedError         a model was used before ``fit`` or ``load`` (also a ValueError)
    └── EmptyIndexError        a nearest-neighbour query on an index with no points (also an IndexError)

Catch ``DerrtError`` to handle all of them, or the builtin ``ValueError`` /
``TypeError`` / ``IndexError`` if you do not want to import derrt's names.
"""

from __future__ import annotations

__all__ = ["DerrtError", "EmptyIndexError", "InvalidInputError", "InvalidTypeError", "NotFittedError"]


class DerrtError(Exception):
    """Base class of all errors derrt raises deliberately."""


class InvalidInputError(DerrtError, ValueError):
    """An argument has the right type but a value derrt cannot plan with."""


class InvalidTypeError(DerrtError, TypeError):
    """An argument has a type derrt does not accept."""


class NotFittedError(DerrtError, ValueError):
    """A model was used before ``fit`` (or ``load``)."""


class EmptyIndexError(DerrtError, IndexError):
    """A nearest-neighbour index was asked for the nearest point before it held any
    (an ``IndexError`` too, as asking an empty sequence for an item is)."""
