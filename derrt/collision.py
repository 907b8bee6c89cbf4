"""Collision checking for a point or disc robot among 2D polygonal obstacles.

One interface, :class:`CollisionChecker`, answers two questions in batches:
is a state valid, and is a straight motion valid. A motion is checked *exactly*
as the swept disc (a capsule), never by sampling points along it. Two backends:

- :class:`VectorChecker` -- pure NumPy: obstacle boundaries become an edge list, a
  motion collides iff it starts inside an obstacle or passes within
  ``robot_radius`` of an edge. A batch of m motions is one vectorised computation.
- :class:`FCLChecker` -- python-fcl: obstacles are extruded convex prisms, a motion
  is an FCL capsule (a state a sphere) tested against an AABB-tree manager.

Both count every state and motion they check (``state_checks``, ``motion_checks``).
The robot's centre must stay inside the world's bounds (the bounds are the
configuration space); obstacles are what the disc must keep clear of.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from .exceptions import InvalidInputError
from .world import World

BACKENDS = ("vector", "fcl")


class CollisionChecker(ABC):
    """Validity of states and straight-line motions; counts every check it makes."""

    def __init__(self, world: World, robot_radius: float = 0.0) -> None:
        if not robot_radius >= 0:
            raise InvalidInputError(f"robot_radius must be >= 0, got {robot_radius!r}")
        self.world = world
        self.robot_radius = float(robot_radius)
        self.state_checks = 0
        self.motion_checks = 0
        self._low, self._high = world.low.copy(), world.high.copy()
        self._low_list, self._high_list = self._low.tolist(), self._high.tolist()
        self._has_obstacles = bool(world.obstacles)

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
            a2 = np.broadcast_to(a, (m, a.shape[-1]))
            b2 = np.broadcast_to(b, (m, b.shape[-1]))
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
        return bool(self._motions_clear(a[None], b[None])[0])

    def _in_bounds(self, p: np.ndarray) -> np.ndarray:
        return ((p >= self._low) & (p <= self._high)).all(axis=-1)

    def _point_in_bounds(self, x: np.ndarray) -> bool:
        for lo, v, hi in zip(self._low_list, x.tolist(), self._high_list):
            if not lo <= v <= hi:
                return False
        return True

    @abstractmethod
    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        """In-bounds (m, 2) points -> not touching any obstacle."""

    @abstractmethod
    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """In-bounds motions -> the swept disc touches no obstacle."""


def make_checker(world: World, robot_radius: float = 0.0, backend: str = "vector") -> CollisionChecker:
    """The collision checker named ``backend`` (one of :data:`BACKENDS`)."""
    if backend == "vector":
        return VectorChecker(world, robot_radius)
    if backend == "fcl":
        return FCLChecker(world, robot_radius)
    raise InvalidInputError(f"unknown collision backend {backend!r}; valid backends are {BACKENDS!r}")


# --------------------------------------------------------------------------------------
# NumPy backend
# --------------------------------------------------------------------------------------
class VectorChecker(CollisionChecker):
    """Exact 2D checks against the obstacles' boundary edges, vectorised over a batch."""

    def __init__(self, world: World, robot_radius: float = 0.0) -> None:
        super().__init__(world, robot_radius)
        self.edges_a, self.edges_b = boundary_edges(world.obstacle_union)  # (E, 2) each
        lo = np.minimum(self.edges_a, self.edges_b) - self.robot_radius
        hi = np.maximum(self.edges_a, self.edges_b) + self.robot_radius
        self._edge_lo, self._edge_hi = lo, hi

    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        inside = points_in_rings(p, self.edges_a, self.edges_b)
        near = point_segment_distance(p[:, None, :], self.edges_a, self.edges_b).min(axis=1)
        return ~inside & (near > self.robot_radius)

    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        clear = ~points_in_rings(a, self.edges_a, self.edges_b)
        # broad phase: segment bounding boxes against edge boxes (already grown by r)
        lo = np.minimum(a, b)
        hi = np.maximum(a, b)
        overlap = ((lo[:, None, 0] <= self._edge_hi[None, :, 0])
                   & (hi[:, None, 0] >= self._edge_lo[None, :, 0])
                   & (lo[:, None, 1] <= self._edge_hi[None, :, 1])
                   & (hi[:, None, 1] >= self._edge_lo[None, :, 1]))
        seg, edge = np.nonzero(overlap)
        if seg.size:
            d = segment_segment_distance(a[seg], b[seg], self.edges_a[edge], self.edges_b[edge])
            hit = np.zeros(len(a), dtype=bool)
            hit[seg[d <= self.robot_radius]] = True
            clear &= ~hit
        return clear


def boundary_edges(geom: shapely.Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Every boundary segment of a (multi)polygon's rings: ``(E, 2)`` starts and ends."""
    starts, ends = [], []
    polys = geom.geoms if isinstance(geom, MultiPolygon) else [geom]
    for poly in polys:
        if poly.is_empty:
            continue
        for ring in (poly.exterior, *poly.interiors):
            c = np.asarray(ring.coords, dtype=float)
            starts.append(c[:-1])
            ends.append(c[1:])
    if not starts:
        return np.empty((0, 2)), np.empty((0, 2))
    return np.concatenate(starts), np.concatenate(ends)


def points_in_rings(p: np.ndarray, ea: np.ndarray, eb: np.ndarray) -> np.ndarray:
    """Crossing-number test: (m, 2) points inside the region bounded by the edges.

    For a union of disjoint polygons with holes, a point is inside iff a ray to
    +x crosses the boundary an odd number of times (Shimrat 1962, even-odd rule).
    """
    px, py = p[:, None, 0], p[:, None, 1]
    x1, y1, x2, y2 = ea[:, 0], ea[:, 1], eb[:, 0], eb[:, 1]
    straddle = (y1 > py) != (y2 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
    crossings = np.count_nonzero(straddle & (px < x_cross), axis=1)
    return (crossings % 2) == 1


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance from points to segments a-b (broadcasting over leading axes)."""
    ab = b - a
    ap = p - a
    denom = np.einsum("...i,...i->...", ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(denom > 0, np.einsum("...i,...i->...", ap, ab) / denom, 0.0)
    t = np.clip(t, 0.0, 1.0)
    diff = ap - t[..., None] * ab
    return np.sqrt(np.einsum("...i,...i->...", diff, diff))


def segment_segment_distance(p1: np.ndarray, p2: np.ndarray,
                             q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance between 2D segments p1-p2 and q1-q2, pairwise over the first axis.

    Zero if they cross properly; otherwise the distance is attained at an endpoint
    of one of them (this also covers touching and collinear overlap).
    """
    def cross(o, u, v):
        return (u[:, 0] - o[:, 0]) * (v[:, 1] - o[:, 1]) - (u[:, 1] - o[:, 1]) * (v[:, 0] - o[:, 0])

    d1, d2 = cross(q1, q2, p1), cross(q1, q2, p2)
    d3, d4 = cross(p1, p2, q1), cross(p1, p2, q2)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)
    ends = np.minimum(
        np.minimum(point_segment_distance(p1, q1, q2), point_segment_distance(p2, q1, q2)),
        np.minimum(point_segment_distance(q1, p1, p2), point_segment_distance(q2, p1, p2)))
    return np.where(proper, 0.0, ends)


# --------------------------------------------------------------------------------------
# FCL backend
# --------------------------------------------------------------------------------------
class FCLChecker(CollisionChecker):
    """Checks through python-fcl: convex obstacle prisms, capsule-shaped motions."""

    def __init__(self, world: World, robot_radius: float = 0.0) -> None:
        super().__init__(world, robot_radius)
        import fcl  # imported here so the NumPy backend never needs the extension

        self._fcl = fcl
        self._half_height = 1.0 + 2.0 * self.robot_radius  # prisms taller than the robot
        self._objects = [fcl.CollisionObject(g, fcl.Transform())
                         for g in _convex_prisms(world.obstacle_union, self._half_height, fcl)]
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        self._manager.registerObjects(self._objects)
        self._manager.setup()

    def _collides(self, geometry, rotation: np.ndarray | None, centre: np.ndarray) -> bool:
        fcl = self._fcl
        t = np.array([centre[0], centre[1], 0.0])
        tf = fcl.Transform(rotation, t) if rotation is not None else fcl.Transform(t)
        data = fcl.CollisionData()
        self._manager.collide(fcl.CollisionObject(geometry, tf), data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def _states_clear(self, p: np.ndarray) -> np.ndarray:
        sphere = self._fcl.Sphere(self.robot_radius)
        return np.array([not self._collides(sphere, None, x) for x in p], dtype=bool)

    def _motions_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        out = np.empty(len(a), dtype=bool)
        for i, (s, e) in enumerate(zip(a, b)):
            u = e - s
            length = float(np.hypot(u[0], u[1]))
            if length == 0.0:
                out[i] = not self._collides(self._fcl.Sphere(self.robot_radius), None, s)
                continue
            ux, uy = u / length
            # columns: local x, y, z axes in the world; local z (the capsule's axis) -> u
            rot = np.array([[0.0, -uy, ux], [0.0, ux, uy], [-1.0, 0.0, 0.0]])
            capsule = self._fcl.Capsule(self.robot_radius, length)
            out[i] = not self._collides(capsule, rot, (s + e) / 2.0)
        return out


def _convex_prisms(geom: shapely.Geometry, half_height: float, fcl) -> list:
    """Extrude the obstacles into FCL convex prisms (one per convex piece).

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
    return [_prism(_counter_clockwise(c), half_height, fcl) for c in pieces]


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


def is_polygonal(geom: shapely.Geometry) -> bool:
    return isinstance(geom, (Polygon, MultiPolygon))
