"""RRT* (Karaman & Frazzoli 2011) as OMPL implements it, with a pluggable steer.

Per iteration: sample ``x_rand`` (the goal with probability ``goal_bias``), find
the nearest node, steer toward ``x_rand`` by at most ``step_size``, check that
motion, take the k-nearest nodes of the new point (connections limited to
``step_size``), choose the cheapest valid parent, add the node, then rewire the
neighbours through it, propagating the cost change to their subtrees.

The loop is dimension-generic; the collision checker decides what is valid.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from . import _validate
from ._threads import single_threaded
from .collision import BACKENDS, CollisionChecker, make_checker
from .exceptions import InvalidInputError, InvalidTypeError
from .footprint_checker import FootprintChecker
from .informed import InformedSampler
from .pose_steering import PoseModelSteer
from .problem import Checkpoint, PlanResult, Problem, Stats, Status
from .seam import check_mode
from .simplify import simplify_path
from .steering import SAMPLE_CHUNK, ModelSteer, Steer
from .tree import SearchTree
from .world import World

#: Default steering range as a fraction of the world's diagonal (OMPL's default range is 0.2x the maximum extent).
STEP_FRACTION = 0.2
#: RRT*'s rewiring factor: OMPL multiplies the lower bound on k_rrt by this.
REWIRE_FACTOR = 1.1
#: A rewire must save more than this fraction of the world's diagonal in cost (guards
#: against float ties and cycles at any scale).
COST_EPS = 1e-11


def k_rrt(dim: int, rewire_factor: float = REWIRE_FACTOR) -> float:
    """Constant of k-nearest RRT*: ``k_rrt > 2^(d+1) e (1 + 1/d)``.

    Karaman & Frazzoli, "Sampling-based algorithms for optimal motion planning",
    IJRR 2011, Thm. 38; OMPL ``RRTstar::calculateRewiringLowerBounds``.
    """
    return rewire_factor * (2.0 ** (dim + 1)) * math.e * (1.0 + 1.0 / dim)


def rewire_neighbors(n_nodes: int, k_constant: float) -> int:
    """Size of the near set with ``n_nodes`` in the tree: ``ceil(k_rrt * ln(n + 1))`` (OMPL)."""
    return int(math.ceil(k_constant * math.log(n_nodes + 1)))


def draw_samples(rng: np.random.Generator, m: int, low: np.ndarray, high: np.ndarray,
                 goal: np.ndarray, goal_bias: float) -> np.ndarray:
    """``m`` values of ``x_rand``: uniform in the bounds, the goal with probability ``goal_bias``."""
    x = rng.uniform(low, high, size=(m, len(low)))
    x[rng.random(m) < goal_bias] = goal
    return x


def informed_samples(sampler: InformedSampler, rng: np.random.Generator, m: int, diameter: float,
                     goal: np.ndarray, goal_bias: float) -> np.ndarray:
    """``m`` values of ``x_rand`` for Informed RRT*: uniform in the part of the bounds that can
    improve a solution (the spheroid of transverse ``diameter``), the goal with probability
    ``goal_bias``."""
    x = sampler.draw(rng, m, max(diameter, sampler.c_min))
    x[rng.random(m) < goal_bias] = goal
    return x


#: States drawn in the goal ball, when its centre is invalid, to find whether any of it is free.
GOAL_PROBES = 1024


def goal_reachable(problem: Problem, checker: CollisionChecker) -> bool:
    """Whether the goal region has a valid state: its centre, else one of :data:`GOAL_PROBES`
    states drawn (with a fixed seed) uniformly in the ball and the bounds. The goal is the
    whole ball (OMPL's goal region), so a centre inside an obstacle is no reason to give up;
    a ball that the probes find wholly blocked is ``INVALID_GOAL``. A goal that constrains only
    some coordinates (a joint space) has no goal state to check: it counts as reachable."""
    if problem.goal_coordinates is not None:
        return True
    if checker.state_valid(problem.goal):
        return True
    rng = np.random.default_rng(0)
    d = problem.world.dim   # the ball's coordinates (a pose's position)
    direction = rng.standard_normal((GOAL_PROBES, d))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    radius = problem.goal_radius * rng.random(GOAL_PROBES) ** (1.0 / d)
    with np.errstate(over="ignore", invalid="ignore"):
        probes = np.clip(problem.goal[:d] + direction * radius[:, None], problem.world.low, problem.world.high)
    if problem.turns:   # and a heading within the tolerance
        turn = problem.heading_tolerance * rng.uniform(-1.0, 1.0, GOAL_PROBES)
        probes = problem.space.normalise(np.column_stack([probes, problem.goal[2] + turn]))
    probes = probes[problem.in_goal(probes) & np.isfinite(probes).all(axis=1)]
    return bool(probes.size) and bool(checker.states_valid(probes).any())


@dataclass(frozen=True)
class PlannerConfig:
    """Every knob of one planning run, validated in one place."""

    max_samples: int = 1000
    step_size: float | None = None   # None: STEP_FRACTION x the world's diagonal
    goal_bias: float = 0.05
    k: int | None = None             # candidates per expansion (DeRRT* only; None: the model's)
    classic_weight: float | None = None  # the classic steer's share (DeRRT* only; None: the model's)
    mode: str | None = None          # "candidates" or "proposal" (DeRRT* only; None: the model's)
    seed: int | None = None
    time_limit: float | None = None  # seconds; None: no limit
    checkpoints: tuple[int, ...] = ()  # sample counts at which to record the best cost so far
    informed: bool = False           # Informed RRT*: sample the set that can improve the best solution

    def __post_init__(self) -> None:
        _validate.integer("max_samples", self.max_samples, minimum=1)
        try:
            cps = tuple(self.checkpoints)
        except TypeError:
            raise InvalidTypeError(f"checkpoints must be a sequence of sample counts, got {self.checkpoints!r}") \
                from None
        cps = tuple(_validate.integer("checkpoint", c, minimum=1) for c in cps)
        if list(cps) != sorted(set(cps)):
            raise InvalidInputError(f"checkpoints must be strictly increasing, got {list(cps)}")
        if cps and cps[-1] > self.max_samples:
            raise InvalidInputError(f"checkpoint {cps[-1]} is beyond max_samples={self.max_samples}")
        object.__setattr__(self, "checkpoints", cps)
        _validate.real("step_size", self.step_size, minimum=0.0, strict=True, allow_none=True)
        _validate.probability("goal_bias", self.goal_bias)
        _validate.integer("k", self.k, minimum=1, allow_none=True)
        if self.classic_weight is not None:
            _validate.probability("classic_weight", self.classic_weight)
        if self.mode is not None:
            check_mode(self.mode)
        _validate.integer("seed", self.seed, minimum=0, allow_none=True)
        _validate.real("time_limit", self.time_limit, minimum=0.0, strict=True, allow_none=True)
        _validate.flag("informed", self.informed)


def plan(problem: Problem, *, model=None, max_samples: int = 1000, step_size: float | None = None,
         k: int | None = None, classic_weight: float | None = None, mode: str | None = None,
         goal_bias: float = 0.05, seed: int | None = None,
         time_limit: float | None = None, collision: str = "auto", informed: bool = False,
         steer: Steer | None = None, checkpoints=(), checker: CollisionChecker | None = None,
         on_progress: Callable[[int, float], object] | None = None) -> PlanResult:
    """Plan with RRT* (``model=None``) or DeRRT* (a sequence ``model`` guides the steer).

    ``max_samples`` counts iterations (one ``x_rand`` each). With a model,
    ``step_size``, ``k``, ``classic_weight`` and ``mode`` left as ``None`` come from
    the settings it carries (``model.steering_``, chosen on val by its recipe); an
    explicit value always wins. Without a model ``step_size`` defaults to 0.2x the
    world's diagonal. ``plan(problem, model=m, ...)`` is
    ``plan(problem, steer=ModelSteer(m, ...), ...)``: ``steer`` replaces the steering
    object outright (so it takes no ``k``/``classic_weight``/``mode`` of its own).
    ``collision`` picks the built-in backend (one of ``collision.BACKENDS``: "auto",
    "geos", "grid", "vector" or "fcl", see :mod:`derrt.collision`). ``checkpoints``
    (increasing sample counts) records the best solution cost and the move counters as the run passes each one
    (``result.stats.checkpoints``), so one run gives a whole cost-against-samples
    curve (a run stopped by ``time_limit`` records only the checkpoints it reached).
    ``checker`` replaces the collision checker outright (a :class:`derrt.collision.CollisionChecker`
    subclass of one's own, or :class:`derrt.agents.JointChecker` in a joint space; it is asked
    about every state and motion, and ``collision`` must then be left "auto"). ``informed=True`` is Informed
    RRT* (:mod:`derrt.informed`): once a solution exists, ``x_rand`` is drawn from the
    states that can still improve it, with or without a model. ``on_progress(samples,
    best_cost)`` is called after every chunk of ``SAMPLE_CHUNK`` (64) samples
    (``best_cost`` is ``inf`` until a path reaches the goal), so a long plan can show how far it is; it must not
    change the problem or the model. Deterministic for a given ``seed``.
    """
    started = time.perf_counter()   # time_limit covers everything from here: setup too
    if not isinstance(problem, Problem):
        raise InvalidTypeError(f"problem must be a derrt.Problem, got {type(problem).__name__}")
    config = PlannerConfig(max_samples=max_samples, step_size=step_size, goal_bias=goal_bias,
                           k=k, classic_weight=classic_weight, mode=mode, seed=seed, time_limit=time_limit,
                           checkpoints=checkpoints, informed=informed)
    if informed and problem.goal_coordinates is not None:
        raise InvalidInputError("informed=True needs a goal state in every coordinate; this problem's goal "
                                f"constrains only the first {problem.goal_coordinates}")
    if informed and problem.turns:
        raise InvalidInputError("informed=True samples the Euclidean ellipse that can improve a path; a polygon "
                                "footprint plans in SE(2), where derrt has no informed sampler: plan it with "
                                "informed=False")
    steering = {"k": config.k, "classic_weight": config.classic_weight, "mode": config.mode}
    given = [name for name, v in steering.items() if v is not None]
    if steer is None and model is not None and problem.turns:   # a body in SE(2): DeRRT*'s steer there
        if config.mode is not None:
            raise InvalidInputError(f"mode={config.mode!r}: in SE(2) the steer scores candidates (no mode)")
        steer = PoseModelSteer(model, k=config.k, classic_weight=config.classic_weight)
    elif steer is None and model is not None:
        steer = ModelSteer(model, **steering)
    elif model is not None:
        raise InvalidInputError("pass either model= or steer=, not both")
    elif given:
        raise InvalidInputError(f"{', '.join(given)} configure a model's steer: pass model=, or set them on "
                                "the ModelSteer given as steer=")
    elif steer is None:
        steer = Steer()
    elif not isinstance(steer, Steer):
        raise InvalidTypeError(f"steer must be a derrt.Steer, got {type(steer).__name__}")
    if on_progress is not None and not callable(on_progress):
        raise InvalidTypeError(f"on_progress must be a callable (samples, best_cost), got {on_progress!r}")
    if checker is not None and not isinstance(checker, CollisionChecker):
        raise InvalidTypeError(f"checker must be a derrt CollisionChecker, got {type(checker).__name__}")
    if collision not in BACKENDS:
        raise InvalidInputError(f"unknown collision backend {collision!r}; valid backends are {BACKENDS!r}")
    if checker is not None and collision != "auto":
        raise InvalidInputError(f"collision={collision!r} picks a built-in backend, and checker= replaces the "
                                "checker outright: pass one of them")
    if checker is not None and checker.state_dim != problem.dim:
        raise InvalidInputError(f"the checker checks states of dim {checker.state_dim}, the problem's have dim "
                                f"{problem.dim}")
    cells = ModelCells.of(steer, problem) if checker is None else None
    original, own_checker = problem, checker is None
    step = config.step_size
    if cells is not None:   # a grid map drawn in other units than the model's raster: plan in its cells
        problem, step = cells.problem, None if step is None else step * cells.scale
        if on_progress is not None:
            on_progress = cells.progress(on_progress)
    if step is None:   # a model steers in the steps it was tuned with
        step = steer.preferred_step_size()
    if step is None:   # a point's: the world's diagonal; a pose's: SE(2)'s extent, which counts turning
        step = STEP_FRACTION * (problem.space.extent if problem.turns else problem.world.diagonal)
    with single_threaded():
        if checker is None:
            checker = _checker_for(problem, collision)
        result = RRTStar(problem, checker, steer, step, config, on_progress).solve(started)
    if cells is not None:   # simplified in the map's own units, by a checker of the map's own
        return replace(cells.back(result), simplifier=Simplifier(original, None, collision))
    return replace(result, simplifier=Simplifier(problem, checker, collision, rebuildable=own_checker))


class Simplifier:
    """``PlanResult.simplified``: the problem's space and checker, kept with the result. A checker
    ``plan()`` built itself (``rebuildable``) stays behind when the result is pickled (an FCL
    scene does not travel) and is built anew from the problem on first use; one given as
    ``plan(checker=...)`` travels with the result, since the problem alone does not say what
    it checks."""

    def __init__(self, problem: Problem, checker: CollisionChecker | None, backend: str, *,
                 rebuildable: bool = True) -> None:
        self.problem, self.checker, self.backend = problem, checker, backend
        self.rebuildable = rebuildable or checker is None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "checker": None if self.rebuildable else self.checker}

    def __call__(self, result: PlanResult, **options) -> PlanResult:
        if len(result.path) < 3:
            return result
        if self.checker is None:
            self.checker = _checker_for(self.problem, self.backend)
        space = self.problem.space
        path = simplify_path(result.path, space, self.checker, **options)
        cost = float(space.distances(path[:-1], path[1:]).sum()) if result.solved else result.cost
        return replace(result, path=path, cost=cost)


def _checker_for(problem: Problem, backend: str) -> CollisionChecker:
    """The built-in checker of the problem's robot: a point or disc (``backend`` picks which
    :func:`derrt.collision.make_checker`), or a polygon footprint in SE(2), through GEOS."""
    if not problem.turns:
        return make_checker(problem.world, problem.robot_radius, backend)
    if backend not in ("auto", "geos"):
        raise InvalidInputError(f"a polygon footprint is checked through GEOS (collision='auto' or 'geos'), "
                                f"got collision={backend!r}")
    return FootprintChecker(problem.world, problem.footprint)


@dataclass(frozen=True)
class ModelCells:
    """A grid map in other units than the raster a model watches (a ROS map in metres, 0.05 per
    cell, and a model trained at one cell per unit), planned in the model's units: the same
    grid at the model's resolution with its corner at the origin, every point and length
    scaled alike, and the result scaled back. The model's steps, patches and carried step size
    mean what they meant in training; the caller sees the map's own units throughout."""

    problem: Problem        # the query in the model's units
    scale: float            # model units per map unit
    low: np.ndarray         # the map's corners, in map units
    high: np.ndarray

    @classmethod
    def of(cls, steer: Steer, problem: Problem) -> ModelCells | None:
        world, res = problem.world, steer.raster_resolution()
        if res is None or world.cell_size is None or problem.dim != 2:
            return None
        if math.isclose(world.cell_size, res, rel_tol=1e-9):
            return None
        # built once per map and resolution (the grid's rectangles)
        cells = world.kept("in model units", res, lambda: World.from_occupancy(world.grid, resolution=res))
        scale, low = res / world.cell_size, world.low.copy()

        def points(x):   # clipped: the scaled bounds can round an ulp short of a point on the map's edge
            if x is None:
                return None
            return np.clip((np.asarray(x, dtype=float) - low) * scale, cells.low, cells.high)

        agents = None if problem.agents is None else np.concatenate(
            [points(problem.agents[:, :2]), problem.agents[:, 2:] * scale], axis=1)
        scaled = Problem(cells, points(problem.start), points(problem.goal),
                         goal_radius=problem.goal_radius * scale, robot_radius=problem.robot_radius * scale,
                         landmarks=points(problem.landmarks), agents=agents)
        return cls(scaled, scale, low, world.high.copy())

    def progress(self, on_progress: Callable[[int, float], object]) -> Callable[[int, float], object]:
        return lambda samples, best: on_progress(samples, best / self.scale)

    def back(self, result: PlanResult) -> PlanResult:
        """The result in the map's units: points, costs and distances scaled back."""
        s = 1.0 / self.scale
        tree = result.tree
        stats = replace(result.stats, checkpoints=tuple(replace(c, cost=c.cost * s)
                                                        for c in result.stats.checkpoints))

        def points(x):   # inside the map's bounds, as the cells' points were inside theirs
            return np.clip(x * s + self.low, self.low, self.high) if len(x) else x

        return replace(result, path=points(result.path), cost=result.cost * s, stats=stats,
                       goal_distance=result.goal_distance * s,
                       tree=replace(tree, nodes=points(tree.nodes), costs=tree.costs * s))


class RRTStar:
    """One run of RRT* on a problem; ``solve()`` returns the :class:`PlanResult`."""

    def __init__(self, problem: Problem, checker: CollisionChecker, steer: Steer,
                 step_size: float, config: PlannerConfig,
                 on_progress: Callable[[int, float], object] | None = None) -> None:
        self.problem = problem
        self.on_progress = on_progress
        self.checker = checker
        self.steer = steer
        self.step_size = float(step_size)
        self.config = config
        self.cost_eps = COST_EPS * problem.world.diagonal
        self.bound = False   # whether solve() got as far as binding the steer

    def solve(self, started: float | None = None) -> PlanResult:
        """Run the plan. ``started`` (a ``time.perf_counter()`` reading, default now) is when
        the caller began: ``time_limit`` and the reported times count from it, so setup
        (the collision checker, the steer's binding) is inside the limit."""
        if started is None:
            started = time.perf_counter()
        p, cfg, checker = self.problem, self.config, self.checker
        dim = p.dim
        checker.reset_counts()
        tree = SearchTree(p.start, capacity=min(cfg.max_samples + 1, 1 << 16))
        self.tree = tree
        self.started = started
        invalid = None
        if not checker.state_valid(p.start):
            invalid = Status.INVALID_START
        elif not goal_reachable(p, checker):
            invalid = Status.INVALID_GOAL
        if invalid is not None:
            self.setup_time = time.perf_counter() - started
            return self._result(invalid, tree, None, 0, 0, 0, 0.0, None)

        rng = np.random.default_rng(cfg.seed)
        sample_rng, steer_rng = rng.spawn(2)
        space = p.space
        index = space.index()
        index.add(p.start)
        steer = self.steer
        deadline = None if cfg.time_limit is None else started + cfg.time_limit
        # a limit already spent (the checker's setup) skips the steer's binding, which can cost
        # more (a distance field, a model's codes); the loop then stops before its first chunk
        self.bound = deadline is None or time.perf_counter() <= deadline
        if self.bound:
            steer.bind(tree, self.step_size, steer_rng, p)
        tracks, batches = self.bound and steer.tracks_nodes, steer.batches
        if tracks:
            steer.node_added(tree, 0)

        goal_gap_sq, goal_r2 = p.goal_gap_sq, p.goal_radius_sq   # the goal test: goal_gap_sq(x) <= goal_r2
        low, high = space.low, space.high
        distance = space.distance
        step = self.step_size
        reach = step * (1.0 + 1e-9)  # connections up to step_size, float round-off included
        k_const = k_rrt(dim)
        motion_valid = checker.motion_valid
        goal_nodes: list[int] = []
        first_solution = first_solution_time = None
        closest, closest_d2 = 0, goal_gap_sq(p.start)
        valid = rejected = samples = 0
        record: list[Checkpoint] = []
        pending = list(reversed(cfg.checkpoints))
        next_checkpoint = pending.pop() if pending else -1
        sampler = InformedSampler(p.start, p.goal, low, high) if cfg.informed else None
        t0 = time.perf_counter()
        self.setup_time = t0 - started
        if closest_d2 <= goal_r2:
            goal_nodes.append(0)
            first_solution, first_solution_time = 0, self.setup_time

        while samples < cfg.max_samples:
            if deadline is not None and time.perf_counter() > deadline:
                break   # before the chunk's batched work, which can take milliseconds
            # whole chunks always, so a run is a prefix of any longer run with the same seed
            m = min(SAMPLE_CHUNK, cfg.max_samples - samples)
            if sampler is not None and goal_nodes:   # Informed RRT*, from the chunk after a solution
                c_best = float(tree.costs[np.asarray(goal_nodes)].min())
                x_rands = informed_samples(sampler, sample_rng, SAMPLE_CHUNK, c_best + p.goal_radius,
                                           p.goal, cfg.goal_bias)[:m]
            else:
                x_rands = draw_samples(sample_rng, SAMPLE_CHUNK, low, high, p.goal, cfg.goal_bias)[:m]
            lookahead = index.lookahead(x_rands)
            # the chunk's steers and their motion checks from the tree as it is, in one batch;
            # an iteration redoes its own only where a node added since is nearer (or the
            # steer says its proposal no longer holds)
            guess = lookahead.at_snapshot[:m]
            guess_new = steer.propose_chunk(tree, guess, x_rands[:m]) if batches else None
            if guess_new is not None:
                guess_ok = checker.motions_valid(tree.nodes[guess], guess_new)
                # iterations whose guessed node still holds and whose guessed motion is rejected
                # change nothing but the counters: runs of them are skipped in one step
                skippable = ~guess_ok
                guess_ok, guess = guess_ok.tolist(), guess.tolist()
            j = 0
            while j < m:
                if deadline is not None and time.perf_counter() > deadline:
                    break
                if samples == next_checkpoint:   # the state after `samples` iterations
                    record.append(self._checkpoint(samples, goal_nodes, valid, rejected))
                    next_checkpoint = pending.pop() if pending else -1
                if guess_new is not None and skippable[j]:
                    ahead = skippable[j:]
                    end = m if ahead.all() else j + int(ahead.argmin())
                    if next_checkpoint > samples:
                        end = min(end, j + next_checkpoint - samples)
                    stop = steer.reuse_until(j, end)
                    samples += stop - j
                    rejected += stop - j
                    if stop > j:
                        j = stop
                        continue
                samples += 1
                i_near = lookahead.nearest(j)
                x_near = tree.nodes[i_near]
                if guess_new is not None and i_near == guess[j] and steer.reuse(j):   # the guess holds
                    x_new, ok = guess_new[j], guess_ok[j]
                else:
                    x_new = steer.propose(tree, i_near, x_rands[j])
                    ok = motion_valid(x_near, x_new)
                j += 1
                if not ok:
                    rejected += 1
                    continue
                valid += 1
                d_near = distance(x_near, x_new)
                if d_near == 0.0:  # x_new is already a node: nothing to add
                    continue
                near, dist = index.k_nearest(x_new, rewire_neighbors(tree.n, k_const), reach)
                parent, cost = self._choose_parent(near, dist, i_near, d_near, x_new)
                i_new = tree.add(x_new, parent, cost)
                index.add(x_new)
                if guess_new is not None and j < m:   # later samples nearer the new node are no longer skippable
                    skippable[j:] &= lookahead.farther_than_snapshot(x_new, j, m)
                if tracks:
                    steer.node_added(tree, i_new)
                d2 = goal_gap_sq(x_new)
                if d2 <= goal_r2:
                    goal_nodes.append(i_new)
                    if first_solution is None:
                        first_solution = samples
                        first_solution_time = time.perf_counter() - started
                if d2 < closest_d2:
                    closest, closest_d2 = i_new, d2
                self._rewire(i_new, cost, near, dist)
            if j < m:
                break  # the deadline passed
            if self.on_progress is not None:
                best = float(tree.costs[np.asarray(goal_nodes)].min()) if goal_nodes else math.inf
                self.on_progress(samples, best)

        elapsed = time.perf_counter() - t0
        if samples == next_checkpoint:
            record.append(self._checkpoint(samples, goal_nodes, valid, rejected))
        if goal_nodes:
            ids = np.asarray(goal_nodes)
            end = int(ids[np.argmin(tree.costs[ids])])
            status = Status.EXACT
        else:
            end, status = closest, Status.APPROXIMATE
        return self._result(status, tree, end, samples, valid, rejected, elapsed, first_solution,
                            first_solution_time, tuple(record))

    def _checkpoint(self, samples: int, goal_nodes: list[int], valid: int, rejected: int) -> Checkpoint:
        costs = self.tree.costs
        best = float(costs[np.asarray(goal_nodes)].min()) if goal_nodes else math.inf
        return Checkpoint(samples, best, valid, rejected, self.tree.n, time.perf_counter() - self.started)

    def _choose_parent(self, near: np.ndarray, dist: np.ndarray, i_near: int, d_near: float,
                       x_new: np.ndarray) -> tuple[int, float]:
        """The cheapest neighbour whose edge to ``x_new`` is valid.

        ``x_near``'s edge is known valid, so only neighbours cheaper than it are
        checked: the cheapest alone first (the usual winner), then the rest in cost
        order in growing batches (4, 16, 64, ...), which keeps the number of checks
        close to a one-by-one lazy search while letting the backend vectorise.
        """
        costs = self.tree.costs
        cost = costs[i_near] + d_near
        if not near.size:
            return i_near, cost
        via = costs[near] + dist
        best = int(via.argmin())
        if via[best] >= cost - self.cost_eps:
            return i_near, cost
        nodes = self.tree.nodes
        if self.checker.motion_valid(nodes[near[best]], x_new):
            return int(near[best]), float(via[best])
        cheaper = (via < cost - self.cost_eps).nonzero()[0]
        order = cheaper[np.argsort(via[cheaper])]
        order = order[order != best]
        lo, size = 0, 4
        while lo < order.size:
            batch = order[lo:lo + size]
            ok = self.checker.motions_valid(nodes[near[batch]], x_new)
            if ok.any():
                first = batch[int(ok.argmax())]
                return int(near[first]), float(via[first])
            lo, size = lo + size, size * 4
        return i_near, cost

    def _rewire(self, i_new: int, cost: float, near: np.ndarray, dist: np.ndarray) -> None:
        """Make ``i_new`` the parent of every neighbour it makes cheaper (edge valid).

        Candidates are checked in one batch and applied in node order (so the result
        does not depend on the neighbour index's internal order); each one's cost is
        re-tested first, since moving an earlier one may have lowered it already.
        """
        tree = self.tree
        costs = tree.costs
        through = cost + dist
        better = (through < costs[near] - self.cost_eps).nonzero()[0]
        if not better.size:
            return
        if better.size > 1:
            better = better[np.argsort(near[better])]
        targets = near[better]
        ok = self.checker.motions_valid(tree.nodes[i_new], tree.nodes[targets])
        steer = self.steer if self.steer.tracks_nodes else None
        for t, c in zip(targets[ok].tolist(), through[better][ok].tolist()):
            if c < costs[t] - self.cost_eps:
                moved = tree.reparent(t, i_new, c)
                if steer is not None:
                    steer.parents_changed(tree, moved)

    def _result(self, status: Status, tree: SearchTree, end: int | None, samples: int,
                valid: int, rejected: int, elapsed: float, first: int | None,
                first_time: float | None = None, checkpoints: tuple[Checkpoint, ...] = ()) -> PlanResult:
        c = self.checker
        stats = Stats(samples=samples, valid_moves=valid, rejected_moves=rejected,
                      collision_checks=c.checks, nodes=tree.n, time_s=elapsed,
                      first_solution_sample=first, first_solution_time=first_time,
                      state_checks=c.state_checks, motion_checks=c.motion_checks,
                      checkpoints=checkpoints, steer_time_s=self.steer.time_s if self.bound else 0.0,
                      setup_time_s=self.setup_time,
                      field_time_s=self.steer.field_time_s if self.bound else 0.0)
        if end is None:
            path = np.empty((0, self.problem.dim))
            return PlanResult(status, path, math.inf, stats, tree.snapshot())
        path = tree.path_to(end)
        gd = math.sqrt(self.problem.goal_gap_sq(path[-1]))
        cost = float(tree.costs[end]) if status is Status.EXACT else math.inf
        return PlanResult(status, path, cost, stats, tree.snapshot(), goal_distance=gd)
