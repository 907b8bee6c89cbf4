"""The long narrow passage of the paper's Table I: a wall across the map with one horizontal channel.

train: a 30x30 map, channel width ~U(1.0, 1.5), length ~U(7, 26), centred
horizontally, centre height uniform over the map (1 m from the borders). test: a
60x30 map with narrower and longer channels, width ~U(0.2, 0.35), length ~U(26, 40):
different sizes *and* a different distribution, so a model cannot memorise the
training maps.

The test distribution was fixed on plain RRT* alone, before any learned planner was
run, so that RRT* lands near the paper's 3-5% at 600 samples: on calibration seeds
10000-10299 (never used for results) it solved 4.7% +- 1.2% (goal bias 0.05, point
robot). Narrower channels mattered most; channel length little below ~26 m. Start uniform left
of the wall, goal uniform right of it, both at least 1 m clear of it. Goal radius 1.5,
step size 6. The channel's four corners travel as the problem's landmarks, in this order:
entrance lower, entrance upper, exit lower, exit upper.

Train and test instances come from disjoint seed streams: the split is part of the
seed sequence, so ``narrow_passage("train", 3)`` and ``narrow_passage("test", 3)``
share no random draws.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.geometry import box

from ..problem import Problem
from ..world import World
from .scenario import Scenario
from .splits import split_rng

STEP_SIZE = 6.0
GOAL_RADIUS = 1.5
CLEARANCE = 1.0  # start and goal keep at least this far from the wall


@dataclass(frozen=True)
class PassageSpec:
    """The distribution one split draws from."""

    width: float              # map size (x)
    height: float             # map size (y)
    channel_width: tuple[float, float]
    channel_length: tuple[float, float]


SPECS = {
    "train": PassageSpec(30.0, 30.0, (1.0, 1.5), (7.0, 26.0)),
    "test": PassageSpec(60.0, 30.0, (0.2, 0.35), (26.0, 40.0)),
    # the test distribution on its own seed stream: for choosing DeRRT*'s settings
    # without ever looking at the test instances
    "val": PassageSpec(60.0, 30.0, (0.2, 0.35), (26.0, 40.0)),
}


def narrow_passage(split: str = "test", seed: int = 0, *, spec: PassageSpec | None = None) -> Scenario:
    """One narrow-passage instance; ``spec`` overrides the split's distribution."""
    rng = split_rng(split, seed)
    s = spec or SPECS[split]
    w = float(rng.uniform(*s.channel_width))
    length = float(rng.uniform(*s.channel_length))
    y_mid = float(rng.uniform(w / 2 + 1.0, s.height - w / 2 - 1.0))
    x0 = (s.width - length) / 2
    x1 = x0 + length
    y_lo, y_hi = y_mid - w / 2, y_mid + w / 2
    world = World([(0.0, s.width), (0.0, s.height)],
                  [box(x0, 0.0, x1, y_lo), box(x0, y_hi, x1, s.height)])
    start = (rng.uniform(0.0, x0 - CLEARANCE), rng.uniform(0.0, s.height))
    goal = (rng.uniform(x1 + CLEARANCE, s.width), rng.uniform(0.0, s.height))
    corners = np.array([(x0, y_lo), (x0, y_hi), (x1, y_lo), (x1, y_hi)])
    problem = Problem(world, start, goal, goal_radius=GOAL_RADIUS, landmarks=corners)
    meta = {"split": split, "seed": seed, "channel_width": w, "channel_length": length,
            "channel_y": y_mid}
    return Scenario(f"narrow_passage/{split}/{seed}", problem, step_size=STEP_SIZE, metadata=meta)
