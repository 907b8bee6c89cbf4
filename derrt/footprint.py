"""A robot's body: a polygon in the robot's own frame (ROS 2 nav2's ``footprint``), or a disc.

A footprint is given as nav2 gives it: vertices in metres (the world's units), in the
robot's frame (x forward, y left), about the robot's reference point, which is the
position a pose ``(x, y, heading)`` names. A disc (:meth:`Footprint.disc`) is what
``robot_radius`` always was: it looks the same at every heading, so a problem with one is
planned as a point in the plane, exactly as before.

The checker keeps the body at least :attr:`Footprint.margin` from every obstacle. That margin
is what makes a motion check with finitely many poses sound (see
:class:`derrt.footprint_checker.FootprintChecker`): poses along a motion are placed so
close that every point of the body moves at most ``2 * margin`` from one to the next, and
each is checked with the body grown by ``margin``, so the grown bodies cover the whole
sweep.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Polygon

from . import _validate
from .exceptions import InvalidInputError, InvalidTypeError

__all__ = ["MARGIN_FRACTION", "Footprint"]

#: The default margin (how far the body is kept from obstacles, and half of how far any point
#: of it may move between two checked poses), as a fraction of the footprint's radius.
MARGIN_FRACTION = 0.05


class Footprint:
    """A body in the robot's frame: ``Footprint(points)``, a polygon (nav2's order of vertices,
    either orientation), or ``Footprint.disc(radius)``.

    ``margin`` (world units; default :data:`MARGIN_FRACTION` of :attr:`radius`) is the clearance
    every checked pose keeps from obstacles; it bounds the spacing of the poses a motion check
    places (module docstring). Attributes: :attr:`points` (the vertices, counter-clockwise, or
    None for a disc), :attr:`radius` (the farthest any point of the body is from the reference
    point), :attr:`polygon` (shapely, robot frame), :attr:`is_disc`.
    """

    def __init__(self, points, *, margin: float | None = None) -> None:
        try:
            arr = np.asarray(points, dtype=float)
        except (TypeError, ValueError):
            raise InvalidTypeError(f"footprint must be a list of [x, y] vertices in the robot's frame, "
                                   f"got {points!r}") from None
        if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3:
            raise InvalidInputError(f"footprint needs at least 3 [x, y] vertices, got shape {arr.shape} "
                                    f"from {points!r}")
        if not np.isfinite(arr).all():
            raise InvalidInputError(f"footprint vertices must be finite, got {arr.tolist()}")
        if len(arr) > 3 and np.array_equal(arr[0], arr[-1]):   # a closed ring: drop the repeat
            arr = arr[:-1]
        polygon = Polygon(arr)
        if not polygon.is_valid or polygon.area <= 0.0:
            why = shapely.is_valid_reason(polygon)
            raise InvalidInputError(f"footprint {arr.tolist()} is not a simple polygon with an area ({why})")
        if not shapely.is_ccw(polygon.exterior):
            arr = arr[::-1]
        self.points: np.ndarray | None = np.ascontiguousarray(arr)
        self.polygon = Polygon(self.points)
        self.radius = float(np.hypot(arr[:, 0], arr[:, 1]).max())
        self.margin = self._margin(margin)

    @classmethod
    def disc(cls, radius: float) -> Footprint:
        """A disc of ``radius`` about the reference point: the body ``robot_radius`` describes."""
        r = _validate.real("radius", radius, minimum=0.0)
        disc = cls.__new__(cls)
        disc.points, disc.radius, disc.margin = None, r, 0.0
        disc.polygon = shapely.Point(0.0, 0.0).buffer(r) if r > 0 else shapely.Point(0.0, 0.0)
        return disc

    def _margin(self, margin: float | None) -> float:
        if margin is None:
            return MARGIN_FRACTION * self.radius
        return _validate.real("margin", margin, minimum=0.0, strict=True)

    @property
    def inner_radius(self) -> float:
        """The largest disc about the reference point inside the body (0 if the point is outside
        it): every heading keeps this much of the body around the reference point."""
        if self.is_disc:
            return self.radius
        origin = shapely.Point(0.0, 0.0)
        return float(self.polygon.exterior.distance(origin)) if self.polygon.contains(origin) else 0.0

    @property
    def is_disc(self) -> bool:
        return self.points is None

    @property
    def grown(self) -> np.ndarray:
        """The polygon grown by :attr:`margin` (vertices, counter-clockwise): mitred corners, whose
        offset edges are tangent to the round growth, so it holds every point within ``margin``
        of the body."""
        kept = getattr(self, "_grown", None)
        if kept is None:
            grown = shapely.buffer(self.polygon, self.margin, join_style="mitre", mitre_limit=1e9)
            ring = np.asarray(grown.exterior.coords)[:-1]
            kept = self._grown = np.ascontiguousarray(ring if shapely.is_ccw(grown.exterior) else ring[::-1])
        return kept

    def placed(self, poses: np.ndarray, grown: bool = False) -> np.ndarray:
        """The vertices at each pose ``(x, y, heading)`` of (n, 3) ``poses``: (n, m, 2) world coordinates."""
        if self.is_disc:
            raise InvalidInputError("a disc has no vertices to place: it is checked as robot_radius")
        v = self.grown if grown else self.points
        poses = np.asarray(poses, dtype=float)
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        out = np.empty((len(poses), len(v), 2))
        out[..., 0] = poses[:, 0:1] + c * v[:, 0] - s * v[:, 1]
        out[..., 1] = poses[:, 1:2] + s * v[:, 0] + c * v[:, 1]
        return out

    def to_list(self) -> list[list[float]] | float:
        """The vertices as a JSON-ready list (a disc: its radius)."""
        return self.radius if self.is_disc else self.points.tolist()

    @classmethod
    def parse(cls, value) -> Footprint:
        """A footprint from what a user or a file gives: a Footprint, a list of vertices, a
        radius (a disc), or nav2's string form ``"[[x, y], ...]"``."""
        if isinstance(value, Footprint):
            return value
        if isinstance(value, str):
            import json

            try:
                value = json.loads(value)
            except json.JSONDecodeError:
                raise InvalidInputError(f"footprint {value!r} is not nav2's [[x, y], ...] list") from None
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return cls.disc(value)
        return cls(value)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Footprint):
            return NotImplemented
        if self.is_disc or other.is_disc:
            return self.is_disc == other.is_disc and self.radius == other.radius
        return np.array_equal(self.points, other.points) and self.margin == other.margin

    def __hash__(self) -> int:
        return hash((self.radius, None if self.is_disc else self.points.tobytes(), self.margin))

    def __repr__(self) -> str:
        if self.is_disc:
            return f"Footprint.disc({self.radius})"
        return f"Footprint({self.points.tolist()}, margin={self.margin:.6g})"


def sweep_poses(a: np.ndarray, b: np.ndarray, radius: float, spacing: float) -> np.ndarray:
    """How many segments each SE(2) motion ``a[i] -> b[i]`` is cut into, so that no point of a
    body within ``radius`` of its reference point moves more than ``spacing`` from one pose
    to the next: a point at distance r moves at most ``|dp| + r |dheading|`` along a motion
    that translates and turns at constant rates. (m,) ints, at least 1."""
    d = b - a
    turn = np.abs((d[:, 2] + math.pi) % (2.0 * math.pi) - math.pi)
    travel = np.hypot(d[:, 0], d[:, 1]) + radius * turn
    return np.maximum(np.ceil(travel / spacing), 1.0).astype(np.intp)
