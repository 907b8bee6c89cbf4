"""State spaces: what a state is, how far apart two are, and the way from one to another.

The planner's loop is the same in every space; what differs is asked of the space, as
OMPL splits it (``ompl::base::StateSpace``): sampling bounds, the metric, interpolation
(the straight motion a collision checker tests and a steer moves along), and an exact
nearest-neighbour index under the metric.

- :class:`RealVector` -- points in a box, Euclidean. A point or disc robot in the plane,
  a joint space. Its operations are the very floating-point operations the planner used
  before spaces existed, so its trees are unchanged bit for bit.
- :class:`SE2` -- a body in the plane: ``(x, y, heading)``, the heading in radians,
  wrapped to ``[-pi, pi)``. The metric is OMPL's ``SE2StateSpace``: a weighted sum of the
  position's Euclidean distance (weight 1) and the heading's angular distance along the
  shorter arc (weight :data:`HEADING_WEIGHT`, 0.5), so a full half turn costs as much as
  ``pi / 2`` of travel. A motion moves the position along the straight segment and turns
  the heading along the shorter arc, both at constant rate.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from .exceptions import InvalidInputError

__all__ = ["HEADING_WEIGHT", "RealVector", "SE2", "StateSpace", "steer_point", "steer_points", "wrap_angle"]

#: OMPL's weight of the heading in SE(2)'s distance (``SE2StateSpace``: position 1, SO(2) 0.5).
HEADING_WEIGHT = 0.5
TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """Angles (radians) to ``[-pi, pi)``."""
    return (np.asarray(a, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi


class StateSpace(ABC):
    """The planner's view of a configuration space (see the module docstring)."""

    #: Coordinates per state.
    dim: int
    #: The box ``x_rand`` is drawn from uniformly (``rng.uniform(low, high)``), and inside
    #: which every state lies.
    low: np.ndarray
    high: np.ndarray

    @property
    @abstractmethod
    def extent(self) -> float:
        """The largest distance between two states (OMPL's ``getMaximumExtent``): the
        default steering range and goal region are fractions of it."""

    @abstractmethod
    def distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """Distance between two states (one pair: the planner's per-iteration call)."""

    @abstractmethod
    def distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Distances between rows of ``a`` and ``b`` (broadcast over leading axes)."""

    @abstractmethod
    def steer_point(self, x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
        """``mu``: the state at most ``step_size`` from ``x_near`` on the way to ``x_rand``."""

    @abstractmethod
    def steer_points(self, x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
        """:meth:`steer_point` for (m, d) rows at once (the same numbers)."""

    @abstractmethod
    def interpolate(self, a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
        """States at fractions ``t`` (shape (n,)) of the motion ``a -> b``: (n, d)."""

    def column_distances(self, x: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Distances from one state ``x`` to the states stored column-wise in ``cols`` (d, n): an
        index's scan, where a column per coordinate runs several times faster than rows."""
        return self.distances(x, cols.T)

    def normalise(self, x: np.ndarray) -> np.ndarray:
        """States in their canonical form (angles wrapped); a copy."""
        return np.array(x, dtype=float)

    def index(self):
        """An empty nearest-neighbour index, exact under :meth:`distance`."""
        from .neighbors import LinearIndex

        return LinearIndex(self)


class RealVector(StateSpace):
    """Points in the box ``[low, high]`` with the Euclidean metric (today's planner, exactly)."""

    def __init__(self, low, high) -> None:
        self.low = np.asarray(low, dtype=float).copy()
        self.high = np.asarray(high, dtype=float).copy()
        self.dim = len(self.low)

    @property
    def extent(self) -> float:
        return float(np.linalg.norm(self.high - self.low))

    def distance(self, a: np.ndarray, b: np.ndarray) -> float:
        d = b - a
        return math.sqrt(d @ d)

    def distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = np.asarray(b, dtype=float) - a
        return np.sqrt(np.einsum("...i,...i->...", d, d))

    def steer_point(self, x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
        return steer_point(x_near, x_rand, step_size)

    def steer_points(self, x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
        return steer_points(x_near, x_rand, step_size)

    def interpolate(self, a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)[:, None]
        return a + t * (b - a)

    def index(self):
        from .neighbors import IncrementalKDTree

        return IncrementalKDTree(self.dim)

    def __repr__(self) -> str:
        return f"RealVector(low={self.low.tolist()}, high={self.high.tolist()})"


class SE2(StateSpace):
    """Poses ``(x, y, heading)`` of a body in the plane: the position in the box ``[low, high]``
    (2 coordinates), the heading in ``[-pi, pi)``; OMPL's SE(2) metric (module docstring)."""

    dim = 3

    def __init__(self, low, high, heading_weight: float = HEADING_WEIGHT) -> None:
        low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        if low.shape != (2,) or high.shape != (2,):
            raise InvalidInputError(f"SE2 bounds its position in the plane: low and high need 2 coordinates, "
                                    f"got {low.tolist()} and {high.tolist()}")
        if not (heading_weight > 0 and math.isfinite(heading_weight)):
            raise InvalidInputError(f"heading_weight must be a finite number > 0, got {heading_weight!r}")
        self.low = np.append(low, -math.pi)
        self.high = np.append(high, math.pi)
        self.heading_weight = float(heading_weight)

    @property
    def extent(self) -> float:
        return float(np.linalg.norm(self.high[:2] - self.low[:2])) + self.heading_weight * math.pi

    def distance(self, a: np.ndarray, b: np.ndarray) -> float:
        dx, dy, dh = (b - a).tolist()
        turn = abs(dh)
        if turn > TWO_PI:
            turn %= TWO_PI
        turn = min(turn, TWO_PI - turn)   # the same operations as distances(): the same numbers
        return math.sqrt(dx * dx + dy * dy) + self.heading_weight * turn

    def distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = np.asarray(b, dtype=float) - a
        turn = np.abs(d[..., 2])
        if turn.size and turn.max() > TWO_PI:   # (headings in [-pi, pi) never are: a wrap costs 4x)
            turn %= TWO_PI
        turn = np.minimum(turn, TWO_PI - turn)
        return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + self.heading_weight * turn

    def column_distances(self, x: np.ndarray, cols: np.ndarray) -> np.ndarray:
        px, py, ph = x.tolist()
        dx, dy = cols[0] - px, cols[1] - py
        turn = np.abs(cols[2] - ph)
        if turn.size and turn.max() > TWO_PI:
            turn %= TWO_PI
        turn = np.minimum(turn, TWO_PI - turn)
        return np.sqrt(dx * dx + dy * dy) + self.heading_weight * turn

    def _along(self, a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Rows ``a + t (b - a)`` with the heading turned along the shorter arc (t: (n, 1))."""
        d = b - a
        d[..., 2] = wrap_angle(d[..., 2])
        out = a + t * d
        out[..., 2] = wrap_angle(out[..., 2])
        return out

    def steer_point(self, x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
        dist = self.distance(x_near, x_rand)
        if dist <= step_size:
            return x_rand.copy()
        return self._along(x_near[None], x_rand[None], np.array([[step_size / dist]]))[0]

    def steer_points(self, x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
        dist = self.distances(x_near, x_rand)
        out = x_rand.copy()
        far = dist > step_size
        if far.any():
            out[far] = self._along(x_near[far], x_rand[far], (step_size / dist[far])[:, None])
        return out

    def interpolate(self, a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)[:, None]
        return self._along(np.broadcast_to(a, (len(t), 3)), np.broadcast_to(b, (len(t), 3)), t)

    def normalise(self, x: np.ndarray) -> np.ndarray:
        out = np.array(x, dtype=float)
        out[..., 2] = wrap_angle(out[..., 2])
        return out

    def __repr__(self) -> str:
        return (f"SE2(low={self.low[:2].tolist()}, high={self.high[:2].tolist()}, "
                f"heading_weight={self.heading_weight})")


def steer_point(x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
    """Euclidean ``mu``: the point at most ``step_size`` from ``x_near`` on the way to ``x_rand``.

    The length is summed coordinate by coordinate, in the same floating-point
    operations as :func:`steer_points`, so the two agree bit for bit."""
    diff = x_rand - x_near
    d = diff.tolist()
    d2 = d[0] * d[0]
    for v in d[1:]:
        d2 += v * v
    dist = math.sqrt(d2)
    if dist <= step_size:
        return x_rand.copy()
    return x_near + diff * (step_size / dist)


def steer_points(x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
    """:func:`steer_point` for (m, d) rows at once (the same numbers)."""
    diff = x_rand - x_near
    d2 = diff[:, 0] * diff[:, 0]
    for c in range(1, diff.shape[1]):
        d2 = d2 + diff[:, c] * diff[:, c]
    dist = np.sqrt(d2)
    out = x_rand.copy()
    far = dist > step_size
    out[far] = x_near[far] + diff[far] * (step_size / dist[far])[:, None]
    return out
