"""The teacher whose episodes train the per-agent models: RRT* that knows the agents' next moves."""

from __future__ import annotations

import numpy as np

from .. import _validate
from ..problem import Status
from ..rrtstar import plan


class ForesightPlanner:
    """A privileged planner for demonstrations: RRT* that knows the agents' next moves.

    At time t it plans among the agents' *swept* discs over the next ``horizon``
    time steps of their true tracks (a capsule per agent), so its plans stay out of
    where the agents are about to be -- knowledge no planner at test time has. It
    is the teacher whose successful episodes train the per-agent models
    (:func:`derrt.traces.collect_episode_traces`), which then see only the agents'
    current positions and velocities. Where the capsules cover the robot or its
    goal it falls back to the plain snapshot, and waits if that is blocked too.
    """

    def __init__(self, horizon: int = 6) -> None:
        self.horizon = _validate.integer("horizon", horizon, minimum=1)

    def __call__(self, scenario, t: int, x: np.ndarray, samples_per_step: int, seed: int) -> np.ndarray:
        from shapely.geometry import LineString

        from ..problem import Problem
        from ..world import World

        p = scenario.problem
        ahead = scenario.tracks[t:min(t + self.horizon, scenario.time_limit) + 1]
        capsules = [LineString(ahead[:, a]).buffer(scenario.agent_radius, 8) for a in range(scenario.n_agents)]
        world = World(p.world.bounds, list(p.world.obstacles) + capsules)
        for problem in (Problem(world, x, p.goal, goal_radius=p.goal_radius, robot_radius=p.robot_radius),
                        scenario.snapshot(t, x)):
            result = plan(problem, max_samples=samples_per_step, step_size=scenario.step_size, seed=seed)
            if result.status not in (Status.INVALID_START, Status.INVALID_GOAL):
                return result.path
        return np.empty((0, 2))
