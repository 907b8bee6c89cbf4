"""The multi-agent roundabout: swap sides of a central obstacle among moving agents.

A 100x100 map with a disc obstacle placed at random near the centre. ``n_agents``
other agents -- discs -- circle it counter-clockwise, each at its own radius and
speed, and drift a little over time: their angular speed and orbit radius follow
small bounded random walks (they never turn clockwise). The robot, a disc too, starts
on one side of the obstacle and must reach the diametrically opposite point (a
position swap through the traffic) within ``time_limit`` steps.

Agents' motions are fixed in advance (``tracks``: positions at every time step, one
step apart in time; between steps each agent moves on the straight segment), so an
episode is reproducible and the same instance can be replayed for every planner.
Train, test and val instances come from disjoint seed streams.

Calibration, on plain RRT* alone and on val seeds 1000-1023 only (24 episodes per
agent count, 100 samples per replanning step): the agents' radius (2.5), speeds
(1.0-2.5 units per step) and orbit band (within 20 of the obstacle) were picked
among four settings so that RRT*'s success, 0.71 / 0.42 / 0.33 / 0.21 for 2 / 4 / 6 / 8
agents, lies near the paper's 0.82 / 0.68 / 0.22 / 0.26. The first setting tried
(radius 1.5, speeds 0.6-1.6, band 28) gave 0.96 / 0.96 / 0.75 / 0.58, far easier
than the paper's roundabout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.geometry import Point

from .. import _validate
from ..exceptions import InvalidInputError
from ..problem import Problem
from ..world import World
from .splits import split_rng

SIZE = 100.0
ROBOT_RADIUS = 1.0
AGENT_RADIUS = 2.5
GOAL_RADIUS = 2.0
ROBOT_SPEED = 2.0        # the most the robot moves per time step
STEP_SIZE = 6.0          # the planner's steering range when replanning
TIME_LIMIT = 120         # time steps per episode
SPEED = (1.0, 2.5)       # agents' speeds along their orbits, units per step
BAND = 20.0              # agents' orbits lie within this of the obstacle's edge


@dataclass(frozen=True)
class Roundabout:
    """One instance: the static problem, the agents' tracks and the episode's rules."""

    name: str
    problem: Problem                 # map + central obstacle, start, goal, robot radius
    centre: np.ndarray               # the obstacle's centre (2,)
    obstacle_radius: float
    tracks: np.ndarray               # (time_limit + 1, n_agents, 2) agent positions per step
    before: np.ndarray | None = None  # (n_agents, 2) positions one step before t = 0 (their undrifted orbits)
    agent_radius: float = AGENT_RADIUS
    robot_speed: float = ROBOT_SPEED
    step_size: float = STEP_SIZE
    metadata: dict | None = None

    @property
    def n_agents(self) -> int:
        return self.tracks.shape[1]

    @property
    def time_limit(self) -> int:
        return self.tracks.shape[0] - 1

    def _time(self, t: int) -> int:
        """A time step of this episode, 0..time_limit (a negative index would wrap round)."""
        t = _validate.integer("t", t, minimum=0)
        if t > self.time_limit:
            raise InvalidInputError(f"t must be <= the time limit {self.time_limit}, got {t}")
        return t

    def observed_agents(self, t: int) -> np.ndarray:
        """(n_agents, 4): what the robot sees at time t -- each agent's position and its
        last displacement (the step from t - 1 to t; at t = 0 from ``before``, where it
        was on its orbit a step earlier). Nothing after t enters."""
        t = self._time(t)
        if t > 0:
            before = self.tracks[t - 1]
        else:
            before = self.before if self.before is not None else self.tracks[0]   # unknown: standing
        return np.hstack([self.tracks[t], self.tracks[t] - before])

    def snapshot(self, t: int, position=None) -> Problem:
        """The problem the robot replans at time t from ``position`` (default: the start):
        the agents drawn as discs where they are, and ``observed_agents(t)``."""
        t = self._time(t)
        p = self.problem
        world = World(p.world.bounds, list(p.world.obstacles)
                      + [Point(*a).buffer(self.agent_radius, 16) for a in self.tracks[t]])
        return Problem(world, p.start if position is None else position, p.goal, goal_radius=p.goal_radius,
                       robot_radius=p.robot_radius, agents=self.observed_agents(t))


def roundabout(n_agents: int = 4, split: str = "test", seed: int = 0, *,
               time_limit: int = TIME_LIMIT) -> Roundabout:
    """One roundabout instance with ``n_agents`` other agents."""
    n_agents = _validate.integer("n_agents", n_agents, minimum=0)
    time_limit = _validate.integer("time_limit", time_limit, minimum=1)
    rng = split_rng(split, seed)
    centre = np.array([SIZE / 2, SIZE / 2]) + rng.uniform(-8.0, 8.0, 2)
    r_obs = float(rng.uniform(8.0, 12.0))
    world = World([(0.0, SIZE), (0.0, SIZE)], [Point(*centre).buffer(r_obs, 64)])
    # the robot swaps sides: start and goal diametrically opposite, well clear of the obstacle
    phi = float(rng.uniform(0.0, 2.0 * np.pi))
    d = float(rng.uniform(r_obs + 14.0, r_obs + 22.0))
    way = np.array([np.cos(phi), np.sin(phi)])
    start, goal = centre - d * way, centre + d * way
    problem = Problem(world, start, goal, goal_radius=GOAL_RADIUS, robot_radius=ROBOT_RADIUS)
    tracks, before = _agent_tracks(rng, n_agents, centre, r_obs, time_limit, start)
    meta = {"split": split, "seed": seed, "n_agents": n_agents}
    return Roundabout(f"roundabout/{n_agents}/{split}/{seed}", problem, centre, r_obs, tracks, before,
                      agent_radius=AGENT_RADIUS, metadata=meta)


def _agent_tracks(rng: np.random.Generator, n: int, centre: np.ndarray, r_obs: float, steps: int,
                  start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Counter-clockwise orbits with bounded random drift of angular speed and radius;
    no agent starts within 8 units of the robot. Also returns where each agent was a
    step before t = 0 on its starting orbit (no drift: nothing drawn after t = 0)."""
    r_min, r_max = r_obs + AGENT_RADIUS + 2.0, r_obs + BAND
    radius = rng.uniform(r_min + 1.0, r_max - 1.0, n)
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    for i in range(n):
        while np.hypot(*(centre + radius[i] * np.array([np.cos(angle[i]), np.sin(angle[i])]) - start)) < 8.0:
            angle[i] = rng.uniform(0.0, 2.0 * np.pi)
    speed = rng.uniform(*SPEED, n)                    # units per step along the orbit
    omega = speed / radius
    before = centre + radius[:, None] * np.column_stack([np.cos(angle - omega), np.sin(angle - omega)])
    out = np.empty((steps + 1, n, 2))
    for t in range(steps + 1):
        out[t] = centre + radius[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
        # drift: angular speed stays positive (counter-clockwise) and within 0.5-1.5x its start
        omega = np.clip(omega * np.exp(rng.normal(0.0, 0.05, n)), 0.5 * speed / radius, 1.5 * speed / radius)
        radius = np.clip(radius + rng.normal(0.0, 0.15, n), r_min, r_max)
        angle = angle + omega
    return out, before
