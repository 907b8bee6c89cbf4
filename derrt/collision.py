"""Collision checking for a point or disc robot among 2D polygonal obstacles.

One interface, :class:`CollisionChecker`, answers two questions in batches:
is a state valid, and is a straight motion valid. A motion is checked *exactly*
as the swept disc (a capsule), never by sampling points along it. Four backends:

- :class:`GeosChecker` (``"geos"``, and ``"auto"`` for polygons or a disc robot) -- GEOS
  through shapely: the distance from each point or segment to the prepared union of the
  obstacles. The fastest on polygon worlds at every batch size measured
  (docs/benchmarks.md).
- :class:`GridChecker` (``"grid"``, and ``"auto"`` for a point robot on an occupancy
  grid) -- the cells themselves: a segment collides iff an end point or a crossing with
  a grid line touches a blocked cell. A batch is a few array operations, 2-4x faster
  than GEOS on a 512 x 512 maze, whose outline has thousands of vertices.
- :class:`VectorChecker` -- pure NumPy: obstacle boundaries become an edge list, a
  motion collides iff it starts inside an obstacle or passes within
  ``robot_radius`` of an edge. A batch of m motions is one vectorised computation.
- :class:`FCLChecker` -- python-fcl: obstacles are extruded convex prisms, a motion
  is an FCL capsule (a state a sphere) tested against an AABB-tree manager.

All count every state and motion they check (``state_checks``, ``motion_checks``).
The robot's centre must stay inside the world's bounds (the bounds are the
configuration space); obstacles are what the disc must keep clear of. Every backend
counts contact within :data:`CONTACT_TOL` of the world's diagonal as a collision,
so they agree (tests/test_collision.py checks them against each other).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import shapely
from shapely.geometry import MultiPolygon

from .exceptions import InvalidInputError
from .world import World

BACKENDS = ("auto", "vector", "fcl", "geos", "grid")
#: Contact tolerance, as a fraction of the world's diagonal: a disc closer than
#: ``robot_radius + CONTACT_TOL * diagonal`` to an obstacle collides. It makes
#: touching a collision in both backends despite float rounding, and keeps FCL (whose
#: internal tolerances are absolute) exact-up-to-tolerance at any world scale.
CONTACT_TOL = 1e-9


class CollisionChecker(ABC):
    """Validity of states and straight-line motions; counts every check it makes.

    To plan with a validity test of one's own (a body, a joint space, a cost map), subclass
    this and implement :meth:`_states_clear` and :meth:`_motions_clear`, then pass an
    instance as ``plan(problem, checker=...)``. The planner calls only the public methods
    (``states_valid``, ``motions_valid``, ``state_valid``, ``motion_valid``), which count the
    checks and reject anything outside the world's bounds before asking the subclass, so
    the two methods see in-bounds rows only. Its states have the world's dimension; a checker of
    one's own for a body in SE(2), whose states are poses, subclasses
    :class:`derrt.footprint_checker.FootprintChecker` (the heading is free of bounds there) and
    overrides the same two methods. A user's checker is asked about every state and
    motion; only the built-in backends, which test nothing but the world's obstacles, skip
    the test on a world that has none (:attr:`tests_world_obstacles_only`).
    """

    #: Whether :meth:`_states_clear` and :meth:`_motions_clear` test only the world's
    #: obstacles, so that on a world with none every in-bounds state and motion is valid
    #: without asking them. False for any checker a user writes; the built-in backends set it.
    tests_world_obstacles_only = False

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        # a class that writes its own validity test (also below a built-in backend) is asked
        # everywhere, unless it says otherwise itself
        writes = {"_states_clear", "_motions_clear", "_motion_clear"} & set(vars(cls))
        if writes and "tests_world_obstacles_only" not in vars(cls):
            cls.tests_world_obstacles_only = False

    def __init__(self, world: World, robot_radius: float = 0.0) -> None:
        if not robot_radius >= 0:
            raise InvalidInputError(f"robot_radius must be >= 0, got {robot_radius!r}")
        self.world = world
        self.robot_radius = float(robot_radius)
        self.state_checks = 0
        self.motion_checks = 0
        self._low, self._high = world.low.copy(), world.high.copy()
        self._low_list, self._high_list = self._low.tolist(), self._high.tolist()
        self._has_obstacles = bool(world.obstacles) or not self.tests_world_obstacles_only

    @property
    def state_dim(self) -> int:
        """Coordinates of the states it checks (the world's dimension; 3 for a pose in SE(2))."""
        return len(self._low)

    @property
    def checks(self) -> int:
        """All checks so far: states plus motions."""
        return self.state_checks + self.motion_checks

    def reset_counts(self) -> None:
        self.state_checks = 0
        self.motion_checks = 0

    def states_valid(self, points: np.ndarray) -> np.ndarray:
        """(m, d) points -> (m,) bool."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        self.state_checks += len(p)
        ok = self._in_bounds(p)
        if self._has_obstacles and ok.any():
            ok[ok] = self._states_clear(p[ok])
        return ok

    def motions_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Straight motions a[i] -> b[i]: (m, d) each, or one side a single (d,) point -> (m,) bool."""
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        m = max(len(a) if a.ndim == 2 else 1, len(b) if b.ndim == 2 else 1)
        self.motion_checks += m
        ok = self._in_bounds(a) & self._in_bounds(b)  # the bounds are a box: convex
        if ok.ndim == 0:
            ok = np.full(m, bool(ok))
        if self._has_obstacles and ok.any():
            a2 = a if a.ndim == 2 and len(a) == m else np.broadcast_to(a, (m, a.shape[-1]))
            b2 = b if b.ndim == 2 and len(b) == m else np.broadcast_to(b, (m, b.shape[-1]))
            if ok.all():     # the usual case: no masking
                return self._motions_clear(a2, b2)
            ok[ok] = self._motions_clear(a2[ok], b2[ok])
        return ok

    def state_valid(self, p: np.ndarray) -> bool:
        return bool(self.states_valid(p)[0])

    def motion_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """One motion; the planner's per-iteration call, so it avoids batch overhead."""
        self.motion_checks += 1
        if not (self._point_in_bounds(a) and self._point_in_bounds(b)):
            return False
        if not self._has_obstacles:
            return True
        return self._motion_clear(a, b)

    def _in_bounds(self, p: np.ndarray) -> np.ndarray:
        return ((p >= self._low) & (p <= self._high)).all(axis=-1)

    def _point_in_bounds(self, x: np.ndarray) -> bool:
        for lo, v, hi in zip(self._low_list, x.tolist(), self._high_list):
            if not lo <= v <= hi:
                return False
        return True

    @abstractmethod
    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        """In-bounds (m, d) states -> (m,) bool: the robot at each touches no obstacle."""

    @abstractmethod
    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """In-bounds straight motions ``a[i] -> b[i]``, (m, d) each -> (m,) bool: the robot is
        valid at every point along each (not only at sampled points: a motion reported clear
        becomes a path segment)."""

    def _motion_clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        """One in-bounds motion; a backend whose single check can skip batch work overrides it."""
        return bool(self._motions_clear(a[None], b[None])[0])


def make_checker(world: World, robot_radius: float = 0.0, backend: str = "auto") -> CollisionChecker:
    """The collision checker named ``backend`` (one of :data:`BACKENDS`). ``"auto"`` is the grid
    backend for a point robot on a world built from an occupancy grid, GEOS otherwise. (A polygon
    footprint has its own: :class:`derrt.footprint_checker.FootprintChecker`.)"""
    if backend == "auto" and world.grid is not None and robot_radius == 0:
        return GridChecker(world, robot_radius)
    if backend in ("auto", "geos"):
        return GeosChecker(world, robot_radius)
    if backend == "grid":
        return GridChecker(world, robot_radius)
    if backend == "vector":
        return VectorChecker(world, robot_radius)
    if backend == "fcl":
        return FCLChecker(world, robot_radius)
    raise InvalidInputError(f"unknown collision backend {backend!r}; valid backends are {BACKENDS!r}")


# --------------------------------------------------------------------------------------
# NumPy backend
# --------------------------------------------------------------------------------------
class VectorChecker(CollisionChecker):
    """Exact 2D checks against the obstacles' boundary edges, vectorised over a batch.

    Edges are kept in groups of :data:`EDGE_GROUP` consecutive edges of one ring,
    each with a bounding box. A batch is first matched against group boxes (the
    broad phase), then against the edges of the groups it overlaps.
    """

    tests_world_obstacles_only = True

    def __init__(self, world: World, robot_radius: float = 0.0) -> None:
        super().__init__(world, robot_radius)
        self._ga, self._gb = group_edges(world.obstacle_union, EDGE_GROUP)  # (G, EDGE_GROUP, 2)
        self.n_edges = int(np.count_nonzero(~np.isnan(self._ga[..., 0])))
        with np.errstate(invalid="ignore"):
            lo = np.fmin(np.nanmin(self._ga, axis=1), np.nanmin(self._gb, axis=1))
            hi = np.fmax(np.nanmax(self._ga, axis=1), np.nanmax(self._gb, axis=1))
        self._group_lo, self._group_hi = lo, hi                    # exact boxes (ray test)
        self._clearance = self.robot_radius + CONTACT_TOL * world.diagonal  # d <= this collides
        self._reach_lo, self._reach_hi = lo - self._clearance, hi + self._clearance

    def _inside(self, p: np.ndarray) -> np.ndarray:
        """Points inside an obstacle: even-odd rule over the groups a +x ray can cross."""
        ray = ((p[:, None, 1] >= self._group_lo[None, :, 1]) & (p[:, None, 1] <= self._group_hi[None, :, 1])
               & (p[:, None, 0] <= self._group_hi[None, :, 0]))
        inside = np.zeros(len(p), dtype=bool)
        if not ray.any():
            return inside
        pt, grp = np.nonzero(ray)
        if pt.size:
            crossings = ray_crossings(p[pt], self._ga[grp], self._gb[grp])   # (P,)
            odd = np.bincount(pt, weights=crossings, minlength=len(p)) % 2 == 1
            inside |= odd
        return inside

    def _near_edges(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Segments a-b (points when a is b) passing within robot_radius of an edge."""
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        rlo, rhi = self._reach_lo[None], self._reach_hi[None]
        overlap = ((lo[:, None, 0] <= rhi[..., 0]) & (hi[:, None, 0] >= rlo[..., 0])
                   & (lo[:, None, 1] <= rhi[..., 1]) & (hi[:, None, 1] >= rlo[..., 1]))
        hit = np.zeros(len(a), dtype=bool)
        if not overlap.any():
            return hit
        seg, grp = np.nonzero(overlap)
        if seg.size:
            g = self._ga.shape[1]
            d = segment_segment_distance(np.repeat(a[seg], g, axis=0), np.repeat(b[seg], g, axis=0),
                                         self._ga[grp].reshape(-1, 2), self._gb[grp].reshape(-1, 2))
            close = (d <= self._clearance).reshape(-1, g).any(axis=1)   # NaN padding: False
            hit[seg[close]] = True
        return hit

    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        return ~(self._inside(p) | self._near_edges(p, p))

    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # clear of every edge and starting outside => wholly outside
        return ~(self._inside(a) | self._near_edges(a, b))


# --------------------------------------------------------------------------------------
# GEOS backend
# --------------------------------------------------------------------------------------
class GeosChecker(CollisionChecker):
    """Checks through GEOS (shapely): the distance from each point or segment to the
    prepared union of the obstacles, against ``robot_radius`` plus the contact tolerance.

    GEOS indexes a prepared geometry's edges, so a query costs about the same on a
    512 x 512 maze as on a few boxes (docs/benchmarks.md), where the NumPy backend's
    broad phase grows with the edge count. Python's cost of building one segment is
    most of a single check.
    """

    tests_world_obstacles_only = True

    def __init__(self, world: World, robot_radius: float = 0.0) -> None:
        super().__init__(world, robot_radius)
        self._union = world.obstacle_union
        shapely.prepare(self._union)
        self._clearance = self.robot_radius + CONTACT_TOL * world.diagonal  # d <= this collides

    def _motion_clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        """One motion, the planner's steer check: most of its cost is Python's, so it builds the
        segment directly and asks the cheap ``intersects`` first (a segment that meets an
        obstacle collides whatever the tolerance; in a cluttered map most steer checks fail)."""
        segment = shapely.linestrings(np.array([a, b]))
        return not (self._union.intersects(segment) or shapely.dwithin(self._union, segment, self._clearance))

    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        return ~shapely.dwithin(self._union, shapely.points(p), self._clearance)

    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return ~shapely.dwithin(self._union, shapely.linestrings(np.stack([a, b], axis=1)), self._clearance)


# --------------------------------------------------------------------------------------
# Grid backend
# --------------------------------------------------------------------------------------
class GridChecker(CollisionChecker):
    """A point robot on an occupancy-grid world, checked against the cells themselves.

    A closed segment touches a closed cell box exactly when one of its end points, or
    one of the points where it crosses a grid line, lies in that box: the segment can
    only pass from one cell into another across a line. So a batch of motions is one
    vectorised pass over those points (about ``2 x length / cell`` per motion), each
    looking up the up-to-four cells it touches (within the contact tolerance) in the
    grid -- no geometry of the obstacles' outline at all, which on a 512 x 512 maze has
    thousands of vertices. Contact within :data:`CONTACT_TOL` of the diagonal collides,
    as in every backend, but measured per axis: within that band of a cell's corner a
    motion or state can be judged otherwise than by GEOS's Euclidean distance (a graze
    of 1e-9 of the map; outside that band the two agree exactly). Single motions, the
    planner's per-iteration call, go to GEOS, whose one check costs less than a
    vectorised pass. ``"auto"`` picks this backend for a grid world and a point robot.
    """

    tests_world_obstacles_only = True

    def __init__(self, world: World, robot_radius: float = 0.0) -> None:
        super().__init__(world, robot_radius)
        if world.grid is None or self.robot_radius != 0.0:
            raise InvalidInputError("the grid backend checks a point robot (robot_radius=0) on a world built "
                                    "from an occupancy grid; use 'geos' otherwise")
        grid = world.grid
        blocked = np.zeros((grid.shape[0] + 2, grid.shape[1] + 2), dtype=bool)   # a free border
        blocked[1:-1, 1:-1] = grid
        self._blocked = blocked
        self._scale = 1.0 / float(world.cell_size)
        self._tol = CONTACT_TOL * world.diagonal * self._scale      # in cells
        self._single = GeosChecker(world, robot_radius)

    def _touch(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether the points (x, y), in cells from the lower corner, touch a blocked cell (a point
        on a grid line touches the cells on both sides of it)."""
        t, b = self._tol, self._blocked
        c0, c1 = np.floor(x - t).astype(np.intp) + 1, np.floor(x + t).astype(np.intp) + 1
        r0, r1 = np.floor(y - t).astype(np.intp) + 1, np.floor(y + t).astype(np.intp) + 1
        return b[r0, c0] | b[r0, c1] | b[r1, c0] | b[r1, c1]

    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        u = (p - self._low) * self._scale
        return ~self._touch(u[:, 0], u[:, 1])

    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        m = len(a)
        ua, ub = (a - self._low) * self._scale, (b - self._low) * self._scale
        d = ub - ua
        first = np.ceil(np.minimum(ua, ub))
        moving = d != 0.0
        count = np.where(moving, np.floor(np.maximum(ua, ub)) - first + 1.0, 0.0).astype(np.intp).ravel()
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = (d[:, ::-1] / d).ravel()          # per (motion, axis): the other coordinate per unit
        # every crossing with a line x = k (axis 0) or y = k (axis 1), as rows of (motion, axis)
        row = np.repeat(np.arange(2 * m), count)
        line = first.ravel()[row] + (np.arange(len(row)) - np.repeat(np.cumsum(count) - count, count))
        other = ua[:, ::-1].ravel()[row] + (line - ua.ravel()[row]) * slope[row]
        on_x = (row & 1) == 0
        x = np.concatenate([ua[:, 0], ub[:, 0], np.where(on_x, line, other)])
        y = np.concatenate([ua[:, 1], ub[:, 1], np.where(on_x, other, line)])
        motion = np.concatenate([np.arange(m), np.arange(m), row >> 1])
        return np.bincount(motion[self._touch(x, y)], minlength=m) == 0

    def _motion_clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        return self._single._motion_clear(a, b)


#: Edges per broad-phase group in :class:`VectorChecker`.
EDGE_GROUP = 8


def group_edges(geom: shapely.Geometry, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Boundary edges in groups of ``size`` consecutive edges of one ring, NaN-padded.

    Returns starts and ends, each ``(G, size, 2)``.
    """
    ga, gb = [], []
    for a, b in ring_edges(geom):
        pad = (-len(a)) % size
        ga.append(np.vstack([a, np.full((pad, 2), np.nan)]).reshape(-1, size, 2))
        gb.append(np.vstack([b, np.full((pad, 2), np.nan)]).reshape(-1, size, 2))
    if not ga:
        return np.empty((0, size, 2)), np.empty((0, size, 2))
    return np.concatenate(ga), np.concatenate(gb)


def ring_edges(geom: shapely.Geometry):
    """For each ring (exteriors and holes) of a (multi)polygon: its edges' starts and ends."""
    polys = geom.geoms if isinstance(geom, MultiPolygon) else [geom]
    for poly in polys:
        if poly.is_empty:
            continue
        for ring in (poly.exterior, *poly.interiors):
            c = np.asarray(ring.coords, dtype=float)
            yield c[:-1], c[1:]


def ray_crossings(p: np.ndarray, ga: np.ndarray, gb: np.ndarray) -> np.ndarray:
    """How many edges of each group (P, g, 2) a ray from p[i] toward +x crosses.

    NaN padding compares False, so padded slots never count.
    """
    py = p[:, None, 1]
    x1, y1, x2, y2 = ga[..., 0], ga[..., 1], gb[..., 0], gb[..., 1]
    straddle = (y1 > py) != (y2 > py)
    dy = y2 - y1
    x_cross = np.divide((py - y1) * (x2 - x1), dy, out=np.full(dy.shape, -np.inf), where=straddle)
    x_cross += x1
    return np.count_nonzero(p[:, None, 0] < x_cross, axis=1)


def segment_segment_distance(p1: np.ndarray, p2: np.ndarray,
                             q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance between 2D segments p1-p2 and q1-q2, pairwise over the first axis.

    Zero if they cross properly; otherwise the distance is attained at an endpoint
    of one of them (this also covers touching and collinear overlap). The four
    endpoint-to-segment distances are computed as one stacked batch.
    """
    n = len(p1)
    u, v = p2 - p1, q2 - q1
    # orientation of each segment's endpoints relative to the other segment's line
    s1 = _cross(v, p1 - q1) * _cross(v, p2 - q1)
    s2 = _cross(u, q1 - p1) * _cross(u, q2 - p1)
    proper = (s1 < 0) & (s2 < 0)
    points = np.concatenate([p1, p2, q1, q2])
    starts = np.concatenate([q1, q1, p1, p1])
    dirs = np.concatenate([v, v, u, u])
    ends = point_segment_distance_along(points, starts, dirs).reshape(4, n).min(axis=0)
    ends[proper] = 0.0
    return ends


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def point_segment_distance_along(p: np.ndarray, a: np.ndarray, ab: np.ndarray) -> np.ndarray:
    """Distance from (m, 2) points ``p`` to segments from ``a`` along ``ab`` (zero-length allowed)."""
    apx, apy = p[:, 0] - a[:, 0], p[:, 1] - a[:, 1]
    abx, aby = ab[:, 0], ab[:, 1]
    denom = np.maximum(abx * abx + aby * aby, 1e-300)  # zero-length: t = 0 / tiny = 0
    t = np.minimum(np.maximum((apx * abx + apy * aby) / denom, 0.0), 1.0)
    ex, ey = apx - t * abx, apy - t * aby
    return np.sqrt(ex * ex + ey * ey)


# --------------------------------------------------------------------------------------
# FCL backend
# --------------------------------------------------------------------------------------
class FCLChecker(CollisionChecker):
    """Checks through python-fcl: convex obstacle prisms, capsule-shaped motions."""

    tests_world_obstacles_only = True

    def __init__(self, world: World, robot_radius: float = 0.0) -> None:
        super().__init__(world, robot_radius)
        import fcl  # imported here so the NumPy backend never needs the extension

        self._fcl = fcl
        # FCL's tolerances are absolute, so it works in a frame where the world's
        # diagonal is 1: translate by the lower bounds, scale by 1 / diagonal.
        self._origin, self._scale = world.low.copy(), world.diagonal
        self._radius = self.robot_radius / self._scale + CONTACT_TOL
        self._half_height = 1.0 + 2.0 * self._radius  # prisms taller than the robot
        # building the scene (triangulating, one FCL object per piece) can take seconds
        # on a large map, so each world keeps its scenes for the next plan
        self._objects, self._manager = world.kept("fcl scene", self._half_height, lambda: self._scene(world))

    def _scene(self, world: World):
        """The obstacles as FCL prisms in the unit frame, in a broad-phase manager."""
        fcl = self._fcl

        def to_unit(g):
            return shapely.transform(g, lambda c: (c - self._origin) / self._scale)

        if world.convex_pieces is not None:   # e.g. a grid's rectangles: no triangulation
            pieces = [np.asarray(to_unit(g).exterior.coords)[:-1] for g in world.convex_pieces]
        else:
            unit = to_unit(world.obstacle_union) if world.obstacles else world.obstacle_union
            pieces = convex_pieces(unit)
        objects = [fcl.CollisionObject(_prism(_counter_clockwise(c), self._half_height, fcl), fcl.Transform())
                   for c in pieces]
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects(objects)
        manager.setup()
        return objects, manager

    def _collides(self, geometry, rotation: np.ndarray | None, centre: np.ndarray) -> bool:
        fcl = self._fcl
        t = np.array([centre[0], centre[1], 0.0])
        tf = fcl.Transform(rotation, t) if rotation is not None else fcl.Transform(t)
        data = fcl.CollisionData()
        self._manager.collide(fcl.CollisionObject(geometry, tf), data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        sphere = self._fcl.Sphere(self._radius)
        p = (p - self._origin) / self._scale
        return np.array([not self._collides(sphere, None, x) for x in p], dtype=bool)

    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a = (a - self._origin) / self._scale
        b = (b - self._origin) / self._scale
        out = np.empty(len(a), dtype=bool)
        for i, (s, e) in enumerate(zip(a, b)):
            u = e - s
            length = float(np.hypot(u[0], u[1]))
            if length == 0.0:
                out[i] = not self._collides(self._fcl.Sphere(self._radius), None, s)
                continue
            ux, uy = u / length
            # columns: local x, y, z axes in the world; local z (the capsule's axis) -> u
            rot = np.array([[0.0, -uy, ux], [0.0, ux, uy], [-1.0, 0.0, 0.0]])
            capsule = self._fcl.Capsule(self._radius, length)
            out[i] = not self._collides(capsule, rot, (s + e) / 2.0)
        return out


def convex_pieces(geom: shapely.Geometry) -> list[np.ndarray]:
    """Split the obstacles into convex pieces (vertex arrays) for FCL's solid prisms.

    Convex polygons are used whole; others are split by constrained Delaunay
    triangulation, which respects holes. Solid pieces matter: FCL meshes are
    surfaces, and a robot wholly inside a surface mesh would not collide.
    """
    pieces: list[np.ndarray] = []
    polys = geom.geoms if isinstance(geom, MultiPolygon) else [geom]
    for poly in polys:
        if poly.is_empty:
            continue
        if not poly.interiors and poly.convex_hull.area - poly.area <= 1e-12 * poly.area:
            pieces.append(np.asarray(shapely.normalize(poly.convex_hull).exterior.coords)[:-1])
        else:
            for tri in shapely.constrained_delaunay_triangles(poly).geoms:
                pieces.append(np.asarray(tri.exterior.coords)[:-1])
    return pieces


def _counter_clockwise(c: np.ndarray) -> np.ndarray:
    signed = np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])
    return c if signed > 0 else c[::-1]


def _prism(c: np.ndarray, h: float, fcl):
    """Convex polygon (n, 2), counter-clockwise -> fcl.Convex prism z in [-h, h]."""
    n = len(c)
    verts = np.vstack([np.column_stack([c, np.full(n, -h)]), np.column_stack([c, np.full(n, h)])])
    faces = [n, *range(n - 1, -1, -1)]        # bottom, outward normal -z
    faces += [n, *range(n, 2 * n)]             # top, outward normal +z
    for i in range(n):                         # sides
        j = (i + 1) % n
        faces += [4, i, j, n + j, n + i]
    return fcl.Convex(verts, 2 + n, np.asarray(faces, dtype=np.int64))


# -- moving discs: the closest approach of two linear motions ----------------------------
def swept_contact(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray, distance: float) -> np.ndarray:
    """Whether a point moving p0 -> p1 and points moving q0[i] -> q1[i], over the same
    time interval and at constant velocities, come closer than ``distance``. Returns (n,) bools.
    """
    return gap_closes(np.asarray(p0, float) - np.atleast_2d(q0),
                      np.asarray(p1, float) - np.atleast_2d(q1), distance)


def gap_closes(d0: np.ndarray, d1: np.ndarray, distance) -> np.ndarray:
    """Whether a gap vector moving linearly from d0 to d1 ((..., 2)) gets shorter than ``distance``.

    The gap is d(s) = d0 + s (d1 - d0), s in [0, 1]; its minimum is at the clipped
    stationary point of |d(s)|^2. Broadcasts over the leading axes.
    """
    dv = d1 - d0
    q = np.einsum("...k,...k->...", dv, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(q > 0, -np.einsum("...k,...k->...", d0, dv) / q, 0.0)
    s = np.clip(s, 0.0, 1.0)
    gap = d0 + s[..., None] * dv
    return np.einsum("...k,...k->...", gap, gap) < distance * distance
