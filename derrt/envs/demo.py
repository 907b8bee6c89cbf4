"""Small fixed worlds for the README demo, the CLI and the planner tests."""

from __future__ import annotations

import numpy as np
from shapely.geometry import Point, box

from ..exceptions import InvalidInputError
from ..problem import Problem
from ..world import World
from .scenario import Scenario


def _channel() -> Scenario:
    """The README's example: a wall across a 60x30 map with a 1 m channel through it."""
    world = World([(0.0, 60.0), (0.0, 30.0)], [box(20, 0, 42, 13.5), box(20, 14.5, 42, 30)])
    corners = [(20, 13.5), (20, 14.5), (42, 13.5), (42, 14.5)]
    return Scenario("channel", Problem(world, (5.0, 5.0), (55.0, 25.0), goal_radius=1.5,
                                       landmarks=corners), step_size=6.0)


def _forest() -> Scenario:
    """Fixed random discs ("trees") in a 100x100 square, start and goal in opposite corners."""
    rng = np.random.default_rng(7)
    trees = []
    while len(trees) < 40:
        c = rng.uniform(10, 90, 2)
        if all(np.hypot(*(c - t[0])) > t[1] + 6 for t in trees):
            trees.append((c, rng.uniform(2.0, 5.0)))
    world = World([(0.0, 100.0), (0.0, 100.0)], [Point(*c).buffer(r) for c, r in trees])
    return Scenario("forest", Problem(world, (3.0, 3.0), (97.0, 97.0), goal_radius=2.0,
                                      robot_radius=0.5))


def _maze() -> Scenario:
    """Three staggered walls: the straight line is blocked, the path must zig-zag."""
    walls = [box(20, 0, 24, 75), box(45, 25, 49, 100), box(70, 0, 74, 75)]
    world = World([(0.0, 100.0), (0.0, 100.0)], walls)
    return Scenario("maze", Problem(world, (8.0, 8.0), (92.0, 8.0), goal_radius=3.0,
                                    robot_radius=1.0))


def _empty() -> Scenario:
    """The speed benchmark's problem (and OMPL's reference timing's): an empty 100x100 square."""
    world = World([(0.0, 100.0), (0.0, 100.0)])
    return Scenario("empty", Problem(world, (5.0, 5.0), (95.0, 95.0), goal_radius=5.0),
                    step_size=0.2 * world.diagonal)


DEMOS = {"channel": _channel, "forest": _forest, "maze": _maze, "empty": _empty}


def demo(name: str = "forest") -> Scenario:
    """The built-in demo world called ``name`` (one of :data:`DEMOS`)."""
    try:
        return DEMOS[name]()
    except KeyError:
        raise InvalidInputError(f"unknown demo world {name!r}; valid names are {sorted(DEMOS)!r}") from None
