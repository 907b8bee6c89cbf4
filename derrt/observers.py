"""What a sequence model sees of a step: features computed from the problem.

An observer maps steps ``x_from -> points[i]`` of a problem to observations
(m, F), vectorised over the points (``x_from`` is one point or one per step). It is
saved with the model that was trained on it, so a loaded model sees what it learned
from; ``feature_names`` documents the layout.

The first two features of every observer are the step itself, in the observer's
frame and over the steering range (inside the unit disc); ``steps`` computes just
those two, cheaply, for models whose likelihood is a density over the step alone
(:class:`derrt.models.GRUSteering`).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from . import _validate
from .exceptions import InvalidInputError, InvalidTypeError
from .pose_observers import BodyView
from .problem import Problem


@runtime_checkable
class Observer(Protocol):
    """What every observer has (models check for it with ``isinstance``)."""

    name: str
    feature_names: tuple[str, ...]
    #: Whether every feature after the first two (the step) is a function of the step's
    #: end point alone. Then a chain model (:class:`derrt.seam.ChainStepping`) computes
    #: that part once per tree node and reuses it for every step ending there.
    point_features: bool

    def observe(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                step_size: float) -> np.ndarray:
        """Steps ``x_from -> points`` ((2,) or (m, 2), and (m, 2)) -> (m, len(feature_names))."""

    def steps(self, problem: Problem, x_from: np.ndarray, points: np.ndarray, step_size: float) -> np.ndarray:
        """The first two features only: (m, 2)."""

    def config(self) -> dict:
        """JSON-ready constructor arguments (saved with a model)."""


@runtime_checkable
class ProposalObserver(Observer, Protocol):
    """An observer that maps steps back to points, which the proposal mode of
    :class:`derrt.steering.ModelSteer` needs to turn a model's draw of the next step
    (:class:`derrt.seam.ProposalModel`) into a point: ``unstep(steps(x, p)) == p``
    (to rounding)."""

    def unstep(self, problem: Problem, x_from: np.ndarray, steps: np.ndarray, step_size: float) -> np.ndarray:
        """The inverse of :meth:`steps` from one point ``x_from``: steps (m, 2) -> points (m, 2)."""


@runtime_checkable
class RasterObserver(Observer, Protocol):
    """An observer that watches the world's occupancy raster at a fixed cell size,
    ``resolution`` world units per cell (:class:`LocalPatch`). A model trained on it
    has learnt steps and patches in those cells: on a grid world drawn at another cell
    size the same numbers mean another distance, so the planner refuses the pair."""

    resolution: float


@runtime_checkable
class RowObserver(Observer, Protocol):
    """An observer that also sees many expansions at once (the batched steer,
    :class:`derrt.steering.ModelSteer`): row ``b`` holds the candidates of one
    expansion from ``x_from[b]``. Each row's numbers equal, bit for bit, what
    :meth:`observe` / :meth:`steps` give for that expansion alone (one point
    ``x_from`` and its ``k`` candidates), so the batched and the one-by-one loop grow
    the same tree."""

    def observe_rows(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                     step_size: float) -> np.ndarray:
        """``x_from`` (B, 2), ``points`` (B, k, 2) -> (B, k, len(feature_names))."""

    def steps_rows(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                   step_size: float) -> np.ndarray:
        """The first two features only: (B, k, 2)."""


@runtime_checkable
class FieldObserver(Observer, Protocol):
    """An observer whose features may read the problem's geodesic distance-to-goal field
    (``cue`` says whether they do): the steer computes the field in ``bind``, so its cost
    is timed as setup (``Stats.field_time_s``) and not charged to the first expansion."""

    cue: bool

    def distance_field(self, problem: Problem, step_size: float):
        """The :class:`~derrt.distance_field.DistanceField` the features read."""


class _StepThenPoint:
    """An observer whose features are the step followed by what its end point alone gives
    (``_point_features``, into ``out[..., 2:]``): one observation of a batch of steps, or of
    B expansions' candidates at once (``observe_rows``)."""

    _problem: Problem | None

    def observe(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                step_size: float) -> np.ndarray:
        if problem is not self._problem:
            self._prepare(problem)
        p = _points(points)
        out = np.empty((len(p), self._width()))
        out[:, :2] = self.steps(problem, x_from, p, step_size)
        self._point_features(p, step_size, out)
        return out

    def observe_rows(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                     step_size: float) -> np.ndarray:
        if problem is not self._problem:
            self._prepare(problem)
        out = np.empty((*points.shape[:2], self._width()))
        out[..., :2] = self.steps_rows(problem, x_from, points, step_size)
        self._point_features(points, step_size, out)
        return out


class Landmarks(_StepThenPoint):
    """The narrow passage's features, as in the paper, in the passage's own frame.

    With the passage's corners as the problem's landmarks (entrance lower, entrance
    upper, exit lower, exit upper), the frame has its origin at the entrance's
    midpoint, its first axis toward the exit's midpoint, and is mirrored so that the
    point is on the positive side of the axis (the passage is symmetric). A step
    ``x -> p`` is observed as:

    - ``step_along``, ``step_toward_axis``: the step in that frame over the steering
      range (inside the unit disc); "toward" is toward the axis from x's side;
    - ``entrance_distance``: |p - entrance midpoint| / the map's diagonal;
    - ``inside``: 1 if p lies in the passage (the corners' convex hull), else 0;
    - ``along``, ``off_axis``: p's coordinates in the frame over the map's diagonal
      (the paper's normalised coordinates, made independent of the passage's pose).

    With ``offsets=True`` four more features give the way from p to the entrance's
    and the exit's midpoints in the frame, in steering ranges, squashed to the unit
    disc when farther than one range (``to_entrance_along``,
    ``to_entrance_toward_axis``, ``to_exit_along``, ``to_exit_toward_axis``). A model
    that *proposes* the next step (:class:`~derrt.models.GRUSteering`) needs them: to aim a step into a channel a
    fraction of a range wide it must know the entrance's offset in the units of the
    step, which positions over the map's diagonal do not give on a map of another
    size. (The HMM scores where each candidate lands and does not.)

    The features do not change when a passage and its map are rotated, moved or
    mirrored. They do depend on the map's size: positions are relative to the map's
    diagonal, as the paper normalises coordinates by the map. (Measuring them in
    steering ranges instead, which would make them size-free, was tried and did much
    worse on the val split -- the test passages are longer than any training one, and
    only relative to the map do the two line up; docs/notes.md.)
    """

    name = "landmarks"
    #: the features after the step depend on the step's end point alone (see ModelSteer)
    point_features = True
    OFFSET_FEATURES = ("to_entrance_along", "to_entrance_toward_axis", "to_exit_along", "to_exit_toward_axis")

    def __init__(self, offsets: bool = False) -> None:
        self.offsets = _validate.flag("offsets", offsets)
        self.feature_names = ("step_along", "step_toward_axis", "entrance_distance", "inside", "along",
                              "off_axis") + (self.OFFSET_FEATURES if offsets else ())
        self._problem: Problem | None = None   # the last problem seen, and what it implies

    def _prepare(self, problem: Problem) -> None:
        corners = _corners(problem)
        ring = corners[[0, 2, 3, 1]]               # entrance lower -> exit lower -> exit upper -> ...
        self._entrance = corners[:2].mean(axis=0)
        axis = corners[2:].mean(axis=0) - self._entrance
        self._length = float(np.linalg.norm(axis))
        axis /= self._length
        self._frame = np.stack([axis, [-axis[1], axis[0]]], axis=1)     # columns: along, across
        ab = np.roll(ring, -1, axis=0) - ring
        # edge j's side test ab_j x (p - a_j) as one product: normals @ p.T + offsets
        self._normals = np.stack([-ab[:, 1], ab[:, 0]], axis=1)                    # (4, 2)
        self._offsets = (ab[:, 1] * ring[:, 0] - ab[:, 0] * ring[:, 1])[:, None]    # (4, 1)
        self._diagonal = problem.world.diagonal
        self._entrance_local = self._entrance @ self._frame
        self._entrance_list, self._across_list = self._entrance.tolist(), self._frame[:, 1].tolist()
        # the frame as seen from either side of the axis: "across" points toward the axis
        self._signed = (self._frame, self._frame * np.array([1.0, -1.0]))
        self._problem = problem

    def _width(self) -> int:
        return len(self.feature_names)

    def _point_features(self, p: np.ndarray, step_size: float, out: np.ndarray) -> None:
        """Every feature after the step, of points (..., 2), into ``out[..., 2:]`` (the
        matrix products per trailing (m, 2) block, as for one expansion)."""
        local = p @ self._frame - self._entrance_local                    # (..., 2): along, across
        along, across = local[..., 0], np.abs(local[..., 1])
        inv = 1.0 / self._diagonal
        out[..., 2] = np.hypot(along, across) * inv
        edge = p @ self._normals.T + self._offsets.T                      # (..., 4), C-ordered
        # inside: all four side tests agree; a row of 4 bools read as one uint32 is
        # ALL_TRUE exactly when all are true (cheaper than a reduction over 4 columns)
        out[..., 3] = ((edge >= 0).view(np.uint32)[..., 0] == _ALL_TRUE) \
            | ((edge <= 0).view(np.uint32)[..., 0] == _ALL_TRUE)
        out[..., 4] = along * inv
        out[..., 5] = across * inv
        if self.offsets:
            # toward the axis from p's side: the side the next step's features use
            toward = across / step_size
            for j, target_along in ((6, 0.0), (8, self._length)):
                ahead = (target_along - along) / step_size
                shrink = 1.0 / np.maximum(1.0, np.hypot(ahead, toward))  # squashed to the unit disc
                out[..., j] = ahead * shrink
                out[..., j + 1] = toward * shrink

    def steps(self, problem: Problem, x_from: np.ndarray, points: np.ndarray, step_size: float) -> np.ndarray:
        if problem is not self._problem:
            self._prepare(problem)
        x = np.asarray(x_from, dtype=float)
        if x.ndim == 1:   # the across component is measured toward the axis from x's side
            return (_points(points) - x) @ (self._signed_frame(x) / step_size)
        step = (_points(points) - x) @ self._frame / step_size
        step[:, 1] *= np.where((x - self._entrance) @ self._frame[:, 1] < 0, 1.0, -1.0)
        return step

    def steps_rows(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                   step_size: float) -> np.ndarray:
        if problem is not self._problem:
            self._prepare(problem)
        e, a = self._entrance, self._frame[:, 1]
        side = (x_from[:, 0] - e[0]) * a[0] + (x_from[:, 1] - e[1]) * a[1] >= 0
        frames = np.stack(self._signed)[side.astype(np.intp)] / step_size      # (B, 2, 2), as steps() per row
        return (points - x_from[:, None]) @ frames

    def unstep(self, problem: Problem, x_from: np.ndarray, steps: np.ndarray, step_size: float) -> np.ndarray:
        if problem is not self._problem:
            self._prepare(problem)
        x = np.asarray(x_from, dtype=float)
        return x + (np.atleast_2d(steps) * step_size) @ self._signed_frame(x).T

    def _signed_frame(self, x: np.ndarray) -> np.ndarray:
        """The frame whose "across" axis points toward the passage's axis from x's side."""
        e, a = self._entrance_list, self._across_list
        return self._signed[(float(x[0]) - e[0]) * a[0] + (float(x[1]) - e[1]) * a[1] >= 0]

    def config(self) -> dict:
        return {"offsets": True} if self.offsets else {}


class LocalPatch:
    """The occupancy raster around each step's end point, and the step in world axes.

    A step ``x -> p`` is observed as ``(step_x, step_y)`` -- the step over the steering
    range -- followed by the ``size x size`` cells of the world's occupancy raster
    (cells of ``resolution`` world units, 1 = occupied, outside the map counts as
    occupied) centred on the cell holding ``p``, row-major with row 0 at the lower y.
    It sees nothing but the map and the path, so a model trained on it plans in any
    world drawn at the same scale. The raster is computed once per problem.

    Two optional additions (departures from the paper's model, which sees one patch):

    - ``coarse=c``: a second ``size x size`` patch of cells ``c`` times larger (a
      coarse cell is occupied if any of its fine cells is), centred on the coarse cell
      holding ``p``: it shows walls and openings ``c`` times farther away (``coarse_*``
      features, after the fine cells; the CNN reads the two as channels);
    - ``goal=True``: the way from ``p`` to the goal's centre in steering ranges, squashed
      to the unit disc when farther than one range (``goal_x``, ``goal_y``);
    - ``cue=True``: the way around the obstacles -- the offset from ``p`` to the way point
      of its cell in the geodesic distance-to-goal field (:mod:`derrt.distance_field`,
      way points ``cue_lookahead`` steering ranges on the grid path), in steering ranges,
      squashed to the unit disc; (0, 0) where the field has no way (``cue_x``, ``cue_y``,
      last). It is what a patch cannot see: which way a maze goes. The field is computed
      once per problem, inside the plan's time.
    """

    name = "local_patch"
    point_features = True

    #: The field's way points, in steering ranges along the grid path (as :class:`derrt.steering.CueSteer`'s
    #: default, so the two share one field per query).
    cue_lookahead = 1.0

    def __init__(self, size: int = 21, resolution: float = 1.0, coarse: int = 0, goal: bool = False,
                 cue: bool = False) -> None:
        self.size = _validate.integer("size", size, minimum=1)
        if self.size % 2 == 0 or self.size < 11:
            raise InvalidInputError(f"size must be odd (the patch has a centre cell) and at least 11 "
                                    f"(the CNN pools it twice), got {size}")
        self.resolution = _validate.real("resolution", resolution, minimum=0.0, strict=True)
        self.coarse = _validate.integer("coarse", coarse, minimum=0)
        if self.coarse == 1:
            raise InvalidInputError("coarse must be 0 (no coarse patch) or at least 2 (cells that many "
                                    "times larger), got 1")
        self.goal = _validate.flag("goal", goal)
        self.cue = _validate.flag("cue", cue)
        cells = [(prefix, r, c) for prefix in ("cell", "coarse")[:self.channels]
                 for r in range(self.size) for c in range(self.size)]
        self.feature_names = ("step_x", "step_y") + tuple(f"{p}_{r}_{c}" for p, r, c in cells) + \
            (("goal_x", "goal_y") if goal else ()) + (("cue_x", "cue_y") if cue else ())
        self._problem: Problem | None = None
        self._field = None   # (problem, step size, DistanceField) of the last cue features

    @property
    def channels(self) -> int:
        """How many rasters the patch stacks (the CNN's input channels)."""
        return 2 if self.coarse else 1

    @property
    def patch_features(self) -> int:
        """How many features after the step are raster cells (the rest are the goal's)."""
        return self.channels * self.size * self.size

    def _prepare(self, problem: Problem) -> None:
        half = self.size // 2
        grid = problem.world.occupancy(self.resolution)
        self._levels = [self._level(grid.astype(np.float32), self.resolution, half)]
        if self.coarse:
            c = self.coarse
            ny, nx = -(-grid.shape[0] // c), -(-grid.shape[1] // c)
            full = np.ones((ny * c, nx * c), dtype=bool)        # beyond the map counts as occupied
            full[:grid.shape[0], :grid.shape[1]] = grid
            coarse = full.reshape(ny, c, nx, c).any(axis=(1, 3)).astype(np.float32)
            self._levels.append(self._level(coarse, self.resolution * c, half))
        self._low = problem.world.low
        self._goal = problem.goal
        self._problem = problem

    @staticmethod
    def _level(grid: np.ndarray, resolution: float, half: int) -> tuple:
        padded = np.pad(grid, half, constant_values=1.0)
        windows = np.lib.stride_tricks.sliding_window_view(padded, (2 * half + 1, 2 * half + 1))
        return windows, np.array(grid.shape[::-1]) - 1, resolution     # largest (column, row) index

    def patches(self, problem: Problem, points: np.ndarray) -> np.ndarray:
        """(m, size, size) occupancy around each point; with ``coarse``, (m, 2, size, size)."""
        if problem is not self._problem:
            self._prepare(problem)
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = [windows[self._cells(p, shape, resolution)] for windows, shape, resolution in self._levels]
        return out[0] if len(out) == 1 else np.stack(out, axis=1)

    def cells(self, problem: Problem, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The (row, column) of the raster cell whose patch each point sees: every feature
        after the step but the goal's is a function of it (a model can tabulate them)."""
        if problem is not self._problem:
            self._prepare(problem)
        _, shape, resolution = self._levels[0]
        return self._cells(points, shape, resolution)

    def _cells(self, p: np.ndarray, shape: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
        """(rows, columns) of the cells of ``resolution`` holding points ``p``, clipped to the map."""
        cell = np.clip(np.floor((p - self._low) / resolution).astype(int), 0, shape)
        return cell[:, 1], cell[:, 0]

    def way_features(self, problem: Problem, points: np.ndarray, step_size: float) -> np.ndarray:
        """The features after the patch, each a 2-D vector in world axes: the way to the goal
        (``goal=True``) and the field's way (``cue=True``): (m, 0, 2 or 4)."""
        parts = []
        if self.goal:
            if problem is not self._problem:
                self._prepare(problem)
            parts.append(_squashed((self._goal - points) / step_size))
        if self.cue:
            way = (self.distance_field(problem, step_size).way(points) - points) / step_size
            parts.append(np.nan_to_num(_squashed(way), nan=0.0))
        if not parts:
            return np.empty((len(points), 0))
        return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)

    def distance_field(self, problem: Problem, step_size: float):
        """The problem's :class:`~derrt.distance_field.DistanceField` the cue features read
        (kept on the world; the last one also here, so a plan looks it up once)."""
        from .distance_field import distance_field

        last = self._field
        if last is None or last[0] is not problem or last[1] != step_size:
            self._field = last = (problem, step_size, distance_field(problem, self.cue_lookahead * step_size))
        return last[2]

    def observe(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                step_size: float) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.empty((len(p), len(self.feature_names)), dtype=float)
        out[:, :2] = (p - x_from) / step_size
        n = 2 + self.patch_features
        out[:, 2:n] = self.patches(problem, p).reshape(len(p), -1)
        out[:, n:] = self.way_features(problem, p, step_size)
        return out

    def observe_rows(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                     step_size: float) -> np.ndarray:
        b, k = points.shape[:2]
        out = self.observe(problem, np.repeat(x_from, k, axis=0), points.reshape(b * k, 2), step_size)
        return out.reshape(b, k, -1)

    def steps(self, problem: Problem, x_from: np.ndarray, points: np.ndarray, step_size: float) -> np.ndarray:
        return (np.atleast_2d(np.asarray(points, dtype=float)) - x_from) / step_size

    def steps_rows(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                   step_size: float) -> np.ndarray:
        return (points - x_from[:, None]) / step_size

    def unstep(self, problem: Problem, x_from: np.ndarray, steps: np.ndarray, step_size: float) -> np.ndarray:
        return np.asarray(x_from, dtype=float) + np.atleast_2d(steps) * step_size

    def config(self) -> dict:
        extra = ({"coarse": self.coarse} if self.coarse else {}) | ({"goal": True} if self.goal else {}) \
            | ({"cue": True} if self.cue else {})
        return {"size": self.size, "resolution": self.resolution} | extra


class Agents(_StepThenPoint):
    """The robot's step, its goal and every other agent, in the frame of the way to the goal.

    The frame is the problem's: its first axis points from the start to the goal,
    the second is that turned counter-clockwise (a plan is replanned from where the
    robot is, so the frame follows the robot between time steps). A step ``x -> p``
    is observed as the self features

    - ``step_along``, ``step_across``: the step over the steering range (the unit disc);
    - ``goal_along``, ``goal_across``: the way from p to the goal in steering ranges,
      squashed to the unit disc when farther than one range;
    - ``goal_distance``: |goal - p| over the map's diagonal;

    followed, for every agent of ``problem.agents`` in order, by the agent features

    - ``agent_along``, ``agent_across``: the agent's position relative to p in
      steering ranges, squashed to ``reach`` ranges when farther (a far agent only
      tells its direction);
    - ``agent_velocity_along``, ``agent_velocity_across``: its velocity (per time
      step) in steering ranges;
    - ``agent_distance``: its distance to p in steering ranges, at most ``reach``.

    With ``foresight=True`` three more features per agent say what its last motion
    predicts if it keeps it (and the robot stands at p), computed for all points and
    agents in one vectorised pass:

    - ``agent_closing``: how fast it approaches p, steering ranges per time step
      (negative when it moves away);
    - ``agent_time_to_closest``: the time to its closest approach, over ``horizon``
      time steps, in [0, 1] (0 when it is moving away or standing);
    - ``agent_miss``: how close it comes, in steering ranges, at most ``reach``.

    So an observation has ``5 + 5 n`` features for n agents (``5 + 8 n`` with
    foresight): ``feature_names`` lists the layout for one agent. :meth:`pairs` regroups an observation into one
    robot-agent pair per agent plus a *local* pair that sees no agent, the unit a
    per-agent model (:mod:`derrt.models.multiagent`) is trained and run on.
    Everything is invariant to rotating and moving the whole scene.
    """

    name = "agents"
    point_features = True
    SELF_FEATURES = ("step_along", "step_across", "goal_along", "goal_across", "goal_distance")
    AGENT_FEATURES = ("agent_along", "agent_across", "agent_velocity_along", "agent_velocity_across",
                      "agent_distance")

    FORESIGHT_FEATURES = ("agent_closing", "agent_time_to_closest", "agent_miss")

    def __init__(self, reach: float = 4.0, foresight: bool = False, horizon: float = 10.0) -> None:
        self.reach = _validate.real("reach", reach, minimum=0.0, strict=True)
        self.foresight = _validate.flag("foresight", foresight)
        self.horizon = _validate.real("horizon", horizon, minimum=0.0, strict=True)
        per_agent = self.AGENT_FEATURES + (self.FORESIGHT_FEATURES if self.foresight else ())
        self._per_agent = len(per_agent)
        self.feature_names = self.SELF_FEATURES + per_agent
        self.pair_feature_names = self.SELF_FEATURES + per_agent + ("agent_present",)
        self._problem: Problem | None = None

    def _prepare(self, problem: Problem) -> None:
        way = problem.goal - problem.start
        n = float(np.linalg.norm(way))
        axis = way / n if n > 0 else np.array([1.0, 0.0])
        self._frame = np.stack([axis, [-axis[1], axis[0]]], axis=1)       # columns: along, across
        agents = problem.agents if problem.agents is not None else np.empty((0, 4))
        self._agent_pos = agents[:, :2]
        self._agent_vel = agents[:, 2:] @ self._frame
        self._goal, self._diagonal = problem.goal, problem.world.diagonal
        self._problem = problem

    def n_agents(self, problem: Problem) -> int:
        return 0 if problem.agents is None else len(problem.agents)

    def _width(self) -> int:
        return 5 + self._per_agent * len(self._agent_pos)

    def _point_features(self, p: np.ndarray, step_size: float, out: np.ndarray) -> None:
        """Every feature after the step, of points (..., 2), into ``out[..., 2:]`` (the
        matrix products per trailing block, as for one expansion)."""
        n = len(self._agent_pos)
        to_goal = self._goal - p
        g = to_goal @ self._frame / step_size
        out[..., 2:4] = g / np.maximum(1.0, np.linalg.norm(g, axis=-1))[..., None]
        out[..., 4] = np.linalg.norm(to_goal, axis=-1) / self._diagonal
        if n:
            rel = (self._agent_pos - p[..., None, :]) @ self._frame / step_size        # (..., n, 2)
            dist = np.linalg.norm(rel, axis=-1)
            agent = out[..., 5:].reshape(*p.shape[:-1], n, self._per_agent)
            agent[..., :2] = rel * (self.reach / np.maximum(self.reach, dist))[..., None]
            vel = self._agent_vel / step_size
            agent[..., 2:4] = vel
            agent[..., 4] = np.minimum(dist, self.reach)
            if self.foresight:
                self._foresight(rel, dist, vel, agent[..., 5:])

    def _foresight(self, rel: np.ndarray, dist: np.ndarray, vel: np.ndarray, out: np.ndarray) -> None:
        """Closing speed, time to and distance at the closest approach of agents at ``rel``
        (..., n, 2) from the points, moving at ``vel`` (n, 2), into ``out`` (..., n, 3)."""
        approach = -(rel * vel).sum(axis=-1)                       # -d/dt |rel|^2 / 2
        out[..., 0] = approach / np.maximum(dist, 1e-9)
        speed2 = (vel * vel).sum(axis=-1)
        tau = np.clip(approach / np.maximum(speed2, 1e-12), 0.0, self.horizon)   # (..., n)
        tau = np.where(speed2 > 1e-12, tau, 0.0)
        out[..., 1] = tau / self.horizon
        miss = rel + tau[..., None] * vel
        out[..., 2] = np.minimum(np.linalg.norm(miss, axis=-1), self.reach)

    def steps(self, problem: Problem, x_from: np.ndarray, points: np.ndarray, step_size: float) -> np.ndarray:
        if problem is not self._problem:
            self._prepare(problem)
        return (np.atleast_2d(np.asarray(points, dtype=float)) - x_from) @ self._frame / step_size

    def steps_rows(self, problem: Problem, x_from: np.ndarray, points: np.ndarray,
                   step_size: float) -> np.ndarray:
        if problem is not self._problem:
            self._prepare(problem)
        return (points - x_from[:, None]) @ self._frame / step_size

    def unstep(self, problem: Problem, x_from: np.ndarray, steps: np.ndarray, step_size: float) -> np.ndarray:
        if problem is not self._problem:
            self._prepare(problem)
        return np.asarray(x_from, dtype=float) + (np.atleast_2d(steps) * step_size) @ self._frame.T

    def pairs(self, observations: np.ndarray) -> np.ndarray:
        """(m, 5 + A n) observations (A features per agent) -> (m, n + 1, 6 + A)
        robot-agent pairs: pair 0 is the local one (no agent: zero offset and velocity,
        distance ``reach``; with foresight no closing, no approach, a miss of ``reach``;
        present 0), pair j the self features with agent j's (present 1)."""
        obs = np.atleast_2d(observations)
        a = self._per_agent
        m, n = len(obs), (obs.shape[1] - 5) // a
        out = np.empty((m, n + 1, 6 + a))
        out[:, :, :5] = obs[:, None, :5]
        local = (0.0, 0.0, 0.0, 0.0, self.reach) + ((0.0, 0.0, self.reach) if self.foresight else ())
        out[:, 0, 5:] = local + (0.0,)
        out[:, 1:, 5:5 + a] = obs[:, 5:].reshape(m, n, a)
        out[:, 1:, 5 + a] = 1.0
        return out

    def config(self) -> dict:
        if not self.foresight:
            return {"reach": self.reach}        # the files written before foresight existed say only this
        return {"reach": self.reach, "foresight": True, "horizon": self.horizon}


_ALL_TRUE = np.ones(4, dtype=bool).view(np.uint32)[0]


def _squashed(v: np.ndarray) -> np.ndarray:
    """(m, 2) vectors shrunk onto the unit disc where longer than 1."""
    return v / np.maximum(1.0, np.hypot(v[:, 0], v[:, 1]))[:, None]


def _points(points) -> np.ndarray:
    """``points`` as an (m, d) float array (no copy when it is one already)."""
    if isinstance(points, np.ndarray) and points.ndim == 2 and points.dtype == np.float64:
        return points
    return np.atleast_2d(np.asarray(points, dtype=float))


def check_observer(observer: object) -> Observer:
    """``observer`` if it has what every :class:`Observer` has, else the type error naming what it lacks."""
    if not isinstance(observer, Observer):
        members = set(Observer.__annotations__) | {n for n, v in vars(Observer).items()
                                                   if callable(v) and not n.startswith("_")}
        missing = sorted(m for m in members if not hasattr(observer, m))
        raise InvalidTypeError(f"observer must be a derrt observer (see derrt.observers), got {observer!r}, "
                               f"which lacks {', '.join(missing)}")
    return observer


def refuse_agents(observer: Observer, kind: str, instead: str) -> None:
    """The Agents observer's width changes with the number of agents: only the per-agent
    models (kinds ``agents_*``) take it; ``instead`` names the one to use."""
    if isinstance(observer, Agents) and not kind.startswith("agents"):
        raise InvalidTypeError(f"the Agents observer gives a different number of features for every "
                               f"number of agents; use derrt.models.{instead}, which runs one model per "
                               "robot-agent pair")


def _corners(problem: Problem) -> np.ndarray:
    lm = problem.landmarks
    if lm is None or lm.shape != (4, 2):
        raise InvalidInputError(
            "the Landmarks observer needs the passage's four corners as problem landmarks "
            f"(entrance lower, entrance upper, exit lower, exit upper); got {None if lm is None else lm.shape}")
    ring = lm[[0, 2, 3, 1]]
    ab = np.roll(ring, -1, axis=0) - ring
    turn = ab[:, 0] * np.roll(ab, -1, axis=0)[:, 1] - ab[:, 1] * np.roll(ab, -1, axis=0)[:, 0]
    if np.linalg.norm(lm[2:].mean(0) - lm[:2].mean(0)) == 0 or not ((turn > 0).all() or (turn < 0).all()):
        raise InvalidInputError(
            "the passage's corners must form a convex quadrilateral in the order entrance lower, "
            f"entrance upper, exit lower, exit upper; got {lm.tolist()}")
    return lm


OBSERVERS = {"landmarks": Landmarks, "local_patch": LocalPatch, "agents": Agents, "body_view": BodyView}


def observer_from_config(name: str, config: dict) -> Observer:
    """Rebuild a saved observer."""
    try:
        cls = OBSERVERS[name]
    except (KeyError, TypeError):
        raise InvalidInputError(f"unknown observer {name!r}; valid observers are {sorted(OBSERVERS)!r}") from None
    try:
        return cls(**config)
    except TypeError as exc:
        raise InvalidInputError(f"bad configuration {config!r} for observer {name!r}: {exc}") from None
