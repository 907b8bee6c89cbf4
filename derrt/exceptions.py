"""Exceptions raised by derrt.

A failed plan is never an exception: it is a :class:`derrt.Status` on the result.
Exceptions are for input the library cannot make sense of::

    DerrtError                 base class of everything derrt raises on purpose
    ├── InvalidInputError      a value is out of range or malformed (also a ValueError)
    ├── InvalidTypeError       an argument has the wrong type (also a TypeError)
    └── NotFittedError         a model was used before ``fit`` or ``load`` (also a ValueError)

Catch ``DerrtError`` to handle all of them, or the builtin ``ValueError`` /
``TypeError`` if you do not want to import derrt's names.
"""

from __future__ import annotations


class DerrtError(Exception):
    """Base class of all errors derrt raises deliberately."""


class InvalidInputError(DerrtError, ValueError):
    """An argument has the right type but a value derrt cannot plan with."""


class InvalidTypeError(DerrtError, TypeError):
    """An argument has a type derrt does not accept."""


class NotFittedError(DerrtError, ValueError):
    """A model was used before ``fit`` (or ``load``)."""
