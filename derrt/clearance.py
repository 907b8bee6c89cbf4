"""How far a point is from the nearest obstacle, read from one array: a steer's cheap sense of walls.

A learned steer that proposes a step through a wall wastes the expansion: the
planner's collision check rejects the move. Checking every candidate with the real
checker makes the moves valid but costs as much as the model does. A clearance map
answers "is this motion surely free?" in a few array reads per candidate instead:

- **Clearance** is the distance from a point to the nearest obstacle, less the
  robot's radius and the collision checkers' contact tolerance. The map keeps a lower
  bound of it at the centre of every cell of a grid over the world (from a distance
  transform: of the blocked cells for a grid world, of the cells the edges pass
  through for polygons); at any other point it subtracts the point's distance to its
  cell's centre (clearance is 1-Lipschitz), so :meth:`ClearanceMap.at` never
  overstates it.
- **A motion is certified free** (:meth:`ClearanceMap.certified`) when the discs of
  those clearances around ``pieces + 1`` evenly spaced points of it overlap along
  it: consecutive clearances sum to more than the gap between the points. Each disc
  holds no obstacle, so a certified motion is collision-free; an uncertified one may
  still be (it passes closer to a wall than the grid resolves).

The map is a hint for the steer, never a substitute for the collision check: the
planner still checks every motion it adds. It is computed once per world and robot
radius and kept on the world (:func:`clearance_map`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPolygon
from shapely.geometry.polygon import orient

from . import _validate
from .collision import CONTACT_TOL, ring_edges
from .exceptions import InvalidInputError, InvalidTypeError
from .world import World

__all__ = ["ClearanceMap", "clearance_map", "obstacle_cells"]

#: Cells per side of the grid a world of polygons gets its clearances on.
POLYGON_CELLS = 256
#: Point-to-edge distances computed per NumPy call (memory, not speed).
_PAIRS_PER_CALL = 1 << 21
_HALF_DIAGONAL = math.sqrt(0.5)
#: How far (in cells) an edge's samples are moved into their obstacle before they mark cells.
_NUDGE = 1e-6


@dataclass(frozen=True)
class ClearanceMap:
    """Lower bounds on the clearance at the centres of a grid's cells (see the module docstring).

    ``centre[r, c]`` is for the cell whose lower-left corner is ``low + cell * (c, r)``
    (row 0 at the lowest y); it already has the robot's radius and the contact tolerance
    taken off."""

    low: np.ndarray       # the world's lower corner
    cell: float           # world units per cell
    centre: np.ndarray    # (ny, nx)
    time_s: float         # seconds it took to compute

    def __post_init__(self) -> None:
        # anywhere in a cell: its centre's bound less half the cell's diagonal, flat for one read
        object.__setattr__(self, "_floor", np.maximum(self.centre - _HALF_DIAGONAL * self.cell, 0.0).ravel())
        object.__setattr__(self, "_last", np.array(self.centre.shape[::-1]) - 1)       # (nx - 1, ny - 1)
        object.__setattr__(self, "_strides", np.array([1, self.centre.shape[1]]))

    def at(self, points: np.ndarray) -> np.ndarray:
        """A lower bound on the clearance at each of ``points`` (..., 2) (negative: maybe blocked)."""
        p = np.asarray(points, dtype=float)
        ny, nx = self.centre.shape
        u = (p - self.low) * (1.0 / self.cell)
        # (np.minimum / np.maximum: the same numbers as np.clip, without its per-call overhead)
        col = np.minimum(np.maximum(u[..., 0].astype(np.intp), 0), nx - 1)
        row = np.minimum(np.maximum(u[..., 1].astype(np.intp), 0), ny - 1)
        dx = (u[..., 0] - (col + 0.5)) * self.cell
        dy = (u[..., 1] - (row + 0.5)) * self.cell
        return self.centre[row, col] - np.sqrt(dx * dx + dy * dy)

    def certified(self, starts: np.ndarray, ends: np.ndarray, pieces: int = 8) -> np.ndarray:
        """For each motion ``starts -> ends`` (broadcast, (..., 2), inside the world's bounds):
        True when it is surely free.

        Each point's clearance is read as its cell's least (the centre's bound less half a
        diagonal): one array read per point, a little more cautious than :meth:`at`."""
        pieces = _validate.integer("pieces", pieces, minimum=1)
        a = np.asarray(starts, dtype=float)
        d = np.asarray(ends, dtype=float) - a
        inv = 1.0 / self.cell
        t = (np.arange(pieces + 1) * (1.0 / pieces))[:, None]
        u = ((a - self.low) * inv)[..., None, :] + t * (d * inv)[..., None, :]     # (..., pieces + 1, 2)
        cells = np.minimum(u.astype(np.intp), self._last) @ self._strides          # (a point outside the
        c = self._floor.take(cells, mode="clip")                                     # bounds reads some cell)
        gap = np.sqrt(np.einsum("...i,...i->...", d, d)) * ((1.0 + 1e-9) / pieces) + 1e-12
        return ((c[..., :-1] + c[..., 1:]) > gap[..., None]).all(axis=-1)


def clearance_map(world: World, robot_radius: float = 0.0) -> ClearanceMap:
    """The clearance map of ``world`` for a robot of ``robot_radius``, computed once and kept there."""
    if not isinstance(world, World):
        raise InvalidTypeError(f"a clearance map is computed for a derrt.World, got {world!r}")
    if world.dim != 2:
        raise InvalidInputError(f"a clearance map needs a 2-D world, this one has dimension {world.dim}")
    robot_radius = _validate.real("robot_radius", robot_radius, minimum=0.0)
    return world.kept("clearance map", robot_radius, lambda: _compute(world, robot_radius))


def _compute(world: World, robot_radius: float) -> ClearanceMap:
    t0 = time.perf_counter()
    if world.grid is not None:
        cell = float(world.cell_size)
        centre = _grid_clearance(np.asarray(world.grid, dtype=bool), cell)
    else:
        cell = float(world.extent.max()) / POLYGON_CELLS
        centre = _polygon_clearance(world, cell)
    # contact within the checkers' tolerance collides too
    margin = robot_radius + CONTACT_TOL * world.diagonal
    return ClearanceMap(world.low.copy(), cell, centre - margin, time.perf_counter() - t0)


def _grid_clearance(blocked: np.ndarray, cell: float) -> np.ndarray:
    """From each cell's centre to the nearest blocked cell's square: the distance transform
    gives the nearest blocked centre, whose square reaches half a diagonal nearer."""
    if not blocked.any():
        return np.full(blocked.shape, np.inf)
    from scipy.ndimage import distance_transform_edt

    to_centre = distance_transform_edt(~blocked) * cell
    return np.where(blocked, 0.0, to_centre - _HALF_DIAGONAL * cell)


def obstacle_cells(world: World, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """A world of polygons on a grid of ``cell``-sized cells, in a few array calls: (the cells an
    obstacle's edge passes through, sampled every half cell; the cells whose centre is inside
    an obstacle), row 0 at the lowest y. Near enough to :meth:`derrt.World.occupancy` for a
    hint (an edge that clips a cell's corner by less than a quarter cell may miss it) and
    about ten times faster (15 against 130 ms at 256 cells a side on the bug trap)."""
    nx, ny = (np.ceil(world.extent / cell - 1e-9)).astype(int)
    edge_cells = np.zeros((ny, nx), dtype=bool)
    union = world.obstacle_union
    polygons = union.geoms if isinstance(union, MultiPolygon) else [union]
    # counter-clockwise shells, clockwise holes: the obstacle lies left of every edge
    edges = [e for poly in polygons if not poly.is_empty for e in ring_edges(orient(poly, 1.0))]
    if not edges:
        return edge_cells, edge_cells.copy()
    a = np.concatenate([e[0] for e in edges])
    b = np.concatenate([e[1] for e in edges])
    length = np.maximum(np.hypot(*(b - a).T), 1e-300)
    n = np.maximum(np.ceil(length / (0.5 * cell)).astype(np.intp), 1)   # samples <= cell / 2 apart
    edge = np.repeat(np.arange(len(a)), n + 1)
    t = (np.arange(len(edge)) - np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)) / n[edge]
    d = b - a
    # each sample nudged a hair into its obstacle, and the end ones a hair along their edge: an
    # edge or a corner on a cell line marks the obstacle's cell, not the free one beside it
    hair = _NUDGE * cell / length
    t = np.clip(t, hair[edge], 1.0 - hair[edge])
    inward = hair[:, None] * np.stack([-d[:, 1], d[:, 0]], axis=1)
    p = a[edge] + t[:, None] * d[edge] + inward[edge]
    col = np.clip(((p[:, 0] - world.low[0]) / cell).astype(np.intp), 0, nx - 1)
    row = np.clip(((p[:, 1] - world.low[1]) / cell).astype(np.intp), 0, ny - 1)
    edge_cells[row, col] = True
    gx, gy = np.meshgrid(world.low[0] + cell * (np.arange(nx) + 0.5), world.low[1] + cell * (np.arange(ny) + 0.5))
    return edge_cells, shapely.contains_xy(world.obstacle_union, gx, gy)


def _polygon_clearance(world: World, cell: float) -> np.ndarray:
    """From each cell's centre to the obstacles (0 inside one), a lower bound: the distance
    transform from the cells the obstacles' edges pass through. Every edge point is within a
    quarter cell (and two nudges) of a point sampled on it, whose cell's centre is within half
    a diagonal."""
    edge_cells, inside = obstacle_cells(world, cell)
    if not edge_cells.any():
        return np.full(edge_cells.shape, np.inf)
    from scipy.ndimage import distance_transform_edt

    to_centre = distance_transform_edt(~edge_cells) * cell
    margin = (_HALF_DIAGONAL + 0.25 + 2.0 * _NUDGE) * cell
    return np.where(inside | edge_cells, 0.0, np.maximum(to_centre - margin, 0.0))
