"""The bug trap of the paper's bug-trap experiment: a walled chamber whose only exit is a channel pointing inward.

Our own parametric trap from the nominal dimensions of OMPL's bug trap (whose mesh
may not be redistributed). World units; a 110x110 map (bounds +-55) inside a frame
wall 5 thick. The trap before its transform: an outer square [-20, 20]^2 with walls
3 thick, open on the +x side where a channel y in [-3, 3] runs from x = 3 to x = 20
between two arms ([3, 20] x [3, 6] and [3, 20] x [-6, -3]). Beside the channel the
chamber has two dead-end pockets (x > 3 above and below the arms).

Each instance rotates the trap by a uniform angle and translates it uniformly while
it stays inside the frame (``scale`` resizes it, for checking that a model
generalises to traps a little larger or smaller than it was trained on). The start
is uniform in the chamber (the channel excluded), at least 1 unit clear of every
wall; the goal is uniform in the free space outside the trap, at least 2 units clear
of the trap and the frame. ``bug_trap("default")`` is the untransformed trap with
the start in the lower pocket at (7.02, -12.0) and the goal at (-36.98, -10.0).

Train, test and val instances come from disjoint seed streams (:mod:`.splits`). The
observer of a learned model sees the world as a raster of one cell per unit (110x110,
:class:`derrt.observers.LocalPatch`).
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import box

from .. import _validate
from ..exceptions import InvalidInputError
from ..problem import Problem
from ..world import World
from .scenario import Scenario
from .splits import SPLITS, split_rng

HALF = 55.0             # the map is [-HALF, HALF]^2
FRAME = 5.0             # frame wall thickness
STEP_SIZE = 4.0
GOAL_RADIUS = 2.0
START_CLEARANCE = 1.0
GOAL_CLEARANCE = 2.0
DEFAULT_START = (7.02, -12.0)
DEFAULT_GOAL = (-36.98, -10.0)


def trap_walls(scale: float = 1.0) -> list:
    """The trap's wall rectangles before rotation and translation."""
    s = scale
    rects = [(-20, 17, 20, 20), (-20, -20, 20, -17), (-20, -17, -17, 17),    # top, bottom, back
             (17, 6, 20, 17), (17, -17, 20, -6),                              # front wall beside the arms
             (3, 3, 20, 6), (3, -6, 20, -3)]                                  # the arms around the channel
    return [box(s * x0, s * y0, s * x1, s * y1) for x0, y0, x1, y1 in rects]


def _frame() -> list:
    h, f = HALF, FRAME
    return [box(-h, -h, h, -h + f), box(-h, h - f, h, h), box(-h, -h + f, -h + f, h - f),
            box(h - f, -h + f, h, h - f)]


def _chamber(scale: float):
    """Where a start may lie: the chamber without the channel, 1 unit clear of the walls."""
    s = scale
    inner = box(-17 * s, -17 * s, 17 * s, 17 * s)
    channel = box(3 * s, -3 * s, 20 * s, 3 * s)
    free = inner.difference(shapely.union_all(trap_walls(s))).difference(channel)
    return free.buffer(-START_CLEARANCE)


def _uniform_in(geom, rng: np.random.Generator) -> tuple[float, float]:
    x0, y0, x1, y1 = geom.bounds
    shapely.prepare(geom)
    while True:
        p = rng.uniform((x0, y0), (x1, y1))
        if shapely.contains_xy(geom, *p):
            return float(p[0]), float(p[1])


def bug_trap(split: str = "test", seed: int = 0, *, scale: float = 1.0) -> Scenario:
    """One bug-trap instance (``split="default"``: the untransformed trap described above)."""
    scale = _validate.real("scale", scale, minimum=0.5)
    if scale > 1.4:
        raise InvalidInputError(f"scale must be <= 1.4 for the trap to fit the frame, got {scale}")
    if split == "default":
        _validate.integer("seed", seed, minimum=0)
        if scale != 1.0:
            raise InvalidInputError(f"the default instance is the nominal trap; scale must be 1.0, got {scale}")
        angle, shift = 0.0, (0.0, 0.0)
        start, goal = DEFAULT_START, DEFAULT_GOAL
    else:
        if split not in SPLITS:
            raise InvalidInputError(f"unknown split {split!r}; valid splits are {sorted(SPLITS) + ['default']!r}")
        rng = split_rng(split, seed)
        angle = float(rng.uniform(0.0, 360.0))
        reach = 20.0 * scale * np.sqrt(2.0)               # the trap's circumradius
        room = HALF - FRAME - reach - GOAL_CLEARANCE - 4.0  # leave a way around it
        shift = tuple(float(v) for v in rng.uniform(-room, room, 2))
    walls = [affinity.translate(affinity.rotate(w, angle, origin=(0, 0)), *shift) for w in trap_walls(scale)]
    world = World([(-HALF, HALF), (-HALF, HALF)], _frame() + walls)
    if split != "default":
        chamber = affinity.translate(affinity.rotate(_chamber(scale), angle, origin=(0, 0)), *shift)
        outer = affinity.translate(affinity.rotate(box(-20 * scale, -20 * scale, 20 * scale, 20 * scale),
                                                   angle, origin=(0, 0)), *shift)
        inside_frame = box(-HALF + FRAME, -HALF + FRAME, HALF - FRAME, HALF - FRAME)
        outside = inside_frame.buffer(-GOAL_CLEARANCE).difference(outer.buffer(GOAL_CLEARANCE))
        start = _uniform_in(chamber, rng)
        goal = _uniform_in(outside, rng)
    problem = Problem(world, start, goal, goal_radius=GOAL_RADIUS)
    meta = {"split": split, "seed": seed, "angle_deg": angle, "shift": list(shift), "scale": scale}
    return Scenario(f"bug_trap/{split}/{seed}", problem, step_size=STEP_SIZE, metadata=meta)
