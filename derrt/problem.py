"""What to plan (``Problem``) and what planning produced (``PlanResult``)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from . import _validate
from .exceptions import InvalidInputError, InvalidTypeError
from .footprint import Footprint
from .spaces import SE2, RealVector, StateSpace, wrap_angle
from .tree import TreeSnapshot
from .world import World


class Status(enum.Enum):
    """How a plan ended. A failed plan is a status, never an exception (as in OMPL)."""

    EXACT = "exact"                  # a tree node lies inside the goal region
    APPROXIMATE = "approximate"      # no node reached it; the path ends nearest the goal
    INVALID_START = "invalid start"  # the start state is in collision
    INVALID_GOAL = "invalid goal"    # the goal state is in collision


#: Default goal radius as a fraction of the world's diagonal: the goal ball scales with the
#: world, as the default steering range does (0.2 of the diagonal), so a map in metres and
#: the same map in cells get the same goal region.
GOAL_FRACTION = 0.01
#: Default heading tolerance of an SE(2) goal region (radians): within 15 degrees of the goal's heading.
HEADING_TOLERANCE = math.pi / 12


class Problem:
    """A world, a start, a goal region (a ball) and the robot's body.

    ``goal_radius=None`` is :data:`GOAL_FRACTION` of the world's diagonal (a world-relative
    default, like the steering range's); every length here is in the world's units. The
    goal is the whole ball (OMPL's goal region): a plan is solved by any node inside it,
    so the centre itself may lie in an obstacle.

    ``landmarks`` is an optional (m, 2) array of points observers may use (for a
    narrow passage: its four corners, entrance lower, entrance upper, exit lower,
    exit upper). ``agents`` is an optional (n, 4) array of other agents' positions
    and velocities ``(x, y, vx, vy)`` at planning time (velocity: displacement per
    time step) for observers that watch them (:class:`derrt.observers.Agents`); the
    planner itself never reads it -- agents are obstacles only where the world draws
    them.

    ``footprint`` is the robot's body (:class:`derrt.Footprint`, or what
    :meth:`derrt.Footprint.parse` reads: nav2's vertex list, a radius). A polygon makes the
    problem one in SE(2) (:attr:`space`): ``start`` and ``goal`` are poses ``(x, y, heading)``
    (radians, wrapped to ``[-pi, pi)``), a path's rows are poses, and the goal region is the
    poses within ``goal_radius`` of the goal's position *and* within ``heading_tolerance``
    (default :data:`HEADING_TOLERANCE`) of its heading. A disc footprint is ``robot_radius``:
    a point problem in the plane, exactly as before.
    """

    def __init__(self, world: World, start, goal, goal_radius: float | None = None,
                 robot_radius: float = 0.0, landmarks=None, agents=None, footprint=None,
                 heading_tolerance: float | None = None) -> None:
        if not isinstance(world, World):
            raise InvalidTypeError(f"world must be a derrt.World, got {type(world).__name__}")
        self.world = world
        robot_radius = _validate.real("robot_radius", robot_radius, minimum=0.0)
        self.footprint = None if footprint is None else Footprint.parse(footprint)
        if self.footprint is not None:
            if robot_radius != 0.0:
                raise InvalidInputError(f"give the robot's body as footprint= or as robot_radius=, not both "
                                        f"(got robot_radius={robot_radius} and footprint={self.footprint!r})")
            if self.footprint.is_disc:
                robot_radius = self.footprint.radius
            elif world.dim != 2:
                raise InvalidInputError(f"a polygon footprint moves in a 2-D world, this one has dimension "
                                        f"{world.dim}")
        self.space: StateSpace = SE2(world.low, world.high) if self.turns else RealVector(world.low, world.high)
        dim, what = (3, "a pose (x, y, heading)") if self.turns else (world.dim, None)
        self.start = self.space.normalise(_point("start", start, dim, what))
        self.goal = self.space.normalise(_point("goal", goal, dim, what))
        for name, p in (("start", self.start), ("goal", self.goal)):
            if not world.in_bounds(p[None, :world.dim])[0]:
                raise InvalidInputError(
                    f"{name} {p.tolist()} is outside the world bounds {world.bounds.tolist()}")
        if goal_radius is None:
            goal_radius = GOAL_FRACTION * world.diagonal
        self.goal_radius = _validate.real("goal_radius", goal_radius, minimum=0.0)
        self.robot_radius = robot_radius
        if heading_tolerance is not None and not self.turns:
            raise InvalidInputError(f"heading_tolerance={heading_tolerance!r} needs a polygon footprint: a point "
                                    "or a disc has no heading")
        if self.turns:
            tol = HEADING_TOLERANCE if heading_tolerance is None else heading_tolerance
            self.heading_tolerance = _validate.real("heading_tolerance", tol, minimum=0.0, strict=True)
            # the goal test as one number: the heading's error, scaled so that the tolerance
            # counts as the radius (goal_gap_sq)
            self._heading_scale = (self.goal_radius if self.goal_radius > 0 else 1.0) / self.heading_tolerance
        else:
            self.heading_tolerance = None
        self.landmarks = None if landmarks is None else _check_landmarks(landmarks, 2 if self.turns else world.dim)
        self.agents = None if agents is None else _check_agents(agents)

    @property
    def turns(self) -> bool:
        """Whether the robot has a heading: a polygon footprint (the problem is in SE(2))."""
        return self.footprint is not None and not self.footprint.is_disc

    #: How many leading coordinates the goal region constrains (None: all of them); a
    #: joint-space problem (:class:`derrt.agents.JointProblem`) constrains the robot's only.
    goal_coordinates: int | None = None

    @property
    def dim(self) -> int:
        """Coordinates per state: the world's dimension, or 3 for a pose in SE(2)."""
        return self.space.dim

    @property
    def goal_radius_sq(self) -> float:
        """The goal radius squared (inf for a radius beyond 1e154: then everything is goal)."""
        with np.errstate(over="ignore"):
            return float(np.square(self.goal_radius))

    def goal_gap_sq(self, x: np.ndarray) -> float:
        """The squared distance from one state to the goal's centre, over the coordinates the
        goal constrains: the planner's per-node goal test is ``goal_gap_sq(x) <= goal_radius_sq``.
        In SE(2) it is the larger of the position's squared distance and the heading's error
        squared, scaled by ``goal_radius / heading_tolerance``: inside both tolerances exactly
        when it is at most ``goal_radius_sq``."""
        if self.heading_tolerance is not None:
            dx, dy, dh = (x - self.goal).tolist()
            turn = ((dh + math.pi) % (2.0 * math.pi) - math.pi) * self._heading_scale
            return max(dx * dx + dy * dy, turn * turn)
        g = self.goal_coordinates or self.dim
        d = x[:g] - self.goal[:g]
        return float(d @ d)

    def in_goal(self, points: np.ndarray) -> np.ndarray:
        """(..., d) states -> whether each lies in the goal region (the planner's test, in rows)."""
        points = np.asarray(points, dtype=float)
        if self.heading_tolerance is not None:
            d = points - self.goal
            turn = wrap_angle(d[..., 2]) * self._heading_scale
            gap = np.maximum(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1], turn * turn)
            return gap <= self.goal_radius_sq
        g = self.goal_coordinates or self.dim
        d = points[..., :g] - self.goal[:g]
        return np.einsum("...i,...i->...", d, d) <= self.goal_radius_sq

    def to_dict(self) -> dict:
        """A JSON-ready description (the world file format of ``derrt plan --world``)."""
        d = self.world.to_dict()
        d.update(start=self.start.tolist(), goal=self.goal.tolist(), goal_radius=self.goal_radius,
                 robot_radius=self.robot_radius)
        if self.turns:
            d.update(footprint=self.footprint.to_list(), footprint_margin=self.footprint.margin,
                     heading_tolerance=self.heading_tolerance)
            del d["robot_radius"]
        if self.landmarks is not None:
            d["landmarks"] = self.landmarks.tolist()
        if self.agents is not None:
            d["agents"] = self.agents.tolist()
        return d

    @classmethod
    def from_dict(cls, data: dict) -> Problem:
        """Inverse of :meth:`to_dict`; obstacles are GeoJSON geometries."""
        if not isinstance(data, dict):
            raise InvalidTypeError(f"a problem description must be a dict, got {type(data).__name__}")
        missing = [key for key in ("bounds", "start", "goal") if key not in data]
        if missing:
            raise InvalidInputError(f"problem description lacks {missing!r}")
        world = World.from_dict(data)
        footprint = data.get("footprint")
        if footprint is not None:
            footprint = Footprint.parse(footprint)
            margin = data.get("footprint_margin")
            if margin is not None and not footprint.is_disc:
                footprint = Footprint(footprint.points, margin=margin)
        return cls(world, data["start"], data["goal"], goal_radius=data.get("goal_radius"),
                   robot_radius=data.get("robot_radius", 0.0), landmarks=data.get("landmarks"),
                   agents=data.get("agents"), footprint=footprint,
                   heading_tolerance=data.get("heading_tolerance"))

    def __repr__(self) -> str:
        body = (f"footprint={self.footprint!r}, heading_tolerance={self.heading_tolerance}" if self.turns
                else f"robot_radius={self.robot_radius}")
        return (f"Problem(world={self.world!r}, start={self.start.tolist()}, goal={self.goal.tolist()}, "
                f"goal_radius={self.goal_radius}, {body})")


def _point(name: str, value: object, dim: int, what: str | None) -> np.ndarray:
    """``value`` as a finite (dim,) vector; ``what`` names the expected form in the error."""
    if what is None:
        return _validate.point(name, value, dim)
    try:
        return _validate.point(name, value, dim)
    except InvalidInputError as e:
        raise InvalidInputError(f"{e}: with a polygon footprint the {name} is {what}") from None


def _check_landmarks(landmarks, dim: int) -> np.ndarray:
    try:
        arr = np.asarray(landmarks, dtype=float)
    except (TypeError, ValueError):
        raise InvalidTypeError(f"landmarks must be an (m, {dim}) array, got {landmarks!r}") from None
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidInputError(f"landmarks must have shape (m, {dim}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError("landmarks must be finite")
    return arr


def _check_agents(agents) -> np.ndarray:
    try:
        arr = np.asarray(agents, dtype=float)
    except (TypeError, ValueError):
        raise InvalidTypeError(f"agents must be an (n, 4) array of (x, y, vx, vy), got {agents!r}") from None
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise InvalidInputError(f"agents must have shape (n, 4): (x, y, vx, vy) per agent; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError("agents' positions and velocities must be finite")
    return arr


@dataclass(frozen=True)
class Checkpoint:
    """A run's state after ``samples`` iterations (``plan(..., checkpoints=...)``)."""

    samples: int
    cost: float                  # best solution cost so far; inf if none yet
    valid_moves: int
    rejected_moves: int
    nodes: int
    time_s: float                # seconds since plan() was called (setup included)


@dataclass(frozen=True)
class Stats:
    """Counters of one plan (OMPL benchmark fields where they apply)."""

    samples: int                 # planner iterations: one x_rand each
    valid_moves: int             # steered motions accepted by the collision check
    rejected_moves: int          # steered motions rejected by it
    collision_checks: int        # every state and motion check, all phases
    nodes: int                   # tree size at the end
    time_s: float                # wall-clock time of the planning loop (after setup)
    first_solution_sample: int | None  # iteration that first reached the goal region
    first_solution_time: float | None = None  # seconds since plan() was called (setup included)
    state_checks: int = 0
    motion_checks: int = 0
    checkpoints: tuple[Checkpoint, ...] = ()
    steer_time_s: float = 0.0    # of time_s, spent in a learned steer (proposals, model states)
    setup_time_s: float = 0.0    # before the loop: the collision checker, the steer's binding (a model's
    # root state and code, a distance field); inside time_limit, not in time_s
    field_time_s: float = 0.0    # of setup_time_s, computing the distance-to-goal field (0: none; a lookup's
    # microseconds when it was kept on the world from an earlier query to the same goal)

    @property
    def valid_move_fraction(self) -> float:
        moves = self.valid_moves + self.rejected_moves
        return self.valid_moves / moves if moves else float("nan")


@dataclass(frozen=True)
class PlanResult:
    """Outcome of :func:`derrt.plan`."""

    status: Status
    path: np.ndarray            # (n, d) start -> goal region; empty if start/goal invalid
    cost: float                 # path length if solved, else inf
    stats: Stats
    tree: TreeSnapshot
    #: From the path's end to the goal's centre: ``sqrt(problem.goal_gap_sq(end))`` (in SE(2) the
    #: larger of the position's distance and the heading's error scaled to the goal radius).
    goal_distance: float = field(default=float("inf"))
    #: What :meth:`simplified` calls (set by :func:`derrt.plan`: the problem, its space and checker).
    simplifier: object = field(default=None, repr=False, compare=False)

    @property
    def solved(self) -> bool:
        return self.status is Status.EXACT

    def simplified(self, **options) -> PlanResult:
        """This result with its path shortcut and smoothed (:func:`derrt.simplify.simplify_path`,
        every new motion re-checked by the plan's collision checker) and its cost that path's;
        the tree and the counters are the plan's. ``options`` go to ``simplify_path``
        (``seed``, ``max_steps``, ``smooth``, ``time_limit``)."""
        if self.simplifier is None:
            raise InvalidInputError("this result does not know the problem it was planned for (it was not made by "
                                    "derrt.plan): use derrt.simplify_path(path, problem.space, checker)")
        return self.simplifier(self, **options)
