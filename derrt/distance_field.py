"""The way to the goal around the obstacles: a geodesic distance-to-goal field.

A learned steer that sees a 21 x 21 patch and the straight line to the goal cannot
know which way a maze goes; the straight line points at a wall. This field knows: it
is the length of the shortest obstacle-free path from every cell of a grid over the
world to the goal (Dijkstra over the 8-connected free cells, diagonal moves only
where both cells beside them are free, so the grid path never cuts a corner), plus,
for every cell, a **way point**: the cell that path reaches ``lookahead`` world units
later. Steering toward the way point follows the geodesic; it is what
:class:`derrt.steering.CueSteer` and the ``cue`` features of
:class:`derrt.observers.LocalPatch` read.

One field costs a few milliseconds on a 256 x 256 grid (about 10 ms; 90 ms at
512 x 512: ``scipy.sparse.csgraph.dijkstra`` on a sparse graph built in a few NumPy
calls). :func:`distance_field` computes it inside the plan's time and keeps it on the
world, keyed by goal, robot radius and lookahead, so repeated queries to one goal
pay once.

**The grid.** A grid world's own cells, two at a time (a cell of the field is free
when all four of its cells are) when that still connects the start to the goal, else
one at a time; a world of polygons is drawn at about 256 cells a side (the cells its
edges pass through or whose centre is inside an obstacle: :func:`derrt.clearance.obstacle_cells`,
about 15 ms against the exact raster's 130 ms on the bug trap). A cell is
free for a robot of radius ``r`` when its centre is more than ``r`` plus half a cell
from every blocked cell centre. The field is a hint, not a plan: the planner still
checks every motion, and where no grid path reaches the goal (a way narrower than the
grid resolves) the field has no way points and the steer falls back to RRT*'s.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from . import _validate
from .clearance import obstacle_cells
from .exceptions import InvalidInputError, InvalidTypeError
from .problem import Problem

__all__ = ["DistanceField", "distance_field"]

#: Cells per side of the raster a world of polygons is drawn at for its field.
POLYGON_CELLS = 256
#: A grid world's cells are paired (2 x 2 per field cell) when its longer side has more than this many.
PAIR_ABOVE = 128
_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class DistanceField:
    """The geodesic distance to a goal and the way toward it, on a grid over the world.

    ``distance[r, c]`` is the grid path length from cell (r, c)'s centre to the goal
    (inf: blocked, or no grid path); ``waypoints[r, c]`` is where that path is
    ``lookahead`` units on (the goal's cell when nearer), NaN where there is no path.
    Row 0 is the lowest y, as in :meth:`derrt.World.occupancy`."""

    low: np.ndarray          # the world's lower corner
    cell: float              # world units per field cell
    distance: np.ndarray     # (ny, nx)
    waypoints: np.ndarray    # (ny, nx, 2), world coordinates
    lookahead: float
    time_s: float            # seconds it took to compute

    @property
    def shape(self) -> tuple[int, int]:
        return self.distance.shape

    def cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, columns) of the field cells holding ``points`` (..., 2), clipped to the grid."""
        p = np.asarray(points, dtype=float)
        ny, nx = self.distance.shape
        # (np.minimum / np.maximum: the same numbers as np.clip, without its per-call overhead)
        col = np.minimum(np.maximum(((p[..., 0] - self.low[0]) * (1.0 / self.cell)).astype(np.intp), 0), nx - 1)
        row = np.minimum(np.maximum(((p[..., 1] - self.low[1]) * (1.0 / self.cell)).astype(np.intp), 0), ny - 1)
        return row, col

    def way(self, points: np.ndarray) -> np.ndarray:
        """The way point of the cell holding each point (..., 2): NaN where there is none."""
        return self.waypoints[self.cells(points)]

    def distance_at(self, points: np.ndarray) -> np.ndarray:
        """The field's distance to the goal at each point's cell (..., 2) -> (...): inf where none."""
        return self.distance[self.cells(points)]

    def reaches(self, point: np.ndarray) -> bool:
        """Whether a grid path leads from ``point``'s cell to the goal."""
        return bool(np.isfinite(self.distance_at(np.asarray(point, dtype=float))))


def distance_field(problem: Problem, lookahead: float) -> DistanceField:
    """The field of ``problem``'s goal (for its robot radius), with way points ``lookahead``
    units on, computed once per world and kept there (see the module docstring)."""
    if not isinstance(problem, Problem):
        raise InvalidTypeError(f"a distance field is computed for a derrt.Problem, got {problem!r}")
    body = problem.turns
    if body:   # a body: the way for its reference point, kept as far from walls as the body must be
        problem = _positions(problem)
    if problem.dim != 2:
        raise InvalidInputError(f"a distance field needs a 2-D problem, this one has dimension {problem.dim}")
    lookahead = _validate.real("lookahead", lookahead, minimum=0.0, strict=True)
    world = problem.world
    key = (tuple(problem.goal.tolist()), float(problem.goal_radius), float(problem.robot_radius), lookahead)
    # (a body's doors leave it a few centimetres: its field keeps the grid's own cells)
    factors = (2, 1) if world.grid is not None and max(world.grid.shape) > PAIR_ABOVE and not body else (1,)
    for factor in factors:   # the coarser grid when it connects the start to the goal
        # a long-lived world queried for many goals keeps the newest 64 fields
        field = world.kept("distance field", (*key, factor, body),
                           lambda f=factor: _compute(problem, lookahead, f, centred=body), limit=64)
        if field.reaches(problem.start):
            break
    return field


def _positions(problem: Problem) -> Problem:
    """A body's problem for its reference point: a disc of the radius that every heading keeps
    clear (the distance from the reference point to the footprint's outline, plus its margin).
    Where that disc does not fit, no pose does; where it does, some may: the
    field is the body's way when it is narrow only where the body can turn to fit."""
    fp = problem.footprint
    return Problem(problem.world, problem.start[:2], problem.goal[:2], goal_radius=problem.goal_radius,
                   robot_radius=fp.inner_radius + fp.margin)


def _compute(problem: Problem, lookahead: float, factor: int, centred: bool = False) -> DistanceField:
    t0 = time.perf_counter()
    world = problem.world
    if world.grid is not None:
        blocked, cell = world.grid, float(world.cell_size)
    else:
        cell = float(world.extent.max()) / POLYGON_CELLS
        edge_cells, inside = obstacle_cells(world, cell)
        blocked = edge_cells | inside
    free = _free_for(blocked, cell, problem.robot_radius)
    cost = _centring(blocked, cell, problem.robot_radius) if centred else None
    if factor > 1:
        free, cell = _pair(free, factor), cell * factor
    distance, pred = _dijkstra(free, world.low, cell, problem, cost)
    waypoints = _waypoints(pred, distance, world.low, cell, lookahead)
    return DistanceField(world.low.copy(), cell, distance, waypoints, lookahead, time.perf_counter() - t0)


def _free_for(blocked: np.ndarray, cell: float, radius: float) -> np.ndarray:
    """Cells whose centre keeps a disc of ``radius`` clear of every blocked cell (to half a cell)."""
    free = ~np.asarray(blocked, dtype=bool)
    if radius <= 0.0 or not (~free).any():
        return free
    from scipy.ndimage import distance_transform_edt

    clearance = distance_transform_edt(free) * cell       # to the nearest blocked cell centre
    return clearance - 0.5 * cell > radius


#: A body's field charges a cell up to 1 + CENTRING per unit of path at the edge of the free space,
#: falling to 1 at twice the body's radius from the walls: its way runs down the middle of a door.
CENTRING = 4.0


def _centring(blocked: np.ndarray, cell: float, radius: float) -> np.ndarray:
    """Per cell, what a unit of path through it costs a body's field (see :data:`CENTRING`)."""
    from scipy.ndimage import distance_transform_edt

    clearance = distance_transform_edt(~np.asarray(blocked, dtype=bool)) * cell - 0.5 * cell
    scale = max(radius, cell)
    return 1.0 + CENTRING * np.clip(1.0 - (clearance - radius) / scale, 0.0, 1.0)


def _pair(free: np.ndarray, factor: int) -> np.ndarray:
    """``factor`` x ``factor`` cells to one, free only when all are (beyond the grid: blocked)."""
    ny, nx = -(-free.shape[0] // factor), -(-free.shape[1] // factor)
    full = np.zeros((ny * factor, nx * factor), dtype=bool)
    full[:free.shape[0], :free.shape[1]] = free
    return full.reshape(ny, factor, nx, factor).all(axis=(1, 3))


def _cell_of(point: np.ndarray, low: np.ndarray, size: float, shape: tuple[int, int]) -> tuple[int, int]:
    c = np.clip(np.floor((np.asarray(point, dtype=float) - low) / size).astype(int), 0, np.array(shape[::-1]) - 1)
    return int(c[1]), int(c[0])


def _dijkstra(free: np.ndarray, low: np.ndarray, size: float, problem: Problem,
              cost: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Grid path lengths (world units) from every free cell to the goal's cells, and each
    cell's next cell on its path (-1 at the goal and where none). With a ``cost`` per cell, an
    edge's length is weighted by its two cells' mean cost (a body's field, :func:`_centring`)."""
    goal = problem.goal
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    ny, nx = free.shape
    index = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, weights = [], [], []

    def link(a: tuple, b: tuple, length: float, also: np.ndarray | None = None) -> None:
        ok = free[a] & free[b]
        if also is not None:
            ok &= also
        rows.append(index[a][ok])
        cols.append(index[b][ok])
        if cost is None:
            weights.append(np.full(int(ok.sum()), length))
        else:
            weights.append(length * 0.5 * (cost[a][ok] + cost[b][ok]))

    every, head, tail = slice(None), slice(0, -1), slice(1, None)
    link((every, head), (every, tail), size)                                   # right
    link((head, every), (tail, every), size)                                   # up
    link((head, head), (tail, tail), size * _SQRT2, free[head, tail] & free[tail, head])   # up-right
    link((head, tail), (tail, head), size * _SQRT2, free[head, head] & free[tail, tail])   # up-left
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    graph = csr_matrix((w, (r, c)), shape=(ny * nx, ny * nx))
    # the goal's cells: free cell centres inside the goal ball, else the free cell holding its centre
    yy, xx = np.mgrid[0:ny, 0:nx]
    centres_x, centres_y = low[0] + (xx + 0.5) * size, low[1] + (yy + 0.5) * size
    inside = free & problem.in_goal(np.stack([centres_x, centres_y], axis=-1))
    sources = index[inside]
    if not sources.size:
        gr, gc = _cell_of(goal, low, size, free.shape)
        sources = index[gr, gc][None] if free[gr, gc] else sources
    if not sources.size:
        return np.full((ny, nx), np.inf), np.full(ny * nx, -1)
    distance, pred, _ = dijkstra(graph, directed=False, indices=sources, return_predecessors=True,
                                 min_only=True)
    return distance.reshape(ny, nx), np.where(pred < 0, -1, pred)


def _waypoints(pred: np.ndarray, distance: np.ndarray, low: np.ndarray, size: float,
               lookahead: float) -> np.ndarray:
    """Each reachable cell's cell ``lookahead`` on along its path (the path's end when nearer), as
    world coordinates of its centre; NaN for cells with no path."""
    ny, nx = distance.shape
    flat = distance.ravel()
    at = np.arange(ny * nx)
    # climb the path until the distance left has dropped by lookahead (or the goal is reached)
    target = flat - lookahead
    for _ in range(int(math.ceil(lookahead / size)) + 1):
        nxt = pred[at]
        move = (nxt >= 0) & (flat[at] > target)
        if not move.any():
            break
        at = np.where(move, nxt, at)
    points = np.stack([low[0] + (at % nx + 0.5) * size, low[1] + (at // nx + 0.5) * size], axis=1)
    points[~np.isfinite(flat)] = np.nan
    return points.reshape(ny, nx, 2)
