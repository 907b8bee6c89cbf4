"""Steering: where the tree grows toward, from its nearest node.

This is the one seam DeRRT* changes. The planner asks a steering object for the
new point (``propose``) and tells it when nodes appear or their parent changes,
so a steering that keeps per-node state (a sequence model's state) can cache it
on the tree. :class:`Steer` is the classic RRT* steer and keeps no state;
:class:`ModelSteer` is DeRRT*'s, and asks of its model only what :mod:`derrt.seam`
declares (testing each optional capability with ``isinstance``).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np

from . import _validate
from .clearance import clearance_map
from .exceptions import InvalidInputError, InvalidTypeError
from .observers import FieldObserver, Observer, ProposalObserver, RasterObserver, RowObserver
from .problem import Problem
from .seam import (
    CandidateObserving,
    CarriesSteering,
    ChainStepping,
    MayDeclineProposal,
    ProposalModel,
    RowScoring,
    SteeringSettings,
    default_steering,
    is_sequence_model,
)
from .spaces import RealVector, steer_point, steer_points, wrap_angle

if TYPE_CHECKING:
    from .tree import SearchTree

__all__ = ["SAMPLE_CHUNK", "CueSteer", "ModelSteer", "Steer", "steer_point", "steer_points"]

#: Samples per chunk: the planner draws samples, looks up their nearest nodes and asks for
#: batched proposals a chunk at a time, and a steer draws its own random numbers a chunk at a
#: time, so that the batched and the one-by-one loop spend the same draws on each iteration.
SAMPLE_CHUNK = 64


class Steer:
    """Classic RRT* steering: move from the nearest node toward ``x_rand`` by at most ``step_size``.

    **Extension points.** A steer of one's own subclasses this one (or :class:`ModelSteer`,
    :class:`CueSteer`) and overrides what it needs; each method says what the planner
    guarantees and what it expects back:

    - :meth:`bind` (once per plan, before anything else) and :meth:`preferred_step_size`;
    - :meth:`propose` -- *the* steer: the point to try from one node. It defines the tree;
      everything below only makes the same tree faster;
    - :meth:`propose_chunk`, :meth:`reuse`, :meth:`reuse_until` -- the batched path: a whole
      chunk's proposals at once, which must be what :meth:`propose` would give for each
      iteration whose nearest node still holds and that :meth:`reuse` accepts. The planner uses
      them only while they stand for the class's own ``propose``: a subclass that overrides
      ``propose`` but not ``propose_chunk`` (or ``reuse`` but not ``reuse_until``, below a
      class that wrote its own ``reuse_until``) is asked one by one, on every expansion
      (:attr:`batches`);
    - :meth:`node_added`, :meth:`parents_changed` -- node tracking, for a steer that keeps
      per-node state; called only while :attr:`tracks_nodes` is true, which a subclass that
      overrides either of them gets by default.
    """

    #: Whether the planner must call :meth:`node_added` / :meth:`parents_changed` (True by
    #: default for a class that overrides either, unless it sets this itself).
    tracks_nodes = False
    #: Whether the planner may use :meth:`propose_chunk` and the reuse methods: set per
    #: class from which class wrote each of them (see the class docstring).
    batches = True

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if ("node_added" in vars(cls) or "parents_changed" in vars(cls)) and "tracks_nodes" not in vars(cls):
            cls.tracks_nodes = True

        def owner(name: str) -> type:
            return next(c for c in cls.__mro__ if name in vars(c))

        if "batches" in vars(cls):   # said by the class itself
            return
        writes_propose, writes_chunk = owner("propose"), owner("propose_chunk")
        writes_reuse, writes_reuse_until = owner("reuse"), owner("reuse_until")
        cls.batches = issubclass(writes_chunk, writes_propose) and (
            writes_reuse_until is Steer or issubclass(writes_reuse_until, writes_reuse))
    #: Seconds spent steering in the last plan (a learned steer's own cost; 0 for the classic one).
    time_s = 0.0
    #: Seconds of the last ``bind`` spent on the distance-to-goal field (0: none; a lookup when it was kept).
    field_time_s = 0.0

    def preferred_step_size(self) -> float | None:
        """The steering range this steer plans best with when the caller gives none
        (None: the planner's default, a fraction of the world's diagonal)."""
        return None

    def raster_resolution(self) -> float | None:
        """The cell size of the map raster this steer reads (None: it reads none). A grid map
        drawn at another cell size is planned in these cells (:class:`derrt.rrtstar.ModelCells`)."""
        return None

    def bind(self, tree: SearchTree, step_size: float, rng: np.random.Generator,
             problem: object = None) -> None:
        """Called once per plan, before the first ``propose``. The classic steer moves in the
        problem's state space (``problem.space``: Euclidean, or SE(2) for a body that turns)."""
        self.step_size = step_size
        # without a problem (a caller of the old signature), the plane's Euclidean steer
        self.space = problem.space if isinstance(problem, Problem) else RealVector(tree.nodes[0], tree.nodes[0])

    def propose(self, tree: SearchTree, i_near: int, x_rand: np.ndarray) -> np.ndarray:
        """The point to try connecting from node ``i_near``."""
        return self.space.steer_point(tree.nodes[i_near], x_rand, self.step_size)

    def propose_chunk(self, tree: SearchTree, nears: np.ndarray, x_rands: np.ndarray) -> np.ndarray | None:
        """A chunk's proposals at once, one per sample ``x_rands[j]`` from node ``nears[j]`` (the
        nearest node in the tree as the chunk began), or None to be asked one by one.

        The planner checks their motions in one batch and takes proposal ``j`` where node
        ``nears[j]`` is still the nearest at iteration ``j`` and :meth:`reuse` agrees; elsewhere
        it calls :meth:`propose`. The classic steer is a pure function of the node and the
        sample, so a chunk is one array operation."""
        return self.space.steer_points(tree.nodes[nears], x_rands, self.step_size)

    def reuse(self, j: int) -> bool:
        """Whether iteration ``j``'s batched proposal is what :meth:`propose` would give now
        (its node still the nearest; the planner has checked that)."""
        return True

    def reuse_until(self, start: int, stop: int) -> int:
        """Spend iterations ``start, start + 1, ...`` of the chunk on their batched proposals for
        as long as :meth:`reuse` agrees, and return the first it refuses (``stop`` if none).

        The planner asks this for a run of iterations whose proposals it will reject (their
        nearest node still holds and their motion is invalid): nothing changes the tree or
        the steer's state between them, so a steer can answer for the whole run at once.
        This default asks :meth:`reuse` for each (none, when ``reuse`` is this class's)."""
        if type(self).reuse is Steer.reuse:
            return stop
        for j in range(start, stop):
            if not self.reuse(j):
                return j
        return stop

    def node_added(self, tree: SearchTree, i: int) -> None:
        """Node ``i`` was just added under ``tree.parents[i]``."""

    def parents_changed(self, tree: SearchTree, nodes: list[int]) -> None:
        """The root paths of ``nodes`` changed (rewiring moved their subtree)."""


class CueSteer(Steer):
    """RRT*'s steer pulled along the way to the goal: the distance field used without learning.

    With probability ``pull`` the step from the nearest node goes toward the way point of
    its cell in the geodesic distance-to-goal field (:mod:`derrt.distance_field`, the
    path around the obstacles ``lookahead`` steering ranges on), its direction turned by
    ``N(0, jitter^2)`` per axis so that two steps from one node differ, and at most
    ``step_size`` long -- unless that step ends in a field cell the tree has reached
    already (``frontier=True``): there the pull would only thicken the tree, so the step
    is the classic one toward the sample, as it is wherever the field has no way. RRT*
    is otherwise untouched (uniform samples, nearest node, choose-parent, rewire), so
    with ``pull=0`` it is RRT*, tree for tree.

    The field is computed in ``bind``, inside the plan's time (``Stats.field_time_s``),
    and kept on the world for later queries to the same goal. A step is a table lookup
    or two, and a chunk's steers are a few array operations; a batched step is retaken
    one by one when the cell it ends in was reached during the chunk, so the tree is the
    one the one-by-one steer grows.
    """

    #: The pull chosen on the procedural maps' val split at equal time (0.2 / 0.5 / 0.8 / 0.95 solved
    #: 40 / 45 / 48 / 47 of 60 in 0.5 s, RRT* 38; ``python benchmarks/maps.py --sweep cue``).
    PULL = 0.8

    def __init__(self, pull: float = PULL, *, jitter: float = 0.25, lookahead: float = 1.0,
                 frontier: bool = True) -> None:
        self.pull = _validate.probability("pull", pull)
        self.jitter = _validate.real("jitter", jitter, minimum=0.0)
        self.lookahead = _validate.real("lookahead", lookahead, minimum=0.0, strict=True)
        self.frontier = _validate.flag("frontier", frontier)
        # told of nodes for the frontier, or for a subclass's own node hooks
        hooks = type(self).node_added is not CueSteer.node_added or type(self).parents_changed is not \
            Steer.parents_changed
        self.tracks_nodes = self.frontier or hooks

    def bind(self, tree: SearchTree, step_size: float, rng: np.random.Generator, problem=None) -> None:
        from .distance_field import distance_field

        if not (isinstance(problem, Problem) and problem.turns):   # a body in SE(2) follows the field too
            _check_planar(problem, "CueSteer follows the problem's distance field",
                          "CueSteer follows a 2-D distance field", "plan it with the classic steer")
        super().bind(tree, step_size, rng, problem)
        t0 = time.perf_counter()
        self.field = distance_field(problem, self.lookahead * step_size)
        self.field_time_s = time.perf_counter() - t0
        self.reached = np.zeros(self.field.shape, dtype=bool)    # field cells holding a tree node
        self.rng = rng
        self._drawn = SAMPLE_CHUNK

    def _draw_chunk(self) -> None:
        n = SAMPLE_CHUNK
        self._pull = self.rng.random(n) < self.pull
        self._turn = self.jitter * self.rng.standard_normal((n, 2))
        if self.space.dim == 3:   # a body: arrive heading along the way on, or along the step itself
            self._along = self.rng.random(n) < 0.5
        self._drawn = 0

    def _steps(self, x_near: np.ndarray, x_rand: np.ndarray, j: slice) -> tuple[np.ndarray, np.ndarray]:
        """Rows of proposals from ``x_near`` (m, 2) with the draws ``j`` of the current chunk,
        and which of them are pulled along the field."""
        out = self.space.steer_points(x_near, x_rand, self.step_size)
        pulled = self._pull[j].copy()
        if not pulled.any():
            return out, pulled
        rows = pulled.nonzero()[0]
        xy = x_near[rows, :2]
        way = self.field.way(xy) - xy
        length = np.hypot(way[:, 0], way[:, 1])
        with np.errstate(invalid="ignore", divide="ignore"):      # NaN: no way; 0: at the way point
            direction = way / length[:, None] + self._turn[j][rows]
            norm = np.hypot(direction[:, 0], direction[:, 1])
            move = direction * (np.minimum(length, self.step_size) / norm)[:, None]
            if self.space.dim == 3:   # a body: its long axis along the way, then the step in SE(2)
                to = xy + move
                ahead = self.field.way(to) - to   # the way on from there: the heading to arrive with
                ahead[~self._along[j][rows]] = np.nan
                target = self.space.steer_points(x_near[rows], _facing(x_near[rows], to, ahead), self.step_size)
            else:
                target = x_near[rows] + move
        # no way here (NaN), already at the way point, or (frontier) into a reached cell: classic
        ok = np.isfinite(target).all(axis=1) & (length > 0.0)
        if self.frontier:
            ok[ok] = ~self.reached[self.field.cells(target[ok])]
        pulled[rows[~ok]] = False
        out[rows[ok]] = target[ok]
        return out, pulled

    def propose(self, tree: SearchTree, i_near: int, x_rand: np.ndarray) -> np.ndarray:
        if self._drawn == SAMPLE_CHUNK:
            self._draw_chunk()
        j = self._drawn
        self._drawn = j + 1
        return self._steps(tree.nodes[i_near][None], x_rand[None], slice(j, j + 1))[0][0]

    def propose_chunk(self, tree: SearchTree, nears: np.ndarray, x_rands: np.ndarray) -> np.ndarray | None:
        self._draw_chunk()
        points, pulled = self._steps(tree.nodes[nears], x_rands, slice(0, len(nears)))
        if self.frontier:   # a pulled step is retaken if its cell is reached before its iteration
            self._chunk_points, self._chunk_pulled = points, pulled
        return points

    def reuse(self, j: int) -> bool:
        return self.reuse_until(j, j + 1) == j + 1

    def reuse_until(self, start: int, stop: int) -> int:
        # a pull whose cell was reached during the chunk: propose() refuses that pull now
        if self.frontier:
            ends = self.field.cells(self._chunk_points[start:stop])
            refused = self._chunk_pulled[start:stop] & self.reached[ends]
            if refused.any():
                stop = start + int(refused.argmax())
        self._drawn += stop - start
        return stop

    def node_added(self, tree: SearchTree, i: int) -> None:
        if self.frontier:
            self.reached[self.field.cells(tree.nodes[i])] = True


#: A pulled step in SE(2) whose body is turned more than this (radians) from the way turns in place.
TURN_FIRST = 0.15


def _facing(poses: np.ndarray, to: np.ndarray, ahead: np.ndarray | None = None) -> np.ndarray:
    """The pulled poses toward positions ``to``: heading along ``ahead`` (the way on from ``to``;
    where it has none, the way from ``poses`` to ``to``), forwards or backwards, whichever turns
    less (the body's x axis along the way: what passes a door). A body turned more than
    :data:`TURN_FIRST` from that heading first turns in place, since turning while moving swings
    it sideways into a door's frame."""
    d = to - poses[:, :2]
    if ahead is not None:
        on = np.isfinite(ahead).all(axis=1) & (np.abs(ahead).sum(axis=1) > 0)
        d = np.where(on[:, None], ahead, d)
    heading = np.arctan2(d[:, 1], d[:, 0])
    back = np.abs(wrap_angle(heading - poses[:, 2])) > 0.5 * math.pi
    heading[back] += math.pi
    heading = wrap_angle(heading)
    turn_first = np.abs(wrap_angle(heading - poses[:, 2])) > TURN_FIRST
    return np.column_stack([np.where(turn_first[:, None], poses[:, :2], to), heading])


class ModelSteer(Steer):
    """DeRRT*'s steer: a sequence model picks the new point inside the steering ball.

    ``mode="candidates"`` (the paper's scheme): from the nearest node it draws
    ``k - 1`` points uniformly in the disc of radius ``step_size`` around it, plus the
    classic point ``mu``; candidates outside the bounds are never drawn. The model scores
    all of them in one call, given the state cached on the node. The choice is
    sampled from a mixture of two distributions over the candidates::

        p = w * q_classic + (1 - w) * q_model
        q_model   ∝ exp(model log-likelihood)
        q_classic ∝ exp(-|c - mu|^2 / (2 (sigma * step_size)^2))

    ``w = classic_weight`` keeps some of RRT*'s exploration (w = 1 is nearly RRT*;
    w = 0 trusts the model alone). Mixing *distributions over the candidates* makes
    the weight mean the same whatever the model's density scale. ``argmax=True``
    takes the most likely candidate instead of sampling (the paper samples).

    ``mode="proposal"`` (a :class:`~derrt.seam.ProposalModel` whose observer is a
    :class:`~derrt.observers.ProposalObserver`, the GRUs) draws the point
    directly from the limit of that scheme as ``k`` grows: with probability ``w`` from
    ``N(mu, sigma * step_size)``, else from the model's Gaussian (mixture) over the next
    step, each restricted to the steering ball and the bounds by rejection (16 tries;
    if none lands inside, the first draw is pulled back onto the ball's edge, or ``mu``
    for the classic part). No candidates are scored, so it costs one small draw.

    ``k``, ``classic_weight``, ``step_size`` and ``mode`` left as ``None`` come from the
    model's carried settings (``model.steering_``, chosen on val by its recipe); an
    explicit value always wins.

    A problem that is not 2-D, or a grid world drawn at another cell size than the
    raster the model's observer watches (:class:`~derrt.observers.RasterObserver`), is
    refused when the steer is bound to it, before planning; :func:`derrt.plan` plans such
    a map in the model's cells by itself (:class:`derrt.rrtstar.ModelCells`).

    Every tree node caches the model state reached there, brought up to date
    lazily: a new node takes the chosen candidate's next state when its parent is
    the node it was steered from and the model scored it (a model whose ``score``
    returns no next states, like the GRU, a classic-part draw and proposal mode have
    it computed on first expansion instead); otherwise
    (choose-parent picked another parent), and for every node of a subtree that
    rewiring moved, the cached state is marked stale and recomputed from the
    nearest up-to-date ancestor when the node is next expanded (:meth:`state`).
    Most nodes are never expanded again, so this costs far less than recomputing
    eagerly (docs/notes.md). ``time_s`` is the wall-clock time spent in the
    steer during the planning loop (proposals, state upkeep, node bookkeeping),
    reported as ``Stats.steer_time_s``; the root's state (in ``bind``) is setup
    (``Stats.setup_time_s``).

    **Batched across expansions** (``batch=True``, the default, for the candidates
    mode of models that score rows, :class:`derrt.seam.RowScoring`): for each
    chunk of samples the planner passes the nearest nodes in the tree as it stood
    (:meth:`propose_chunk`); their stale states are brought up to date a tree level
    at a time, all candidates of all expansions are observed and scored in one model
    call and the choices drawn in a few array operations, and the planner checks all
    the chosen motions in one batch. Iteration ``j`` takes its precomputed proposal
    when its nearest node is still the guessed one and that node's state has not
    changed since (rewiring did not move it); otherwise it proposes one by one, from
    the same random draws. Each row's observations, scores and draw are the one-by-one
    steer's bit for bit; states refreshed for many nodes at once agree with one node's
    to rounding (1e-16), which could change a draw only by landing within that of a
    boundary. So the tree is the same as with ``batch=False`` for the same seed (tested
    for every model kind, and checked against the previous release's trees).
    """

    tracks_nodes = True
    #: Chunks are batched once the tree has this many nodes: in a smaller tree most of a
    #: chunk's samples find a node added during the chunk nearer than the guessed one.
    BATCH_NODES = 16
    #: Rejection-sampling tries per proposal-mode draw.
    TRIES = 16

    def __init__(self, model, k: int | None = None, classic_weight: float | None = None,
                 classic_sigma: float = 0.25, argmax: bool = False, *, step_size: float | None = None,
                 mode: str | None = None, clearance: bool | None = None, batch: bool = True) -> None:
        if not is_sequence_model(model):
            raise InvalidTypeError(
                f"model must be a derrt sequence model (see derrt.seam.SequenceModel), got "
                f"{type(model).__name__}: {model!r}")
        if not isinstance(model.observer, Observer):
            raise InvalidTypeError(f"model.observer must be a derrt observer (see derrt.observers.Observer), "
                                   f"got {model.observer!r}")
        carried = model.steering_ if isinstance(model, CarriesSteering) else None
        if carried is None:   # a model that carries none: the defaults
            carried = default_steering(model)
        elif not isinstance(carried, SteeringSettings):
            raise InvalidTypeError(f"model.steering_ must be a derrt.models.SteeringSettings, got {carried!r}")
        self.model = model
        self.settings = carried.override(k=k, classic_weight=classic_weight, step_size=step_size, mode=mode,
                                         clearance=clearance)
        self.k, self.classic_weight = self.settings.k, self.settings.classic_weight
        self.mode = self.settings.mode
        if self.settings.clearance and self.mode != "candidates":
            if clearance:   # asked for: an error; carried by the model: proposal mode has no candidates
                raise InvalidInputError("clearance=True keeps the model's choice to certified candidates: it "
                                        "needs mode='candidates'")
            self.settings = self.settings.override(clearance=False)
        if self.mode == "proposal":
            _check_proposal(model)
        self.classic_sigma = _validate.real("classic_sigma", classic_sigma, minimum=0.0, strict=True)
        self.argmax = _validate.flag("argmax", argmax)
        if argmax and self.mode == "proposal":
            raise InvalidInputError("argmax=True picks among candidates: it needs mode='candidates'")
        self.batch = _validate.flag("batch", batch)

    def preferred_step_size(self) -> float | None:
        return self.settings.step_size

    def raster_resolution(self) -> float | None:
        observer = self.model.observer
        return float(observer.resolution) if isinstance(observer, RasterObserver) else None

    def bind(self, tree: SearchTree, step_size: float, rng: np.random.Generator, problem=None) -> None:
        _check_problem(self.model, problem)
        super().bind(tree, step_size, rng, problem)
        self.rng = rng
        self.problem = problem
        self.time_s = 0.0   # per plan, from the first propose (the planner's clock starts after bind)
        self.field_time_s = 0.0
        observer = self.model.observer
        if isinstance(observer, FieldObserver) and observer.cue:   # the field first, timed on its own
            t0 = time.perf_counter()
            observer.distance_field(problem, step_size)
            self.field_time_s = time.perf_counter() - t0
        # the walls' clearance, for keeping the model's choice to motions surely free (setup)
        self._clearance = clearance_map(problem.world, problem.robot_radius) if self.settings.clearance else None
        root = np.asarray(self.model.initial_state(problem, step_size), dtype=float)
        self.tree = tree
        self.states = np.empty((len(tree.costs), root.shape[0]))
        self.states[0] = root
        self.fresh = np.zeros(len(tree.costs), dtype=bool)   # states[i] is up to date
        self.fresh[0] = True
        self.recomputed = 0  # states computed lazily: after a parent change, or deferred by the model
        self.deferred = 0    # new nodes with no next state from their expansion (a model that gives none,
        # a classic-part draw, proposal mode): computed on first expansion
        self.invalidated = 0  # states an eager update would have recomputed
        self._pending: tuple[int, np.ndarray, np.ndarray] | None = None
        self.scored = 0  # candidates scored (one model call per expansion); proposal mode: model draws
        self._low, self._high = problem.world.low, problem.world.high
        self._low_list, self._high_list = self._low.tolist(), self._high.tolist()
        self._classic_scale = 1.0 / (2.0 * (self.classic_sigma * step_size) ** 2)
        # a model may need less of the candidates than the observer's full observation
        self._observe = self.model.observe_candidates if isinstance(self.model, CandidateObserving) \
            else self.model.observer.observe
        self._drawn = SAMPLE_CHUNK   # draws used of the current chunk
        self._next_states = None        # the last scoring's next states (None: not scored)
        # models that split a step's observation into the step and what its end point
        # gives (exact only for an observer whose features after the step depend on the
        # end point alone) have the latter cached per node
        self._chains = isinstance(self.model, ChainStepping) and self.model.observer.point_features is True
        if self._chains:
            root_code = self.model.point_codes(problem, problem.start[None], step_size)
            self.codes = np.empty((len(tree.costs), root_code.shape[1]))
            self.codes[0] = root_code[0]
            # cheap codes are computed for all new nodes at once, costly ones node by node
            self._batch_codes = bool(self.model.cheap_point_codes)
            self._coded = 1   # batched: nodes 0 .. _coded - 1 have their point codes
            self.has_code = np.zeros(len(tree.costs), dtype=bool)   # node by node
            self.has_code[0] = True
        # the batched steer: candidates mode, sampled choices, a model and observer that do rows
        self._rows = self.batch and self.mode == "candidates" and not self.argmax \
            and isinstance(self.model, RowScoring) and isinstance(self.model.observer, RowObserver)
        self.dirty = np.zeros(len(tree.costs), dtype=bool)   # state changed since the chunk began
        self._chunk: tuple | None = None

    def _draw_chunk(self) -> None:
        """The random numbers of the next SAMPLE_CHUNK iterations, in a few calls."""
        n, rng = SAMPLE_CHUNK, self.rng
        if self.mode == "candidates":
            u = rng.random((2, n, self.k))            # radius and angle draws; [:, :, 0] unused (mu)
            radius = self.step_size * np.sqrt(u[0])
            angle = (2.0 * np.pi) * u[1]
            self._offsets = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=2)   # (n, k, 2)
            self._pick = rng.random(n).tolist()
        else:
            self._pick = rng.random(n).tolist()                              # classic or model
            self._normal = rng.standard_normal((n, self.TRIES, 2))
            self._component = rng.random((n, self.TRIES))
        self._drawn = 0

    def propose(self, tree: SearchTree, i_near: int, x_rand: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        if self._drawn == SAMPLE_CHUNK:
            self._draw_chunk()
        j = self._drawn
        self._drawn = j + 1
        x_near = tree.nodes[i_near]
        mu = steer_point(x_near, x_rand, self.step_size)
        if self.mode == "proposal":
            x_new = self._propose_directly(i_near, x_near, mu, j)
        else:
            x_new = self._propose_candidates(i_near, x_near, mu, j)
        self.time_s += time.perf_counter() - t0
        return x_new

    def propose_chunk(self, tree: SearchTree, nears: np.ndarray, x_rands: np.ndarray) -> np.ndarray | None:
        if not self._rows or tree.n < self.BATCH_NODES:
            return None
        t0 = time.perf_counter()
        self._draw_chunk()
        m, k, w, step = len(nears), self.k, self.classic_weight, self.step_size
        x_near = tree.nodes[nears]
        mu = steer_points(x_near, x_rands, step)
        candidates = x_near[:, None, :] + self._offsets[:m]                     # (m, k, 2)
        candidates[:, 0] = mu
        u = np.asarray(self._pick[:m])
        classic = u < w
        # a ball that crosses the bounds keeps its candidates outside them out of the draw:
        # the model's part masks them (and the observer sees them clipped onto the map); the
        # classic part renormalises over the rest, row by row as the one-by-one steer does
        # (a sum over fewer terms rounds otherwise)
        inside = ((self._low <= x_near - step) & (x_near + step <= self._high)).all(axis=1)
        chosen = np.zeros(m, dtype=np.intp)
        next_states = None
        r = (classic & inside).nonzero()[0]
        if r.size:   # the mixture's classic part: the model is not consulted
            d = candidates[r] - mu[r, None]
            z = -(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) * self._classic_scale
            e = np.exp(z - z.max(axis=1, keepdims=True))
            chosen[r] = _draw_rows(np.cumsum(e / e.sum(axis=1, keepdims=True), axis=1), u[r] / w)
        for i in (classic & ~inside).nonzero()[0].tolist():
            chosen[i] = self._classic_draw(candidates[i], mu[i], self._in_bounds(candidates[i]), float(u[i]) / w)
        scored = ~classic
        r = scored.nonzero()[0]
        if r.size:
            nodes = nears[r]
            self._refresh(np.unique(nodes))
            seen = self._observed(candidates[r], inside[r])
            features = self.model.observe_rows(self.problem, x_near[r], seen, step)
            log_p, nxt = self.model.score_rows(self.states[nodes], x_near[r], seen, mu[r], features)
            valid = self._drawable(x_near[r], candidates[r], inside[r])
            chosen[r] = self._model_draw(np.array(log_p, dtype=float), valid, (u[r] - w) / (1.0 - w))
            self.scored += len(r) * k
            if nxt is not None:
                next_states = np.empty((m, nxt.shape[-1]))
                next_states[r] = nxt[np.arange(len(r)), chosen[r]]
        points = candidates[np.arange(m), chosen]
        self.dirty[nears] = False
        self._chunk = (nears.tolist(), points, scored.tolist(), next_states)
        self._chunk_arrays = (nears, scored)
        self.time_s += time.perf_counter() - t0
        return points

    def reuse(self, j: int) -> bool:
        nears, points, scored, next_states = self._chunk
        i = nears[j]
        if scored[j] and self.dirty[i]:     # rewiring moved the node: its state is not the one scored
            return False
        self._drawn += 1     # iteration j's draws are spent
        self._pending = (i, points[j], next_states[j] if scored[j] and next_states is not None else None)
        return True

    def reuse_until(self, start: int, stop: int) -> int:
        nears, scored = self._chunk_arrays
        moved = scored[start:stop] & self.dirty[nears[start:stop]]
        if moved.any():
            stop = start + int(moved.argmax())
        self._drawn += stop - start
        self._pending = None     # a rejected proposal leaves no node to take its state
        return stop

    def _refresh(self, nodes: np.ndarray) -> None:
        """Bring the states of ``nodes`` up to date: the stale ones and their stale ancestors,
        a level of the tree at a time from the root side (:meth:`_step_states`), or for one
        node's chain of a chain model all at once (:meth:`_step_chain`). The one way states are
        recomputed, for one node (:meth:`state`) as for a chunk's."""
        fresh, parents = self.fresh, self.tree.parents
        todo = nodes[~fresh[nodes]]
        if not todo.size:
            return
        if len(todo) == 1:   # one node's stale chain (the usual case): stepped as one chain
            chain, i = [], int(todo[0])
            while not fresh[i]:
                chain.append(i)
                i = int(parents[i])
            order = np.array(chain[::-1])     # root side first
            self.states[order] = self._step_chain(order)
            fresh[order] = True
            self.recomputed += len(order)
            return
        levels = [todo]
        while True:   # level l + 1: the stale parents of level l (a node may sit in several)
            up = parents[levels[-1]]
            up = np.unique(up[~fresh[up]])
            if not up.size:
                break
            levels.append(up)
        for level in reversed(levels):
            order = level[~fresh[level]]      # every parent is fresh by now
            if order.size:
                self.states[order] = self._step_states(order)
                fresh[order] = True
                self.recomputed += len(order)

    def _step_chain(self, order: np.ndarray) -> np.ndarray:
        """The states along a chain of nodes ``order`` (each the child of the one before, the
        first's parent fresh): one call for a chain model
        (:meth:`~derrt.seam.ChainStepping.advance_chain`), else one observer call for the chain
        and ``advance`` step by step (the observations do not depend on the states)."""
        model, problem, step = self.model, self.problem, self.step_size
        par = self.tree.parents[order]
        starts, ends = self.tree.nodes[par], self.tree.nodes[order]
        if self._chains:
            self._ensure_codes(order)
            return model.advance_chain(self.states[par[0]], model.observer.steps(problem, starts, ends, step),
                                       self.codes[order])
        features = model.observer.observe(problem, starts, ends, step)
        states, state = np.empty((len(order), self.states.shape[1])), self.states[par[0]]
        for j, (a, b, f) in enumerate(zip(starts, ends, features)):
            states[j] = state = model.advance(state, a, b, f)
        return states

    def _step_states(self, order: np.ndarray) -> np.ndarray:
        """The states of nodes ``order`` from their parents' (fresh) ones: one model call for a
        model that steps rows (a chain model's ``advance_rows``, or a row scorer's next state of
        the one candidate), else ``advance`` node by node after one observer call."""
        model, problem, step = self.model, self.problem, self.step_size
        par = self.tree.parents[order]
        starts, ends = self.tree.nodes[par], self.tree.nodes[order]
        if self._chains:
            self._ensure_codes(order)
            steps = model.observer.steps(problem, starts, ends, step)
            return model.advance_rows(self.states[par], steps, self.codes[order])
        features = model.observer.observe(problem, starts, ends, step)
        if self._rows:
            _, nxt = model.score_rows(self.states[par], starts, ends[:, None], None, features[:, None])
            if nxt is not None:
                return nxt[:, 0]
        return np.array([model.advance(self.states[p], a, b, f)
                         for p, a, b, f in zip(par.tolist(), starts, ends, features)])

    def _ensure_codes(self, order: np.ndarray) -> None:
        """The point codes of the nodes ``order``: cheap ones for every node added since the
        last call at once, costly ones (a CNN) for these nodes only."""
        model = self.model
        if self._batch_codes:
            if order.max() >= self._coded:   # nodes only get added
                new = slice(self._coded, self.tree.n)
                self.codes[new] = model.point_codes(self.problem, self.tree.nodes[new], self.step_size)
                self._coded = self.tree.n
        else:
            missing = order[~self.has_code[order]]
            if missing.size:
                self.codes[missing] = model.point_codes(self.problem, self.tree.nodes[missing], self.step_size)
                self.has_code[missing] = True

    def _propose_candidates(self, i_near: int, x_near: np.ndarray, mu: np.ndarray, j: int) -> np.ndarray:
        """One expansion's choice, by the batched path's rules on a batch of one row."""
        candidates = x_near + self._offsets[j]       # (k, 2): mu first, then the ball
        candidates[0] = mu
        inside = self._ball_inside(x_near, self.step_size)
        in_bounds = None if inside else self._in_bounds(candidates)
        w, u = self.classic_weight, self._pick[j]
        self._next_states = None
        if u < w and not self.argmax:
            # the mixture's classic part, drawn with probability w (u / w is uniform again):
            # the model is not consulted, its state not needed
            i = self._classic_draw(candidates, mu, in_bounds, u / w)
        else:
            log_p = self._score(i_near, x_near, candidates, mu, inside)
            valid = None if inside and self._clearance is None else \
                self._drawable(x_near[None], candidates[None], np.array([inside]))
            if self.argmax:
                masked = log_p if valid is None else np.where(valid[0], log_p, -np.inf)
                i = int(self.choice_probabilities(masked, candidates, mu, in_bounds).argmax())
            else:
                i = int(self._model_draw(log_p[None], valid, np.array([(u - w) / (1.0 - w)]))[0])
        chosen = candidates[i]
        next_states = self._next_states
        self._pending = (i_near, chosen, None if next_states is None else next_states[i])
        return chosen.copy()

    def _observed(self, candidates: np.ndarray, inside: np.ndarray) -> np.ndarray:
        """The candidates as the observer sees them: (..., k, 2), those of a ball that crosses the
        bounds clipped into them. An off-map candidate is never drawn by the model's part (its
        score is masked), so the clip changes no choice; it keeps every observer on the map."""
        if inside.all():
            return candidates
        return np.where(inside[..., None, None], candidates, np.clip(candidates, self._low, self._high))

    def _drawable(self, x_near: np.ndarray, candidates: np.ndarray, inside: np.ndarray) -> np.ndarray | None:
        """Which of (B, k) candidates the model's part may draw (None: all): those inside the
        bounds, and with ``clearance`` on, of those the ones whose motion the clearance map
        certifies free, in rows where it certifies any."""
        valid = None
        if not inside.all():
            valid = np.ones(candidates.shape[:2], dtype=bool)
            valid[~inside] = self._in_bounds(candidates[~inside])
        if self._clearance is not None:
            free = self._clearance.certified(x_near[:, None, :], candidates)
            if valid is not None:
                free &= valid
            some = free.any(axis=1)
            if some.any():
                valid = np.where(some[:, None], free, True if valid is None else valid)
        return valid

    @staticmethod
    def _model_draw(log_p: np.ndarray, valid: np.ndarray | None, v: np.ndarray) -> np.ndarray:
        """The model's part of the mixture: per row of (B, k) log-likelihoods, a candidate drawn
        in proportion to its likelihood with (B,) uniforms ``v``, never one ``valid`` rules out
        (uniform over the drawable ones where all of them are impossible)."""
        if len(log_p) == 1:   # one expansion (the one-by-one steer): the same rule on 1-D arrays, cheaper
            row, keep = log_p[0], slice(None) if valid is None else valid[0]
            if valid is not None:
                row = np.where(keep, row, -np.inf)
            top = row.max()
            if np.isfinite(top):
                cumulative = np.cumsum(np.exp(row - top))
            else:
                cumulative = np.zeros(len(row))
                cumulative[keep] = _softmax(row[keep])
                cumulative = np.cumsum(cumulative)
            i = _draw(cumulative, float(v[0]))
            return np.array([i if valid is None else min(i, int(keep.nonzero()[0][-1]))])
        last = None
        if valid is not None:
            log_p = np.where(valid, log_p, -np.inf)
            last = log_p.shape[1] - 1 - valid[:, ::-1].argmax(axis=1)      # the last candidate kept
        top = log_p.max(axis=1)
        finite = np.isfinite(top)
        if finite.all():   # unnormalised: the draw scales by the total
            e = np.exp(log_p - top[:, None])
        else:              # all impossible (or NaN) in some rows: a softmax there, NaN impossible
            e = np.zeros(log_p.shape)
            e[finite] = np.exp(log_p[finite] - top[finite, None])
            for i in (~finite).nonzero()[0]:
                keep = slice(None) if valid is None else valid[i]
                e[i, keep] = _softmax(log_p[i, keep])
        return _draw_rows(np.cumsum(e, axis=1), v, last)

    def _classic_draw(self, candidates: np.ndarray, mu: np.ndarray, in_bounds: np.ndarray | None,
                      v: float) -> int:
        """The mixture's classic part for one expansion: a candidate drawn from N(mu, sigma *
        step_size) renormalised over the in-bounds ones (all, where ``in_bounds`` is None)."""
        if in_bounds is None:
            return _draw(np.cumsum(self._classic_probabilities(candidates, mu)), v)
        kept = in_bounds.nonzero()[0]
        return int(kept[_draw(np.cumsum(self._classic_probabilities(candidates[kept], mu)), v)])

    def _score(self, i_near: int, x_near: np.ndarray, candidates: np.ndarray, mu: np.ndarray,
               inside: bool) -> np.ndarray:
        """The model's log-likelihood of each candidate (its next states kept for the chosen one)."""
        seen = candidates if inside else self._observed(candidates, np.array(inside))
        features = self._observe(self.problem, x_near, seen, self.step_size)
        log_p, self._next_states = self.model.score(self.state(i_near), x_near, seen, mu, features)
        self.scored += len(candidates)
        return np.asarray(log_p, dtype=float)

    def _propose_directly(self, i_near: int, x_near: np.ndarray, mu: np.ndarray, j: int) -> np.ndarray:
        step = self.step_size
        z = self._normal[j]                                                 # (TRIES, 2)
        if self._pick[j] < self.classic_weight:
            points = mu + (self.classic_sigma * step) * z
            d = points - x_near
            ok = (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] <= step * step) & self._in_bounds(points)
            x_new = points[int(ok.argmax())] if ok.any() else mu
        else:
            means, log_sd = self.model.proposal(self.state(i_near))
            c = (self._component[j] * len(means)).astype(int) if len(means) > 1 else 0
            steps = means[c] + np.exp(log_sd[c]) * z
            inside = steps[:, 0] * steps[:, 0] + steps[:, 1] * steps[:, 1] <= 1.0
            points = self.model.observer.unstep(self.problem, x_near, steps, step)
            ok = inside & self._in_bounds(points)
            if ok.any():
                x_new = points[int(ok.argmax())]
            else:   # the model puts (almost) no mass in the ball: its first draw, on the ball's edge
                s = steps[0] / max(float(np.hypot(*steps[0])), 1.0)
                x_new = self.model.observer.unstep(self.problem, x_near, s[None], step)[0]
                if not self._in_bounds(x_new[None])[0]:
                    x_new = mu
        self.scored += 1
        self._pending = (i_near, x_new, None)
        return x_new.copy()

    def _in_bounds(self, points: np.ndarray) -> np.ndarray:
        return ((points >= self._low) & (points <= self._high)).all(axis=-1)

    def _ball_inside(self, x: np.ndarray, r: float) -> bool:
        lo, hi = self._low_list, self._high_list
        return lo[0] <= x[0] - r and x[0] + r <= hi[0] and lo[1] <= x[1] - r and x[1] + r <= hi[1]

    def choice_probabilities(self, log_p: np.ndarray, candidates: np.ndarray, mu: np.ndarray,
                             in_bounds: np.ndarray | None = None) -> np.ndarray:
        """The mixture ``w q_classic + (1 - w) q_model`` over the candidates (sums to 1); the
        classic part over the ``in_bounds`` ones only (all, where None)."""
        w = self.classic_weight
        if w == 0.0:
            return _softmax(log_p)
        if in_bounds is None:
            classic = self._classic_probabilities(candidates, mu)
        else:
            classic = np.zeros(len(candidates))
            classic[in_bounds] = self._classic_probabilities(candidates[in_bounds], mu)
        return classic if w == 1.0 else w * classic + (1.0 - w) * _softmax(log_p)

    def _classic_probabilities(self, candidates: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """``q_classic``: N(mu, sigma * step_size) normalised over the candidates."""
        d = candidates - mu
        return _softmax(-(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) * self._classic_scale)

    def node_added(self, tree: SearchTree, i: int) -> None:
        t0 = time.perf_counter()
        self._node_added(tree, i)
        self.time_s += time.perf_counter() - t0

    def _node_added(self, tree: SearchTree, i: int) -> None:
        if i >= len(self.states):
            n = len(self.states)
            self.states = np.concatenate([self.states, np.empty_like(self.states)])
            self.fresh = np.concatenate([self.fresh, np.zeros(n, dtype=bool)])
            self.dirty = np.concatenate([self.dirty, np.zeros(n, dtype=bool)])
            if self._chains:
                self.codes = np.concatenate([self.codes, np.empty_like(self.codes)])
                self.has_code = np.concatenate([self.has_code, np.zeros(n, dtype=bool)])
        if tree.parents[i] < 0:   # the root: its state was set in bind()
            return
        pending = self._pending
        self._pending = None
        if pending is not None and pending[0] == tree.parents[i] and np.array_equal(pending[1], tree.nodes[i]):
            if pending[2] is None:      # the model computes next states on demand
                self.fresh[i] = False
                self.deferred += 1
            else:
                self.states[i] = pending[2]
                self.fresh[i] = True
        else:
            self.fresh[i] = False
            self.invalidated += 1

    def parents_changed(self, tree: SearchTree, nodes: list[int]) -> None:
        t0 = time.perf_counter()
        self.fresh[nodes] = False
        self.dirty[nodes] = True
        self.invalidated += len(nodes)
        self.time_s += time.perf_counter() - t0

    def state(self, i: int) -> np.ndarray:
        """Node ``i``'s model state, recomputing stale ones from the nearest fresh ancestor."""
        if not self.fresh[i]:
            self._refresh(np.array([i]))
        return self.states[i]


def _check_proposal(model: object) -> None:
    """Refuse ``mode="proposal"`` for a model or observer without what it draws with, naming it."""
    missing = []
    if not isinstance(model, ProposalModel):
        missing.append(f"{type(model).__name__} has no proposal(state) (derrt.seam.ProposalModel)")
    elif isinstance(model, MayDeclineProposal) and model.cannot_propose_because is not None:
        missing.append(f"this {type(model).__name__} cannot propose ({model.cannot_propose_because})")
    if not isinstance(model.observer, ProposalObserver):
        missing.append(f"its observer {type(model.observer).__name__} has no unstep() "
                       "(derrt.observers.ProposalObserver)")
    if missing:
        raise InvalidInputError(f"mode='proposal' draws the next step from the model's own distribution and "
                                f"maps it back to a point, but {' and '.join(missing)}: use mode='candidates'")


def _check_planar(problem: object, needs: str, planar: str, instead: str) -> None:
    """Refuse what a 2-D steer cannot bind to: not a Problem (``needs``: why it needs one), or
    not in the plane (``planar``: why; ``instead``: what to do)."""
    if not isinstance(problem, Problem):
        raise InvalidTypeError(f"{needs}: bind() needs a derrt.Problem, got {problem!r}")
    if problem.dim != 2:
        raise InvalidInputError(f"{planar}, but this problem has dimension {problem.dim}: {instead}")


def _check_problem(model: object, problem: Problem) -> None:
    """Refuse, before planning, a problem the model cannot steer in: one not in the plane
    (the candidates, the steering ball and every observer are 2-D), or a grid world drawn
    at another cell size than the raster the model watches (its steps would be learnt in
    other units)."""
    name = type(model).__name__
    if isinstance(problem, Problem) and problem.turns:
        raise InvalidInputError(f"{name} steers a point in the plane (2-D candidates and observations), and this "
                                "problem's polygon footprint plans in SE(2): plan it without a model, or with "
                                "steer=derrt.CueSteer(), which follows the way to the goal in SE(2)")
    _check_planar(problem, f"{name} steers from the problem it plans (its observer reads the world)",
                  f"{name} steers in the plane (2-D candidates and observations)", "plan it without a model")
    observer, world = model.observer, problem.world
    if isinstance(observer, RasterObserver) and world.cell_size is not None \
            and not math.isclose(world.cell_size, observer.resolution, rel_tol=1e-9):
        res = observer.resolution
        raise InvalidInputError(
            f"{name}'s {observer.name} observer watches the map at {res:g} unit{'' if res == 1 else 's'} per "
            f"cell, this map has {world.cell_size:g} units per cell: derrt.plan(problem, model=...) plans it "
            f"in the model's cells by itself; a steer bound by hand (or planned with checker=) needs the map "
            f"loaded with resolution={res:g} and origin=(0, 0), and the start and goal in cells too "
            f"((x - origin) / {world.cell_size:g}, origin {tuple(world.low.tolist())}) and the radii "
            f"(length / {world.cell_size:g})")


def _draw(cumulative: np.ndarray, u: float) -> int:
    """The first index whose cumulative weight exceeds ``u`` x the total: never a zero-weight one."""
    return min(int(cumulative.searchsorted(u * cumulative[-1], side="right")), len(cumulative) - 1)


def _draw_rows(cumulative: np.ndarray, u: np.ndarray, last: np.ndarray | None = None) -> np.ndarray:
    """:func:`_draw` for each row of (B, k) cumulative weights and (B,) uniforms; ``last``: per
    row, the last index that may be drawn (default k - 1)."""
    target = u * cumulative[:, -1]
    drawn = (cumulative <= target[:, None]).sum(axis=1)
    return np.minimum(drawn, cumulative.shape[1] - 1 if last is None else last)


def _softmax(z: np.ndarray) -> np.ndarray:
    """exp(z) normalised; NaN counts as impossible; all impossible gives uniform."""
    m = z.max()
    if not np.isfinite(m):
        z = np.where(np.isnan(z), -np.inf, z)
        m = z.max()
        if m == np.inf:                     # certain candidates share all the mass
            e = (z == np.inf).astype(float)
            return e / e.sum()
        if not np.isfinite(m):
            return np.full(len(z), 1.0 / len(z))
    e = np.exp(z - m)
    return e / e.sum()
