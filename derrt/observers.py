"""What a sequence model sees at a point: features computed from the problem.

An observer maps points (m, 2) of a problem to features (m, F), vectorised. It is
saved with the model that was trained on it, so a loaded model sees what it learned
from. ``feature_names`` documents the layout.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .exceptions import InvalidInputError
from .problem import Problem


class Observer(Protocol):
    name: str
    feature_names: tuple[str, ...]

    def features(self, problem: Problem, points: np.ndarray) -> np.ndarray:
        """(m, 2) points -> (m, len(feature_names)) floats."""

    def config(self) -> dict:
        """JSON-ready constructor arguments (saved with a model)."""


class Landmarks:
    """The narrow passage's features, as in the paper.

    For a point p, with the passage's corners as the problem's landmarks (entrance
    lower, entrance upper, exit lower, exit upper):

    - ``entrance_distance``: |p - entrance midpoint| / the map's diagonal;
    - ``inside``: 1 if p lies in the passage (the corners' convex hull), else 0;
    - ``x``, ``y``: p's coordinates scaled to [0, 1] over the map's bounds.

    Nothing depends on the passage being horizontal or on the map's size, so the
    features mean the same on any narrow passage given its corners.
    """

    name = "landmarks"
    feature_names = ("entrance_distance", "inside", "x", "y")

    def __init__(self) -> None:
        self._problem: Problem | None = None   # the last problem seen, and what it implies

    def _prepare(self, problem: Problem) -> None:
        corners = _corners(problem)
        w = problem.world
        ring = corners[[0, 2, 3, 1]]               # entrance lower -> exit lower -> exit upper -> ...
        self._entrance = corners[:2].mean(axis=0)
        self._diagonal = w.diagonal
        ab = np.roll(ring, -1, axis=0) - ring
        # edge j's side test ab_j x (p - a_j) as one product: p @ normals + offsets
        self._normals = np.stack([-ab[:, 1], ab[:, 0]])                  # (2, 4)
        self._offsets = ab[:, 1] * ring[:, 0] - ab[:, 0] * ring[:, 1]     # (4,)
        self._low, self._extent = w.low, w.extent
        self._problem = problem

    def features(self, problem: Problem, points: np.ndarray) -> np.ndarray:
        if problem is not self._problem:
            self._prepare(problem)
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.empty((len(p), 4))
        d = p - self._entrance
        out[:, 0] = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) / self._diagonal
        side = p @ self._normals + self._offsets                          # (m, 4)
        out[:, 1] = (side.min(axis=1) >= 0) | (side.max(axis=1) <= 0)
        out[:, 2:] = (p - self._low) / self._extent
        return out

    def config(self) -> dict:
        return {}


def _corners(problem: Problem) -> np.ndarray:
    lm = problem.landmarks
    if lm is None or lm.shape != (4, 2):
        raise InvalidInputError(
            "the Landmarks observer needs the passage's four corners as problem landmarks "
            f"(entrance lower, entrance upper, exit lower, exit upper); got {None if lm is None else lm.shape}")
    return lm


OBSERVERS = {"landmarks": Landmarks}


def observer_from_config(name: str, config: dict) -> Observer:
    """Rebuild a saved observer."""
    try:
        cls = OBSERVERS[name]
    except KeyError:
        raise InvalidInputError(f"unknown observer {name!r}; valid observers are {sorted(OBSERVERS)!r}") from None
    return cls(**config)
