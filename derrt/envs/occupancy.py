"""Procedural occupancy-grid maps: forests, rooms with doors and mazes, where the
general map model (``occupancy_gru``) learns.

A model meant for maps nobody here drew must learn from many kinds of map, none of
them the real ones it is judged on (the MovingAI maps of the benchmarks stay a
development set). Each instance is a 128 x 128 grid at one cell per unit, of one of three kinds:

- ``forest``: discs (radius 2-8) and boxes (sides 2-14, any rotation), 8-30% of the area;
- ``rooms``: a grid of rooms 14-32 cells across with walls 1-2 cells thick, joined by
  doors 3-6 cells wide along a random spanning tree plus a few extra doors;
- ``maze``: a perfect maze (randomised depth-first search) with corridors 3, 4, 6 or 8
  cells wide and walls 1-2 cells thick, like MovingAI's mazes at other scales.

Half the maps are drawn at half size and scaled up 2x (each cell becomes 2 x 2), so
the same layouts come with twice the radii, rooms, corridors and wall thickness. The
grid is then turned by a random multiple of 90 degrees and maybe mirrored. Start
and goal are free cell centres 30-100 units apart in the same 4-connected free region
(a point robot cannot pass between two cells that touch at a corner: touching
collides). Splits draw from disjoint random streams.
"""

from __future__ import annotations

import numpy as np

from .. import _validate
from ..exceptions import InvalidInputError
from ..problem import Problem
from ..world import World
from .map_files import free_query
from .scenario import Scenario
from .splits import split_rng

SIZE = 128
KINDS = ("forest", "rooms", "maze")
#: Scale factors a map is drawn at (at SIZE // scale cells, then each cell repeated scale x scale).
SCALES = (1, 2)
STEP_SIZE = 4.0
GOAL_RADIUS = 2.0
#: Start-goal distance range, in units.
DISTANCE = (30.0, 100.0)


def occupancy_map(split: str = "test", seed: int = 0, *, kind: str | None = None) -> Scenario:
    """One procedural map instance (``kind``: one of :data:`KINDS`, else drawn)."""
    rng = split_rng(split, seed)
    drawn = KINDS[int(rng.integers(len(KINDS)))]
    if kind is not None and kind not in KINDS:
        raise InvalidInputError(f"unknown map kind {kind!r}; valid kinds are {KINDS!r}")
    kind = kind or drawn
    scale = int(rng.choice(SCALES))
    grid = {"forest": _forest, "rooms": _rooms, "maze": _maze}[kind](rng, SIZE // scale)
    grid = np.kron(grid, np.ones((scale, scale), bool)) if scale > 1 else grid
    grid = np.rot90(grid, int(rng.integers(4)))
    if rng.random() < 0.5:
        grid = grid[:, ::-1]
    grid = np.ascontiguousarray(grid)
    start, goal = _query(grid, rng)
    problem = Problem(World.from_occupancy(grid), start, goal, goal_radius=GOAL_RADIUS)
    meta = {"split": split, "seed": _validate.integer("seed", seed, minimum=0), "kind": kind,
            "scale": scale, "blocked_fraction": round(float(grid.mean()), 4)}
    return Scenario(f"occupancy/{split}/{seed}", problem, step_size=STEP_SIZE, metadata=meta)


def _forest(rng: np.random.Generator, size: int) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size] + 0.5           # cell centres
    grid = np.zeros((size, size), bool)
    target = rng.uniform(0.08, 0.30)
    while grid.mean() < target:
        cx, cy = rng.uniform(0, size, 2)
        if rng.random() < 0.5:
            r = rng.uniform(2.0, 8.0)
            grid |= (xx - cx) ** 2 + (yy - cy) ** 2 <= r * r
        else:
            half = rng.uniform(1.0, 7.0, 2)
            a = rng.uniform(0.0, np.pi)
            u = (xx - cx) * np.cos(a) + (yy - cy) * np.sin(a)
            v = -(xx - cx) * np.sin(a) + (yy - cy) * np.cos(a)
            grid |= (np.abs(u) <= half[0]) & (np.abs(v) <= half[1])
    return grid


def _rooms(rng: np.random.Generator, size: int) -> np.ndarray:
    room, wall = int(rng.integers(14, 33)), int(rng.integers(1, 3))
    n = max(2, size // room)
    edges = np.linspace(0, size, n + 1).round().astype(int)
    grid = np.zeros((size, size), bool)
    for e in edges[1:-1]:                                # interior walls
        grid[e - wall // 2:e - wall // 2 + wall, :] = True
        grid[:, e - wall // 2:e - wall // 2 + wall] = True
    doors = _spanning_tree(rng, n, n) + [d for d in _all_neighbours(n, n) if rng.random() < 0.2]
    for (r0, c0), (r1, c1) in doors:
        width = int(rng.integers(3, 7))
        if r0 == r1:                                     # a door in the vertical wall between columns
            e = edges[max(c0, c1)]
            lo, hi = edges[r0], edges[r0 + 1]
            y = int(rng.integers(lo + 1, max(lo + 2, hi - width)))
            grid[y:y + width, e - wall // 2:e - wall // 2 + wall] = False
        else:
            e = edges[max(r0, r1)]
            lo, hi = edges[c0], edges[c0 + 1]
            x = int(rng.integers(lo + 1, max(lo + 2, hi - width)))
            grid[e - wall // 2:e - wall // 2 + wall, x:x + width] = False
    return grid


def _maze(rng: np.random.Generator, size: int) -> np.ndarray:
    width, wall = int(rng.choice([3, 4, 6, 8])), int(rng.integers(1, 3))
    pitch = width + wall
    n = (size - wall) // pitch
    grid = np.ones((size, size), bool)

    def open_cell(r, c):
        y, x = wall + r * pitch, wall + c * pitch
        grid[y:y + width, x:x + width] = False

    for r in range(n):
        for c in range(n):
            open_cell(r, c)
    for (r0, c0), (r1, c1) in _spanning_tree(rng, n, n):   # knock out the wall between two cells
        y0, x0 = wall + min(r0, r1) * pitch, wall + min(c0, c1) * pitch
        if r0 == r1:
            grid[y0:y0 + width, x0 + width:x0 + pitch] = False
        else:
            grid[y0 + width:y0 + pitch, x0:x0 + width] = False
    return grid


#: A pair of neighbouring lattice cells, (row, col) each.
Edge = tuple[tuple[int, int], tuple[int, int]]


def _all_neighbours(rows: int, cols: int) -> list[Edge]:
    return ([((r, c), (r, c + 1)) for r in range(rows) for c in range(cols - 1)]
            + [((r, c), (r + 1, c)) for r in range(rows - 1) for c in range(cols)])


def _spanning_tree(rng: np.random.Generator, rows: int, cols: int) -> list[Edge]:
    """A random spanning tree of the rows x cols lattice (randomised depth-first search)."""
    seen = np.zeros((rows, cols), bool)
    stack, out = [(int(rng.integers(rows)), int(rng.integers(cols)))], []
    seen[stack[0]] = True
    while stack:
        r, c = stack[-1]
        nxt = [(r + dr, c + dc) for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0))
               if 0 <= r + dr < rows and 0 <= c + dc < cols and not seen[r + dr, c + dc]]
        if not nxt:
            stack.pop()
            continue
        cell = nxt[int(rng.integers(len(nxt)))]
        seen[cell] = True
        out.append(((r, c), cell))
        stack.append(cell)
    return out


def _query(grid: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal: free cell centres in one 4-connected region, DISTANCE apart."""
    query = free_query(grid, rng, DISTANCE)
    if query is None:  # pragma: no cover
        raise InvalidInputError("no start and goal could be placed on this map")
    return query
