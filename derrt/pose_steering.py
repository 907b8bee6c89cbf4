"""DeRRT*'s steer for a body in SE(2): a sequence model picks the next pose in the steering ball.

From the nearest node it draws ``k - 1`` poses uniformly in the SE(2) steering ball around
it (``|dp| + w |dheading| <= step_size``, w SE(2)'s heading weight), plus the classic pose
``mu`` (:meth:`derrt.spaces.SE2.steer_point`); candidates whose position leaves the bounds are
never drawn. The model scores all of them in one call, given the state cached on the node,
and the choice is sampled from the mixture ``w_c q_classic + (1 - w_c) q_model`` over the
candidates, as in the plane (:class:`derrt.steering.ModelSteer`): ``q_model`` proportional to
the model's likelihood, ``q_classic`` to a Gaussian of the SE(2) distance to ``mu`` with
standard deviation ``classic_sigma * step_size``.

Every node caches the model state reached there, brought up to date lazily: a new node's
state, and after rewiring those of the moved subtree, are computed from the nearest
up-to-date ancestor when the node is next expanded.
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import _validate
from .exceptions import InvalidInputError, InvalidTypeError
from .problem import Problem
from .seam import CarriesSteering, SteeringSettings, default_steering, is_sequence_model
from .spaces import HEADING_WEIGHT, wrap_angle
from .steering import SAMPLE_CHUNK, Steer

__all__ = ["PoseModelSteer"]


class PoseModelSteer(Steer):
    """DeRRT*'s steer in SE(2) (module docstring). ``k``, ``classic_weight`` and ``step_size`` left
    as None come from the model's carried settings (``model.steering_``)."""

    tracks_nodes = True

    def __init__(self, model, k: int | None = None, classic_weight: float | None = None,
                 classic_sigma: float = 0.25, *, step_size: float | None = None) -> None:
        if not is_sequence_model(model):
            raise InvalidTypeError(f"model must be a derrt sequence model, got {type(model).__name__}: {model!r}")
        carried = model.steering_ if isinstance(model, CarriesSteering) else default_steering(model)
        if not isinstance(carried, SteeringSettings):
            raise InvalidTypeError(f"model.steering_ must be a derrt.models.SteeringSettings, got {carried!r}")
        self.model = model
        self.settings = carried.override(k=k, classic_weight=classic_weight, step_size=step_size)
        if self.settings.mode != "candidates":
            raise InvalidInputError(f"in SE(2) the steer scores candidates; mode={self.settings.mode!r} is not "
                                    "supported there")
        self.k, self.classic_weight = self.settings.k, self.settings.classic_weight
        self.classic_sigma = _validate.real("classic_sigma", classic_sigma, minimum=0.0, strict=True)

    def preferred_step_size(self) -> float | None:
        return self.settings.step_size

    def bind(self, tree, step_size: float, rng: np.random.Generator, problem=None) -> None:
        name = type(self.model).__name__
        if not (isinstance(problem, Problem) and problem.turns):
            raise InvalidInputError(f"{name} steers a body in SE(2): it needs a problem with a polygon footprint, "
                                    f"got {problem!r}")
        if not getattr(self.model.observer, "observes_poses", False):
            raise InvalidInputError(f"{name} steers a point in the plane (its {self.model.observer.name} observer "
                                    "sees 2-D steps), and this problem's polygon footprint plans in SE(2): plan "
                                    "it without a model, with steer=derrt.CueSteer(), which follows the way to "
                                    "the goal in SE(2), or with a model of a body (footprint_gru)")
        super().bind(tree, step_size, rng, problem)
        self.rng, self.problem, self.tree = rng, problem, tree
        self.time_s = 0.0
        t0 = time.perf_counter()
        observer = self.model.observer
        if getattr(observer, "cue", False):   # the distance field first, timed as the field's
            observer.distance_field(problem, step_size)
        self.field_time_s = time.perf_counter() - t0
        root = np.asarray(self.model.initial_state(problem, step_size), dtype=float)
        self.states = np.empty((len(tree.costs), root.shape[0]))
        self.states[0] = root
        self.fresh = np.zeros(len(tree.costs), dtype=bool)
        self.fresh[0] = True
        self.recomputed = self.scored = 0
        self._low, self._high = problem.world.low, problem.world.high
        self._classic_scale = 1.0 / (2.0 * (self.classic_sigma * step_size) ** 2)
        self._drawn = SAMPLE_CHUNK

    def _draw_chunk(self) -> None:
        """The random numbers of the next SAMPLE_CHUNK expansions: candidates uniform in the SE(2)
        ball (the turn's share ``a`` has density (s - a)^2: the disc left for the position),
        and the mixture's pick."""
        n, k, s, rng = SAMPLE_CHUNK, self.k, self.step_size, self.rng
        u = rng.random((4, n, k))
        turn = s * (1.0 - np.cbrt(1.0 - u[0])) * np.where(u[1] < 0.5, -1.0, 1.0)   # w * dheading
        radius = (s - np.abs(turn)) * np.sqrt(u[2])
        angle = 2.0 * math.pi * u[3]
        self._offsets = np.stack([radius * np.cos(angle), radius * np.sin(angle), turn / HEADING_WEIGHT], axis=2)
        self._pick = rng.random(n)
        self._drawn = 0

    def propose(self, tree, i_near: int, x_rand: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        if self._drawn == SAMPLE_CHUNK:
            self._draw_chunk()
        j = self._drawn
        self._drawn = j + 1
        x_near = tree.nodes[i_near]
        mu = self.space.steer_point(x_near, x_rand, self.step_size)
        candidates = x_near + self._offsets[j]
        candidates[:, 2] = wrap_angle(candidates[:, 2])
        candidates[0] = mu
        inside = ((candidates[:, :2] >= self._low) & (candidates[:, :2] <= self._high)).all(axis=1)
        inside[0] = True   # mu is the classic steer's: the planner's check decides
        u, w = float(self._pick[j]), self.classic_weight
        if u < w:   # the mixture's classic part: the model is not consulted
            d = self.space.distances(mu, candidates)
            z = np.where(inside, -d * d * self._classic_scale, -np.inf)
            choice = _draw(np.exp(z - z.max()), u / w)
        else:
            state = self._state(i_near)
            features = self.model.observer.observe(self.problem, x_near, candidates, self.step_size)
            log_p, _ = self.model.score(state, x_near, candidates, mu, features)
            self.scored += len(candidates)
            z = np.where(inside & np.isfinite(log_p), np.asarray(log_p, dtype=float), -np.inf)
            choice = _draw(np.exp(z - z.max()), (u - w) / (1.0 - w)) if np.isfinite(z.max()) else 0
        self.time_s += time.perf_counter() - t0
        return candidates[choice]

    def _state(self, i: int) -> np.ndarray:
        """Node ``i``'s state, computed from its nearest up-to-date ancestor if stale."""
        if self.fresh[i]:
            return self.states[i]
        chain, parents = [], self.tree.parents
        while not self.fresh[i]:
            chain.append(i)
            i = int(parents[i])
        nodes, observer, model = self.tree.nodes, self.model.observer, self.model
        for c in reversed(chain):
            p = int(parents[c])
            features = observer.observe(self.problem, nodes[p], nodes[c][None], self.step_size)[0]
            self.states[c] = model.advance(self.states[p], nodes[p], nodes[c], features)
            self.fresh[c] = True
        self.recomputed += len(chain)
        return self.states[chain[0]]

    def node_added(self, tree, i: int) -> None:
        if i == 0:   # the root's state is the model's initial one (bind)
            return
        if i >= len(self.states):
            grown = np.empty((2 * len(self.states), self.states.shape[1]))
            grown[: len(self.states)] = self.states
            self.states = grown
            self.fresh = np.concatenate([self.fresh, np.zeros(len(self.fresh), dtype=bool)])
        self.fresh[i] = False

    def parents_changed(self, tree, nodes: list[int]) -> None:
        self.fresh[nodes] = False


def _draw(weights: np.ndarray, u: float) -> int:
    """The first index whose cumulative weight exceeds ``u`` x the total (never a zero-weight one)."""
    cumulative = np.cumsum(weights)
    return min(int(cumulative.searchsorted(u * cumulative[-1], side="right")), len(weights) - 1)
