"""What a sequence model sees at a point: features computed from the problem.

An observer maps points (m, 2) of a problem to features (m, F), vectorised. It is
saved with the model that was trained on it, so a loaded model sees what it learned
from. ``feature_names`` documents the layout.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import shapely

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

    def features(self, problem: Problem, points: np.ndarray) -> np.ndarray:
        corners = _corners(problem)
        p = np.atleast_2d(np.asarray(points, dtype=float))
        entrance = corners[:2].mean(axis=0)
        w = problem.world
        dist = np.linalg.norm(p - entrance, axis=1) / w.diagonal
        hull = shapely.MultiPoint(corners).convex_hull
        inside = shapely.covers(hull, shapely.points(p)).astype(float)
        xy = (p - w.low) / w.extent
        return np.column_stack([dist, inside, xy])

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
