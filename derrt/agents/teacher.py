"""Planning among the agents' capsules: where they will be over the next few steps.

- :class:`Forecast` -- what a robot can know of the agents' next moves: each one's
  last displacement repeated, on a straight line or along its orbit about the
  roundabout's centre. ``simulate(..., forecast=Forecast())`` replans every step
  among the discs the agents sweep along it, RRT* or DeRRT* alike;
- :class:`ForesightPlanner` -- the teacher whose episodes train the per-agent models:
  RRT* among the capsules of the agents' *true* next moves, knowledge no planner has
  at test time.
"""

from __future__ import annotations

import numpy as np

from .. import _validate
from ..exceptions import InvalidInputError
from ..problem import Problem, Status
from ..rrtstar import plan


def capsule_problem(scenario, t: int, x: np.ndarray, ahead: np.ndarray) -> Problem:
    """The problem at time t from x among each agent's swept disc through ``ahead``
    ((h + 1, n, 2) positions, a capsule per agent), seeing the agents as at time t."""
    from shapely.geometry import LineString

    from ..world import World

    p = scenario.problem
    capsules = [LineString(ahead[:, a]).buffer(scenario.agent_radius, 8) for a in range(ahead.shape[1])]
    world = World(p.world.bounds, list(p.world.obstacles) + capsules)
    return Problem(world, x, p.goal, goal_radius=p.goal_radius, robot_radius=p.robot_radius,
                   agents=scenario.observed_agents(t))


class Forecast:
    """The agents' next ``horizon`` positions as their last motion predicts them.

    From what the robot observes at time t (``scenario.observed_agents(t)``: each
    agent's position and last displacement), ``motion``:

    - ``"orbit"``: the last displacement's turn about the roundabout's centre (a static
      part of the map) repeated, at the agent's current distance from it;
    - ``"straight"``: the last displacement repeated (constant velocity).

    No learning and nothing the robot could not see: the capsules are what a planner
    may avoid instead of the agents' current discs.
    """

    MOTIONS = ("orbit", "straight")

    def __init__(self, horizon: int = 6, motion: str = "orbit") -> None:
        self.horizon = _validate.integer("horizon", horizon, minimum=1)
        if motion not in self.MOTIONS:
            raise InvalidInputError(f"motion must be one of {self.MOTIONS}, got {motion!r}")
        self.motion = motion

    def __repr__(self) -> str:
        return f"Forecast(horizon={self.horizon}, motion={self.motion!r})"

    def ahead(self, scenario, t: int) -> np.ndarray:
        """The agents' forecast positions at t, t + 1, ..., t + horizon: (horizon + 1, n, 2)."""
        seen = scenario.observed_agents(t)
        pos, vel = seen[:, :2], seen[:, 2:]
        steps = np.arange(self.horizon + 1, dtype=float)[:, None]
        if self.motion == "straight":
            return pos[None] + steps[..., None] * vel[None]
        rel = pos - scenario.centre
        before = rel - vel
        turn = np.arctan2(before[:, 0] * rel[:, 1] - before[:, 1] * rel[:, 0], (before * rel).sum(axis=1))
        angle = np.arctan2(rel[:, 1], rel[:, 0])[None] + steps * turn[None]
        radius = np.linalg.norm(rel, axis=1)[None]
        return scenario.centre + np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=-1)

    def problem(self, scenario, t: int, x: np.ndarray) -> Problem:
        """The problem at time t from x among the forecast capsules."""
        return capsule_problem(scenario, t, x, self.ahead(scenario, t))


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
        ahead = scenario.tracks[t:min(t + self.horizon, scenario.time_limit) + 1]
        for problem in (capsule_problem(scenario, t, x, ahead), scenario.snapshot(t, x)):
            result = plan(problem, max_samples=samples_per_step, step_size=scenario.step_size, seed=seed)
            if result.status not in (Status.INVALID_START, Status.INVALID_GOAL):
                return result.path
        return np.empty((0, 2))
