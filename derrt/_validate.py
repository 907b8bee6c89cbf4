"""Small input checks shared by the public constructors, so messages read the same."""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np

from .exceptions import InvalidInputError, InvalidTypeError


def point(name: str, value: object, dim: int) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``dim``."""
    raw = np.asarray(value) if not isinstance(value, (str, bytes)) else np.asarray([value])
    if raw.dtype.kind not in "iuf":
        raise InvalidTypeError(f"{name} must be a sequence of {dim} numbers, got {value!r}")
    arr = raw.astype(float)
    if arr.shape != (dim,):
        raise InvalidInputError(
            f"{name} must have shape ({dim},), got shape {arr.shape} from {value!r}"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    return arr


def real(name: str, value: object, *, minimum: float | None = None,
         strict: bool = False, allow_none: bool = False) -> float | None:
    """Return ``value`` as a finite float, optionally bounded below."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, Real):
        raise InvalidTypeError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        op = ">" if strict else ">="
        raise InvalidInputError(f"{name} must be {op} {minimum}, got {value!r}")
    return v


def integer(name: str, value: object, *, minimum: int | None = None,
            allow_none: bool = False) -> int | None:
    """Return ``value`` as an int, optionally bounded below."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise InvalidTypeError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise InvalidInputError(f"{name} must be >= {minimum}, got {value!r}")
    return v


def probability(name: str, value: object) -> float:
    """Return ``value`` as a float in [0, 1]."""
    v = real(name, value, minimum=0.0)
    if v > 1.0:
        raise InvalidInputError(f"{name} must be in [0, 1], got {value!r}")
    return v


def flag(name: str, value: object) -> bool:
    """Return ``value`` if it is True or False: anything else (1, "yes", None) is a type error,
    so a flag never means what truthiness would guess."""
    if not isinstance(value, bool):
        raise InvalidTypeError(f"{name} must be True or False, got {value!r}")
    return value
