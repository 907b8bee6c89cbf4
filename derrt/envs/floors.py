"""Procedural office floors where turning matters: a footprint planner's benchmark in SE(2).

Each instance is an occupancy grid at :data:`RESOLUTION` (5 cm cells, metres; row 0 at the
lower y) for a polygon body (:class:`derrt.Footprint`, default :data:`DEFAULT_FOOTPRINT`, a
0.6 m x 0.4 m rectangle). The layout, in cells throughout (every length below is rounded to
whole cells):

- **The floor**: ``W ~ U(8, 14)`` m by ``H ~ U(6, 10)`` m, inside an outer wall
  :data:`OUTER_WALL` (0.2 m) thick. Interior walls are ``t`` thick, 2, 3 or 4 cells
  (0.1-0.2 m), one ``t`` per floor.
- **The corridor**: an L, ``c`` wide, ``c ~ U(a, a + 0.3)`` m with
  ``a = max(0.7, l + 2 margin + 0.06)`` (0.7-1.0 m for the default body). Its horizontal
  arm runs from the left outer wall to the corner, at a height that leaves at least
  :data:`ROOM_MIN` (1.8 m) of rooms below and above it; its vertical arm runs from the
  corner up to the top outer wall, at an x that leaves at least ROOM_MIN of rooms on either
  side. The corridor splits the rest into three blocks: the top left (above the horizontal
  arm, left of the vertical one), the bottom (the full width below the horizontal arm) and
  the right (right of the vertical arm, down to the bottom block's wall).
- **Rooms**: each block is a grid of rooms, ``n = max(1, (E + t) // (p + t))`` along
  each axis for the block's extent ``E`` and a pitch ``p ~ U(2.2, 4.0)`` m, their sizes
  the block's share times ``U(0.9, 1.1)`` (renormalised), so every room is at least
  ROOM_MIN less one cell across; rooms are ``t`` apart (the walls between them).
- **Doors**: two rooms (or a room and one corridor arm; the corner square itself has no
  doors) are neighbours when one wall ``t`` thick separates them along a stretch at least
  the widest door plus 2 x :data:`DOOR_CLEARANCE` (0.15 m) long. The corridor's two arms
  are joined through the corner; every other join is a door, placed uniformly along the
  shared stretch, at least DOOR_CLEARANCE from its ends. Doors follow a random spanning
  tree of the neighbour graph that contains the arms' join, one door from the horizontal
  arm and one from the vertical arm (so both sides of the corner have rooms); with
  probability 1/2 one extra door joins two neighbours on the *same* side. The join of the
  arms is therefore a bridge: every way from a room on the horizontal arm's side to one
  on the vertical arm's side goes round the corner.
- **Door widths** ``d`` in cells, uniform over the whole cells with
  ``w + 2 margin + DOOR_SLACK <= d < min(l, w + DOOR_SPAN)``, each door its own:
  ``w`` is the body's least width (over all directions), ``l`` its extent at right
  angles to that direction (for the default body ``w = 0.4``, ``l = 0.6``, margin 0.018:
  doors of 0.55 m), :data:`DOOR_SLACK` 0.1 m, :data:`DOOR_SPAN` 0.2 m. A body
  passes a door only nearly square to it (never sideways), so it must turn to line up.
  When no whole number of cells fits (a body nearly square, or narrower than a few
  cells' slack), every door is the lower bound, ``ceil((w + 2 margin + DOOR_SLACK) / res)``
  cells: passable, no longer narrower than ``l`` (``metadata["doors_below_length"]`` is
  False then).
- The plan is mirrored in x and/or y (each with probability 1/2), keeping the floor's size.
- **Start and goal**: poses in rooms on opposite sides of the corner (which side the
  start is on: a coin), each room uniform among its side's rooms; the position uniform
  in the room kept ``margin`` + one cell from its walls, the heading uniform in
  ``[-pi, pi)``, redrawn until :meth:`FootprintChecker.state_valid` accepts the body
  there (after 200 draws: the room's centre, where a body within the size limit always
  fits). Goal radius :data:`GOAL_RADIUS` (0.2 m), the default heading tolerance; step
  size :data:`STEP_SIZE` (0.5 m: the doors leave the body centimetres, and shorter steps turn through them).

The body must fit the floor: at most :data:`MAX_BODY` (1.2 m) across its grown disc
(``2 (radius + margin)``), so it can turn within any room. Splits draw from disjoint
random streams (:func:`derrt.envs.splits.split_rng`).
"""

from __future__ import annotations

import math

import numpy as np

from .. import _validate
from ..exceptions import InvalidInputError
from ..footprint import Footprint
from ..footprint_checker import FootprintChecker
from ..problem import Problem
from ..world import World
from .scenario import Scenario
from .splits import split_rng

__all__ = ["DEFAULT_FOOTPRINT", "door_range", "floor"]

RESOLUTION = 0.05
#: The default body (nav2's order): 0.6 m long, 0.4 m wide, about its centre.
DEFAULT_FOOTPRINT = ((0.3, 0.2), (0.3, -0.2), (-0.3, -0.2), (-0.3, 0.2))
SIZE_X = (8.0, 14.0)
SIZE_Y = (6.0, 10.0)
OUTER_WALL = 0.2
#: Interior wall thickness in cells (0.1, 0.15 or 0.2 m).
WALL_CELLS = (2, 3, 4)
CORRIDOR = (0.7, 1.0)
CORRIDOR_SLACK = 0.06
DOOR_SLACK = 0.1
DOOR_SPAN = 0.2
DOOR_CLEARANCE = 0.15
ROOM_MIN = 1.8
ROOM_PITCH = (2.2, 4.0)
MAX_BODY = 1.2
GOAL_RADIUS = 0.2
STEP_SIZE = 0.5
EXTRA_DOOR = 0.5
POSE_TRIES = 200

#: A rectangle of free cells: x0, y0, x1, y1 (half-open, columns and rows).
Rect = tuple[int, int, int, int]


def body_size(footprint: Footprint) -> tuple[float, float]:
    """``(w, l)``: the body's least width over all directions and its extent at right angles
    to that direction (the least width of a convex polygon lies across one of its hull's edges)."""
    import shapely

    hull = np.asarray(shapely.convex_hull(footprint.polygon).exterior.coords)[:-1]
    best = (math.inf, 0.0)
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        e = (b - a) / np.linalg.norm(b - a)
        n = np.array([-e[1], e[0]])
        across, along = hull @ n, hull @ e
        width = float(across.max() - across.min())
        if width < best[0] - 1e-12:
            best = (width, float(along.max() - along.min()))
    return best


def door_range(footprint: Footprint, resolution: float = RESOLUTION) -> tuple[int, int]:
    """The door widths a floor for ``footprint`` draws from, in whole cells ``(lo, hi)``
    inclusive (module docstring: ``w + 2 margin + DOOR_SLACK <= d < min(l, w + DOOR_SPAN)``,
    both ``lo`` when no whole number of cells fits)."""
    w, length = body_size(footprint)
    lo = math.ceil((w + 2.0 * footprint.margin + DOOR_SLACK) / resolution - 1e-9)
    hi = math.ceil(min(length, w + DOOR_SPAN) / resolution - 1e-9) - 1
    return lo, max(lo, hi)


def _body(footprint) -> Footprint:
    fp = Footprint(DEFAULT_FOOTPRINT) if footprint is None else Footprint.parse(footprint)
    if fp.is_disc:
        raise InvalidInputError(f"floor() is for a polygon body that turns, got {fp!r}: a disc looks the same "
                                "at every heading")
    if 2.0 * (fp.radius + fp.margin) > MAX_BODY:
        raise InvalidInputError(f"footprint {fp!r} is {2.0 * (fp.radius + fp.margin):.3g} m across its grown "
                                f"disc; floor() draws rooms for bodies up to {MAX_BODY} m")
    return fp


def _cells(metres: float) -> int:
    return int(round(metres / RESOLUTION))


def _split(rng: np.random.Generator, lo: int, hi: int, wall: int) -> list[tuple[int, int]]:
    """A block's extent [lo, hi) cut into rooms ``wall`` apart (module docstring)."""
    extent = hi - lo
    pitch = _cells(rng.uniform(*ROOM_PITCH))
    n = max(1, (extent + wall) // (pitch + wall))
    share = rng.uniform(0.9, 1.1, n)
    sizes = np.floor((extent - (n - 1) * wall) * share / share.sum()).astype(int)
    sizes[-1] = extent - (n - 1) * wall - sizes[:-1].sum()
    out, x = [], lo
    for s in sizes.tolist():
        out.append((x, x + s))
        x += s + wall
    return out


def _block(rng, x0: int, y0: int, x1: int, y1: int, wall: int) -> list[Rect]:
    return [(a, b, c, d) for b, d in _split(rng, y0, y1, wall) for a, c in _split(rng, x0, x1, wall)]


def _shared(p: Rect, q: Rect, wall: int):
    """Where one wall separates p and q: ``(axis, at, lo, hi)`` (axis 0: a vertical wall at
    columns [at, at + wall), along rows [lo, hi)), or None."""
    for axis in (0, 1):
        a, b = (p, q) if p[axis + 2] <= q[axis] else (q, p)
        if b[axis] - a[axis + 2] == wall:
            o = 1 - axis
            lo, hi = max(p[o], q[o]), min(p[o + 2], q[o + 2])
            return axis, a[axis + 2], lo, hi
    return None


def _find(parent: list[int], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def floor(split: str = "test", seed: int = 0, *, footprint=None) -> Scenario:
    """One office floor (module docstring) for ``footprint`` (a :class:`derrt.Footprint` or
    what :meth:`derrt.Footprint.parse` reads; default :data:`DEFAULT_FOOTPRINT`)."""
    rng = split_rng(split, seed)
    seed = _validate.integer("seed", seed, minimum=0)
    fp = _body(footprint)
    w, length = body_size(fp)
    door_lo, door_hi = door_range(fp)
    clear = _cells(DOOR_CLEARANCE)

    nx, ny = _cells(rng.uniform(*SIZE_X)), _cells(rng.uniform(*SIZE_Y))
    outer, wall = _cells(OUTER_WALL), int(rng.choice(WALL_CELLS))
    c_lo = max(CORRIDOR[0], length + 2.0 * fp.margin + CORRIDOR_SLACK)
    c_lo_cells = math.ceil(c_lo / RESOLUTION - 1e-9)
    c_hi_cells = math.floor((c_lo + CORRIDOR[1] - CORRIDOR[0]) / RESOLUTION + 1e-9)
    corridor = int(rng.integers(c_lo_cells, c_hi_cells + 1))
    room = math.ceil(ROOM_MIN / RESOLUTION)
    # the horizontal arm's lower edge yh and the vertical arm's left edge xc
    yh = int(rng.integers(outer + room + wall, ny - outer - room - wall - corridor + 1))
    xc = int(rng.integers(outer + room + wall, nx - outer - room - wall - corridor + 1))
    arm_h: Rect = (outer, yh, xc, yh + corridor)
    arm_v: Rect = (xc, yh + corridor, xc + corridor, ny - outer)
    corner: Rect = (xc, yh, xc + corridor, yh + corridor)
    rooms = (_block(rng, outer, yh + corridor + wall, xc - wall, ny - outer, wall)              # top left
             + _block(rng, outer, outer, nx - outer, yh - wall, wall)                          # bottom
             + _block(rng, xc + corridor + wall, yh, nx - outer, ny - outer, wall))            # right
    nodes = [arm_h, arm_v] + rooms                     # 0, 1: the corridor's arms; then the rooms

    # mirror the plan (every rectangle), keeping the floor's size
    flip = (bool(rng.random() < 0.5), bool(rng.random() < 0.5))

    def mirrored(r: Rect) -> Rect:
        x0, y0, x1, y1 = r
        if flip[0]:
            x0, x1 = nx - x1, nx - x0
        if flip[1]:
            y0, y1 = ny - y1, ny - y0
        return x0, y0, x1, y1

    nodes, corner = [mirrored(r) for r in nodes], mirrored(corner)

    # the neighbour graph and its random spanning tree (the arms' join, a door from each arm, then Kruskal)
    edges = []
    for i in range(len(nodes)):
        for j in range(max(i + 1, 2), len(nodes)):
            s = _shared(nodes[i], nodes[j], wall)
            if s is not None and s[3] - s[2] >= door_hi + 2 * clear:
                edges.append((i, j, s))
    parent = list(range(len(nodes)))
    tree = []

    def join(e) -> bool:
        a, b = _find(parent, e[0]), _find(parent, e[1])
        if a == b:
            return False
        parent[a] = b
        tree.append(e)
        return True

    parent[0] = 1                                      # the corner: arm_h -- arm_v, no door
    near = [[e for e in edges if e[0] == arm] for arm in (0, 1)]
    first = near[0][int(rng.integers(len(near[0])))]
    join(first)
    second = [e for e in near[1] if e[1] != first[1]]
    join(second[int(rng.integers(len(second)))])
    for k in rng.permutation(len(edges)).tolist():
        join(edges[k])
    if len(tree) != len(nodes) - 2:  # pragma: no cover - the blocks always touch their arms
        raise InvalidInputError(f"floor {split}/{seed}: the rooms are not all connected")

    # the two sides of the corner: the tree's components without the arms' join
    side = _sides(len(nodes), tree)
    doors = list(tree)
    if rng.random() < EXTRA_DOOR:
        spare = [e for e in edges if e not in tree and side[e[0]] == side[e[1]]]
        if spare:
            doors.append(spare[int(rng.integers(len(spare)))])

    grid = np.ones((ny, nx), dtype=bool)
    for x0, y0, x1, y1 in nodes + [corner]:
        grid[y0:y1, x0:x1] = False
    door_widths = []
    for _, _, (axis, at, lo, hi) in doors:
        d = int(rng.integers(door_lo, door_hi + 1))
        start = int(rng.integers(lo + clear, hi - clear - d + 1))
        if axis == 0:
            grid[start:start + d, at:at + wall] = False
        else:
            grid[at:at + wall, start:start + d] = False
        door_widths.append(round(d * RESOLUTION, 6))

    world = World.from_occupancy(grid, resolution=RESOLUTION)
    checker = FootprintChecker(world, fp)
    sides = [[i for i in range(2, len(nodes)) if side[i] == s] for s in (0, 1)]
    if rng.random() < 0.5:
        sides.reverse()
    start_room, goal_room = (s[int(rng.integers(len(s)))] for s in sides)
    start = _pose(rng, nodes[start_room], fp, checker)
    goal = _pose(rng, nodes[goal_room], fp, checker)
    problem = Problem(world, start, goal, goal_radius=GOAL_RADIUS, footprint=fp)

    def metres(r: Rect) -> list[float]:
        return [round(v * RESOLUTION, 6) for v in r]

    meta = {"split": split, "seed": seed, "size_m": [round(nx * RESOLUTION, 6), round(ny * RESOLUTION, 6)],
            "resolution": RESOLUTION, "wall_thickness": round(wall * RESOLUTION, 6), "outer_wall": OUTER_WALL,
            "rooms": len(rooms), "room_rects": [metres(r) for r in nodes[2:]],
            "corridor_arms": [metres(nodes[0]), metres(nodes[1])], "corridor_corner": metres(corner),
            "corridor_width": round(corridor * RESOLUTION, 6), "corner_corridor": True,
            "doors": len(doors), "extra_doors": len(doors) - len(tree), "door_widths": door_widths,
            "door_range": [round(door_lo * RESOLUTION, 6), round(door_hi * RESOLUTION, 6)],
            "doors_below_length": door_hi * RESOLUTION < length,
            "body_width": round(w, 6), "body_length": round(length, 6), "margin": fp.margin,
            "start_room": start_room - 2, "goal_room": goal_room - 2,
            "route_doors": _route_doors(len(nodes), tree, start_room, goal_room), "mirrored": list(flip)}
    return Scenario(f"floor/{split}/{seed}", problem, step_size=STEP_SIZE, metadata=meta)


def _sides(n: int, tree) -> list[int]:
    """For each node, which side of the corner it is on: 0 with the horizontal arm (node 0),
    1 with the vertical one (node 1), through the tree's doors."""
    adj: list[list[int]] = [[] for _ in range(n)]
    for i, j, _ in tree:
        adj[i].append(j)
        adj[j].append(i)
    side = [-1] * n
    for s in (0, 1):
        stack, side[s] = [s], s
        while stack:
            for j in adj[stack.pop()]:
                if side[j] < 0:
                    side[j] = s
                    stack.append(j)
    return side


def _route_doors(n: int, tree, a: int, b: int) -> int:
    """Doors on the tree's way from node a to node b (the arms' join is no door)."""
    adj: list[list[int]] = [[] for _ in range(n)]
    for i, j, _ in list(tree) + [(0, 1, None)]:
        adj[i].append(j)
        adj[j].append(i)
    prev = {a: a}
    stack = [a]
    while stack:
        i = stack.pop()
        for j in adj[i]:
            if j not in prev:
                prev[j] = i
                stack.append(j)
    doors, i = 0, b
    while i != a:
        doors += {prev[i], i} != {0, 1}
        i = prev[i]
    return doors


def _pose(rng: np.random.Generator, r: Rect, fp: Footprint, checker: FootprintChecker) -> list[float]:
    """A pose in room r where the body fits (module docstring)."""
    inset = fp.margin + RESOLUTION
    x0, y0, x1, y1 = (v * RESOLUTION for v in r)
    for _ in range(POSE_TRIES):
        pose = [rng.uniform(x0 + inset, x1 - inset), rng.uniform(y0 + inset, y1 - inset),
                rng.uniform(-math.pi, math.pi)]
        if checker.state_valid(np.array(pose)):
            return pose
    pose = [(x0 + x1) / 2, (y0 + y1) / 2, rng.uniform(-math.pi, math.pi)]  # pragma: no cover
    if not checker.state_valid(np.array(pose)):  # pragma: no cover
        raise InvalidInputError(f"no pose in room {r} fits {fp!r}")
    return pose  # pragma: no cover
