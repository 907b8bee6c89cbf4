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
rejected motions fail there), then the rest of the motions that passed. The reference point
must stay inside the world's bounds, as a disc's centre must; the heading is free.
"""

from __future__ import annotations

import numpy as np
import shapely

from .collision import CollisionChecker
from .exceptions import InvalidInputError
from .footprint import Footprint, sweep_poses
from .world import World

__all__ = ["COARSE", "FootprintChecker"]

#: The first pass of a batched motion check looks at every COARSE-th pose of each motion.
COARSE = 8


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
        self._reach = footprint.radius + footprint.margin   # of the grown body, from its reference point
        self.poses_checked = 0

    def poses_clear(self, poses: np.ndarray) -> np.ndarray:
        """(n, 3) poses -> whether the grown footprint at each meets no obstacle (no bounds test)."""
        self.poses_checked += len(poses)
        if not len(poses) or not self._has_obstacles:
            return np.ones(len(poses), dtype=bool)
        rings = self.footprint.placed(poses, grown=True)
        return ~shapely.intersects(self._union, shapely.polygons(rings))

    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        return self.poses_clear(p)

    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        m = len(a)
        n = sweep_poses(a, b, self.footprint.radius, self._spacing)
        ok = np.ones(m, dtype=bool)
        coarse = np.minimum(COARSE, n)
        for fine in (False, True):
            rows = ok.nonzero()[0]
            if not rows.size:
                break
            counts = n[rows] + 1
            motion = np.repeat(rows, counts)
            step = np.arange(len(motion)) - np.repeat(np.cumsum(counts) - counts, counts)   # 0..n per motion
            first_pass = (step % coarse[motion] == 0) | (step == n[motion])
            take = ~first_pass if fine else first_pass
            motion, step = motion[take], step[take]
            if not motion.size:
                continue
            t = (step / n[motion])[:, None]
            d = b[motion] - a[motion]
            d[:, 2] = (d[:, 2] + np.pi) % (2.0 * np.pi) - np.pi
            poses = a[motion] + t * d
            clear = self.poses_clear(poses)
            ok[np.unique(motion[~clear])] = False
        return ok

    def __repr__(self) -> str:
        return f"FootprintChecker({self.footprint!r})"
