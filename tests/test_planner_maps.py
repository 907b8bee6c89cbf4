"""Planner quality on fixed 2D maps with fixed seeds, in the spirit of OMPL's 2denvs tests.

Thresholds are stated against an independent reference: the shortest path on a fine
8-connected grid (tests/grid_reference.py). RRT* may beat the grid (grid paths zig-zag)
but never the grid's lower bound on the true optimum; with these sample budgets its
mean cost stays within 10% above the grid path. The seeds are not the ones the
thresholds were chosen on.
"""

import numpy as np
import pytest

import derrt
from derrt.envs import demo

from .grid_reference import GRID_STRETCH, grid_shortest_path
from .helpers import assert_valid_solution

SEEDS = range(100, 108)


def _blob_map() -> derrt.Scenario:
    rng = np.random.default_rng(42)
    grid = np.zeros((40, 60), bool)
    for cy, cx, r in zip(rng.integers(5, 35, 12), rng.integers(8, 52, 12), rng.integers(2, 5, 12)):
        yy, xx = np.ogrid[:40, :60]
        grid |= (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
    grid[:4, :4] = grid[-4:, -4:] = False
    world = derrt.World.from_occupancy(grid, resolution=1.0)
    return derrt.envs.Scenario("blobs", derrt.Problem(world, (1.5, 1.5), (58.5, 38.5), goal_radius=1.5,
                                                      robot_radius=0.3), step_size=8.0)


MAPS = {  # name: (scenario, samples, minimum successes out of 8, grid cell size)
    "channel": (demo("channel"), 3000, 5, 0.25),
    "maze": (demo("maze"), 2000, 8, 0.5),
    "forest": (demo("forest"), 1500, 8, 0.5),
    "blobs": (_blob_map(), 1500, 7, 0.25),
}


@pytest.mark.slow   # 8 plans of 1500-3000 samples per map: 2-6 s each
@pytest.mark.parametrize("name", sorted(MAPS))
def test_success_rate_and_cost_on_fixed_maps(name):
    scenario, samples, min_success, h = MAPS[name]
    problem = scenario.problem
    results = [derrt.plan(problem, max_samples=samples, seed=s, step_size=scenario.step_size)
               for s in SEEDS]
    solved = [r for r in results if r.solved]
    assert len(solved) >= min_success, f"{name}: {len(solved)}/{len(results)} solved"
    grid = grid_shortest_path(problem, h)
    costs = np.array([r.cost for r in solved])
    assert costs.min() >= grid / GRID_STRETCH - 2 * h, (costs.min(), grid)
    assert costs.mean() <= 1.10 * grid, (costs.mean(), grid)
    for r in solved:
        assert_valid_solution(problem, r)
