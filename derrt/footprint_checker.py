"""Collision checking for a polygon body in SE(2): poses ``(x, y, heading)``, motions between them.

**What a check guarantees.** A pose is valid when the footprint placed there, grown by its
``margin``, meets no obstacle (GEOS's exact predicate on the placed polygon). A motion
``a -> b`` (position along the segment, heading along the shorter arc, both at constant rate:
:class:`derrt.spaces.SE2`) is valid when every pose of a sequence along it is: ``n + 1`` poses
at fractions ``0, 1/n, ..., 1``, with ``n`` chosen so that no point of the body moves more
than ``2 * margin`` between neighbours (:func:`derrt.footprint.sweep_poses`). Every point of
the body at any moment of the motion is then within ``margin`` of where it is at one of the
checked poses, so inside the grown body there: the grown bodies cover the whole sweep, and a
motion reported valid never touches an obstacle (conservative: it may refuse a motion that
passes closer than ``margin``). The tests check this against an independent dense sweep.

A batch of motions is checked in two passes: every :data:`COARSE`-th pose first (most
rejected motions fail there), then the rest of the motions that passed. Before any of that,
a clearance map (:func:`derrt.clearance.clearance_map` for a disc that holds the grown body
at every heading) certifies the poses and motions far from every wall in a few array reads:
those are valid without placing a polygon. The map never overstates a clearance, so the
answers are exactly those of the poses' own checks, only sooner. The reference point
must stay inside the world's bounds, as a disc's centre must; the heading is free.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from .clearance import clearance_map
from .collision import CollisionChecker
from .exceptions import InvalidInputError
from .footprint import Footprint, sweep_poses
from .world import World

__all__ = ["COARSE", "FootprintChecker"]

#: The first pass of a batched motion check looks at every COARSE-th pose of each motion.
COARSE = 8
TWO_PI = 2.0 * math.pi


class FootprintChecker(CollisionChecker):
    """A polygon footprint among a world's obstacles (polygons, or an occupancy grid's cells),
    through GEOS, vectorised over every pose of a batch (module docstring)."""

    tests_world_obstacles_only = True

    def __init__(self, world: World, footprint: Footprint) -> None:
        if not isinstance(footprint, Footprint) or footprint.is_disc:
            raise InvalidInputError(f"FootprintChecker checks a polygon footprint, got {footprint!r}: a disc is "
                                    "checked as robot_radius by the point checkers")
        if world.dim != 2:
            raise InvalidInputError(f"a footprint moves in a 2-D world, this one has dimension {world.dim}")
        super().__init__(world, 0.0)
        self.footprint = footprint
        # the state is (x, y, heading): the position bounded by the world, the heading free
        self._low, self._high = np.append(world.low, -np.inf), np.append(world.high, np.inf)
        self._low_list, self._high_list = self._low.tolist(), self._high.tolist()
        self._union = world.obstacle_union
        shapely.prepare(self._union)
        self._spacing = 2.0 * footprint.margin
        # how far the grown body reaches from its reference point (its mitred corners included)
        self._reach = float(np.hypot(footprint.grown[:, 0], footprint.grown[:, 1]).max())
        self.poses_checked = 0
        self._fractions: dict[int, tuple[np.ndarray, ...]] = {}   # poses per motion -> its passes' fractions
        # far from the walls the grown body fits at any heading: certified without GEOS
        self._far = clearance_map(world, self._reach) if self._has_obstacles and world.obstacles else None

    def poses_clear(self, poses: np.ndarray) -> np.ndarray:
        """(n, 3) poses -> whether the grown footprint at each meets no obstacle (no bounds test)."""
        self.poses_checked += len(poses)
        if not len(poses) or not self._has_obstacles:
            return np.ones(len(poses), dtype=bool)
        rings = self.footprint.placed(poses, grown=True)
        return ~shapely.intersects(self._union, shapely.polygons(rings))

    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        if self._far is None:
            return self.poses_clear(p)
        ok = self._far.at(p[:, :2]) > 0.0
        if not ok.all():
            ok[~ok] = self.poses_clear(p[~ok])
        return ok

    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        if self._far is None:
            return self._swept_clear(a, b)
        ok = self._far.certified(a[:, :2], b[:, :2])
        if not ok.all():
            ok[~ok] = self._swept_clear(a[~ok], b[~ok])
        return ok

    def _swept_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Motions checked pose by pose (the module docstring's sweep)."""
        m = len(a)
        n = sweep_poses(a, b, self.footprint.radius, self._spacing)
        d = b - a
        d[:, 2] = (d[:, 2] + math.pi) % TWO_PI - math.pi
        counts = n + 1
        motion = np.repeat(np.arange(m), counts)
        step = np.arange(len(motion)) - np.repeat(np.cumsum(counts) - counts, counts)   # 0..n per motion
        last = n[motion]
        first_pass = (step % np.minimum(COARSE, last) == 0) | (step == last)
        t = step / last
        ok = np.ones(m, dtype=bool)
        for take in (first_pass, ~first_pass):
            if not ok.all():   # the second pass: only motions the first passed
                take &= ok[motion]
            rows = motion[take]
            if rows.size:
                poses = a[rows] + t[take, None] * d[rows]
                ok[rows[~self.poses_clear(poses)]] = False
        return ok

    def _motion_clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        """One motion (the planner's steer check), with the poses' fractions kept per count."""
        if self._far is not None and self._far.certified(a[None, :2], b[None, :2])[0]:
            return True
        d = b - a
        dx, dy, dh = d.tolist()
        d[2] = dh = (dh + math.pi) % TWO_PI - math.pi
        n = max(math.ceil((math.sqrt(dx * dx + dy * dy) + self.footprint.radius * abs(dh)) / self._spacing), 1)
        passes = self._fractions.get(n)
        if passes is None:
            step = np.arange(n + 1)
            first = (step % min(COARSE, n) == 0) | (step == n)
            passes = self._fractions[n] = tuple(f[:, None] for f in (step[first] / n, step[~first] / n) if f.size)
        for t in passes:
            if not self.poses_clear(a + t * d).all():
                return False
        return True

    def __repr__(self) -> str:
        return f"FootprintChecker({self.footprint!r})"
