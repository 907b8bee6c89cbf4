"""Planning among moving agents: replan every time step, move one bounded step.

``simulate(scenario)`` runs one episode of a :class:`derrt.envs.roundabout.Roundabout`.
At every time step the robot plans from where it is with ``samples_per_step``
samples, seeing the other agents as a *static snapshot* (discs at their current
positions, as the plain RRT* baseline of the paper does; with ``forecast=`` the discs
they sweep over their forecast next moves, :class:`derrt.agents.Forecast`), and moves at most
``scenario.robot_speed`` along the plan. Between two time steps the robot and every
agent move on straight segments; a collision is any overlap at any instant of that
motion (:func:`derrt.collision.swept_contact`), not only at the end points, and touching the static
obstacle is checked by the collision checker on the robot's motion.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..collision import make_checker, swept_contact
from ..exceptions import InvalidInputError, InvalidTypeError
from ..problem import Status
from ..rrtstar import plan
from ..steering import ModelSteer


@dataclass(frozen=True)
class Episode:
    """How one episode ended (``outcome``: "success", "collision" or "timeout")."""

    outcome: str
    path: np.ndarray            # (steps + 1, 2): the robot's position at every time step
    steps: int                  # time steps taken
    planning_time_s: float      # wall-clock time spent planning, all steps
    collided_with: str | None = None   # "obstacle" or "agent i"
    samples: int = 0            # planner iterations, all steps (a custom planner's are not counted)
    steer_time_s: float = 0.0   # of planning_time_s, spent in DeRRT*'s steer
    loop_time_s: float = 0.0    # of planning_time_s, in the planners' loops (Stats.time_s), all steps

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.path, axis=0), axis=1).sum())


def advance_along(path: np.ndarray, distance: float) -> np.ndarray:
    """The point ``distance`` along the polyline ``path`` from its start (its end if shorter)."""
    for a, b in zip(path[:-1], path[1:]):
        seg = float(np.linalg.norm(b - a))
        if seg >= distance:
            return a + (b - a) * (distance / seg) if seg > 0 else a.copy()
        distance -= seg
    return path[-1].copy()


def _checked_plan(path, x: np.ndarray, t: int) -> np.ndarray:
    """A planner's output: an (m, 2) path from x (or empty, to wait)."""
    try:
        path = np.asarray(path, dtype=float)
    except (TypeError, ValueError):
        raise InvalidTypeError(f"the planner must return an (m, 2) array, got {type(path).__name__}") from None
    if path.size == 0:
        return np.empty((0, 2))
    if path.ndim != 2 or path.shape[1] != 2 or not np.isfinite(path).all():
        raise InvalidInputError(f"the planner must return a finite (m, 2) path, got shape {path.shape} at t = {t}")
    if not np.allclose(path[0], x, atol=1e-9):
        raise InvalidInputError(f"the planner's path starts at {path[0].tolist()}, not at the robot's "
                                f"position {x.tolist()} (t = {t})")
    return path


def simulate(scenario, model=None, samples_per_step: int = 100, *, seed: int = 0, k: int | None = None,
             classic_weight: float | None = None, mode: str | None = None, planner=None,
             time_limit_per_step: float | None = None, start_time: int = 0, position=None,
             forecast=None) -> Episode:
    """Run one episode: replan with ``samples_per_step`` samples at every time step.

    ``model`` (optional) steers each replanning with DeRRT* (``k`` candidates, the
    classic steer mixed in with ``classic_weight``, the steer ``mode``; each left as
    ``None`` comes from the model's carried settings, see
    :class:`derrt.steering.ModelSteer`); without it the robot replans with RRT* at the
    scenario's step size.
    ``planner`` replaces the planning step outright: ``planner(scenario, t, x,
    samples_per_step, seed) -> path`` (an (m, 2) array from x; empty to wait), e.g.
    :func:`derrt.agents.joint_planner`. ``time_limit_per_step`` (seconds) also stops each
    replanning's loop at that time (``plan(time_limit=...)``), for comparisons at equal
    wall-clock time; the episode is then no longer deterministic. Deterministic for a
    given ``seed`` otherwise.
    ``forecast`` (a :class:`derrt.agents.Forecast`) makes every replanning, RRT*'s or
    DeRRT*'s, plan among the discs the agents sweep over their forecast next moves
    instead of their current discs; where those cover the robot or its goal, the
    plain snapshot. ``start_time`` and ``position`` resume an episode from time step ``start_time`` with
    the robot at ``position`` (default: the start), so a planner can take over from
    where another left the robot (:func:`derrt.dagger.dagger_traces`); the returned
    path starts there and ``steps`` counts the steps from there.
    """
    from ..envs.roundabout import Roundabout

    if not isinstance(scenario, Roundabout):
        raise InvalidTypeError(
            f"scenario must be a derrt.envs.roundabout.Roundabout, got {type(scenario).__name__}")
    samples_per_step = _validate.integer("samples_per_step", samples_per_step, minimum=1)
    seed = _validate.integer("seed", seed, minimum=0)
    _validate.real("time_limit_per_step", time_limit_per_step, minimum=0.0, strict=True, allow_none=True)
    if planner is not None and model is not None:
        raise InvalidInputError("pass either model= or planner=, not both")
    if forecast is not None:
        from .teacher import Forecast

        if not isinstance(forecast, Forecast):
            raise InvalidTypeError(f"forecast must be a derrt.agents.Forecast, got {type(forecast).__name__}")
        if planner is not None:
            raise InvalidInputError("forecast= shapes the planning step that planner= replaces: pass one of them")
    if model is None and (k, classic_weight, mode) != (None, None, None):
        raise InvalidInputError("k, classic_weight and mode configure a model's steer: pass model= too")
    start_time = _validate.integer("start_time", start_time, minimum=0)
    if start_time >= scenario.time_limit:
        raise InvalidInputError(f"start_time must be < the time limit {scenario.time_limit}, got {start_time}")
    steer = None if model is None else ModelSteer(model, k=k, classic_weight=classic_weight, mode=mode)
    step = scenario.step_size if steer is None else None   # None: the model's carried step
    p = scenario.problem
    static = make_checker(p.world, p.robot_radius)
    reach = p.robot_radius + scenario.agent_radius
    x = p.start.copy() if position is None else _validate.point("position", position, 2)
    if position is not None and not static.state_valid(x):
        raise InvalidInputError(f"position {x.tolist()} is not collision-free among the static obstacles")
    path = [x.copy()]
    spent = steered = looped = 0.0
    samples = 0

    def end(outcome: str, steps: int, positions: list, collided_with: str | None = None) -> Episode:
        return Episode(outcome, np.array(positions), steps, spent, collided_with, samples, steered, looped)

    for t in range(start_time, scenario.time_limit):
        agents = scenario.tracks[t]
        t0 = time.perf_counter()
        if planner is not None:
            plan_path = _checked_plan(planner(scenario, t, x, samples_per_step, seed * 100_003 + t), x, t)
        else:
            problem = scenario.snapshot(t, x) if forecast is None else forecast.problem(scenario, t, x)
            result = plan(problem, steer=steer, max_samples=samples_per_step,
                          step_size=step, seed=seed * 100_003 + t, time_limit=time_limit_per_step)
            if forecast is not None and result.status in (Status.INVALID_START, Status.INVALID_GOAL):
                result = plan(scenario.snapshot(t, x), steer=steer, max_samples=samples_per_step,
                              step_size=step, seed=seed * 100_003 + t, time_limit=time_limit_per_step)
            samples += result.stats.samples
            steered += result.stats.steer_time_s
            looped += result.stats.time_s
            invalid = result.status in (Status.INVALID_START, Status.INVALID_GOAL)
            plan_path = np.empty((0, 2)) if invalid else result.path
        spent += time.perf_counter() - t0
        # nowhere to go in this snapshot (its start or goal is blocked): wait
        x_next = x.copy() if len(plan_path) < 2 else advance_along(plan_path, scenario.robot_speed)
        if not static.motion_valid(x, x_next):
            return end("collision", t + 1 - start_time, path + [x_next], "obstacle")
        hit = swept_contact(x, x_next, agents, scenario.tracks[t + 1], reach)
        if hit.any():
            return end("collision", t + 1 - start_time, path + [x_next], f"agent {int(hit.argmax())}")
        x = x_next
        path.append(x.copy())
        if p.in_goal(x[None])[0]:
            return end("success", t + 1 - start_time, path)
    return end("timeout", scenario.time_limit - start_time, path)
