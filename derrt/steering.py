"""Steering: where the tree grows toward, from its nearest node.

This is the one seam DeRRT* changes. The planner asks a steering object for the
new point (``propose``) and tells it when nodes appear or their parent changes,
so a steering that keeps per-node state (a sequence model's state) can cache it
on the tree. :class:`Steer` is the classic RRT* steer and keeps no state.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .tree import SearchTree


class Steer:
    """Classic RRT* steering: move from the nearest node toward ``x_rand`` by at most ``step_size``."""

    #: Whether the planner must call :meth:`node_added` / :meth:`parents_changed`.
    tracks_nodes = False

    def bind(self, tree: SearchTree, step_size: float, rng: np.random.Generator,
             problem: object = None) -> None:
        """Called once per plan, before the first ``propose``."""
        self.step_size = step_size

    def propose(self, tree: SearchTree, i_near: int, x_rand: np.ndarray) -> np.ndarray:
        """The point to try connecting from node ``i_near``."""
        return steer_point(tree.nodes[i_near], x_rand, self.step_size)

    def node_added(self, tree: SearchTree, i: int) -> None:
        """Node ``i`` was just added under ``tree.parents[i]``."""

    def parents_changed(self, tree: SearchTree, nodes: list[int]) -> None:
        """The root paths of ``nodes`` changed (rewiring moved their subtree)."""


def steer_point(x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
    """``mu``: the point at most ``step_size`` from ``x_near`` on the way to ``x_rand``."""
    diff = x_rand - x_near
    dist = float(np.sqrt(diff @ diff))
    if dist <= step_size:
        return x_rand.copy()
    return x_near + diff * (step_size / dist)


class ModelSteer(Steer):
    """DeRRT*'s steer: ``k`` candidates in the steering ball, picked by a sequence model.

    From the nearest node it draws ``k - 1`` points uniformly in the disc of radius
    ``step_size`` around it, plus the classic point ``mu``; candidates outside the
    bounds are dropped. The model scores all of them in one call, given the state
    cached on the node. The choice is sampled from a mixture of two distributions
    over the candidates::

        p = w * q_classic + (1 - w) * q_model
        q_model   ∝ exp(model log-likelihood)
        q_classic ∝ exp(-|c - mu|^2 / (2 (sigma * step_size)^2))

    ``w = classic_weight`` keeps some of RRT*'s exploration (w = 1 is nearly RRT*;
    w = 0 trusts the model alone). Mixing *distributions over the candidates* makes
    the weight mean the same whatever the model's density scale. ``argmax=True``
    takes the most likely candidate instead of sampling (the paper samples).

    Every tree node caches the model state reached there, brought up to date
    lazily: a new node takes the chosen candidate's next state when its parent is
    the node it was steered from (a model whose ``score`` returns no next states,
    like the GRU, has it computed on first expansion instead); otherwise
    (choose-parent picked another parent), and for every node of a subtree that
    rewiring moved, the cached state is marked stale and recomputed from the
    nearest up-to-date ancestor when the node is next expanded (:meth:`state`).
    Most nodes are never expanded again, so this costs far less than recomputing
    eagerly (docs/benchmarks.md).
    """

    tracks_nodes = True

    def __init__(self, model, k: int = 10, classic_weight: float = 0.2, classic_sigma: float = 0.25,
                 argmax: bool = False) -> None:
        from . import _validate

        self.model = model
        self.k = _validate.integer("k", k, minimum=1)
        self.classic_weight = _validate.probability("classic_weight", classic_weight)
        self.classic_sigma = _validate.real("classic_sigma", classic_sigma, minimum=0.0, strict=True)
        self.argmax = bool(argmax)

    def bind(self, tree: SearchTree, step_size: float, rng: np.random.Generator, problem=None) -> None:
        super().bind(tree, step_size, rng, problem)
        self.rng = rng
        self.problem = problem
        root = np.asarray(self.model.initial_state(problem, step_size=step_size), dtype=float)
        self.tree = tree
        self.states = np.empty((len(tree.costs), root.shape[0]))
        self.states[0] = root
        self.fresh = np.zeros(len(tree.costs), dtype=bool)   # states[i] is up to date
        self.fresh[0] = True
        self.recomputed = 0  # states computed lazily: after a parent change, or deferred by the model
        self.deferred = 0    # new nodes whose model returned no next state (computed on first expansion)
        self.invalidated = 0  # states an eager update would have recomputed
        self._pending: tuple[int, np.ndarray, np.ndarray] | None = None
        self.scored = 0  # candidates scored (one model call per expansion)
        self._low, self._high = problem.world.low, problem.world.high
        self._low_list, self._high_list = self._low.tolist(), self._high.tolist()
        self._classic_scale = 1.0 / (2.0 * (self.classic_sigma * step_size) ** 2)
        # a model may need less of the candidates than the observer's full observation
        self._observe = getattr(self.model, "observe_candidates", None) or self.model.observer.observe

    def propose(self, tree: SearchTree, i_near: int, x_rand: np.ndarray) -> np.ndarray:
        x_near = tree.nodes[i_near]
        step = self.step_size
        mu = steer_point(x_near, x_rand, step)
        k = self.k
        rng = self.rng
        u = rng.random((2, k))                       # radius and angle draws; u[:, 0] unused (mu)
        radius = step * np.sqrt(u[0])
        angle = (2.0 * np.pi) * u[1]
        candidates = np.empty((k, 2))                # (k, 2): mu first, then the ball
        candidates[:, 0] = x_near[0] + radius * np.cos(angle)
        candidates[:, 1] = x_near[1] + radius * np.sin(angle)
        candidates[0] = mu
        if not self._ball_inside(x_near, step):
            candidates = candidates[((candidates >= self._low) & (candidates <= self._high)).all(axis=1)]
        features = self._observe(self.problem, x_near, candidates, step)
        log_p, next_states = self.model.score(self.state(i_near), x_near, candidates, mu, features)
        self.scored += len(candidates)
        p = self.choice_probabilities(np.asarray(log_p, dtype=float), candidates, mu)
        if self.argmax:
            i = int(p.argmax())
        else:
            # the first index whose cumulative probability exceeds u: never a p = 0 candidate
            cs = np.cumsum(p)
            i = min(int(cs.searchsorted(rng.random() * cs[-1], side="right")), len(p) - 1)
        self._pending = (i_near, candidates[i], None if next_states is None else next_states[i])
        return candidates[i].copy()

    def _ball_inside(self, x: np.ndarray, r: float) -> bool:
        lo, hi = self._low_list, self._high_list
        return lo[0] <= x[0] - r and x[0] + r <= hi[0] and lo[1] <= x[1] - r and x[1] + r <= hi[1]

    def choice_probabilities(self, log_p: np.ndarray, candidates: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """The mixture ``w q_classic + (1 - w) q_model`` over the candidates (sums to 1)."""
        d = candidates - mu
        classic = -(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) * self._classic_scale
        return self.classic_weight * _softmax(classic) + (1.0 - self.classic_weight) * _softmax(log_p)

    def node_added(self, tree: SearchTree, i: int) -> None:
        if i >= len(self.states):
            n = len(self.states)
            self.states = np.concatenate([self.states, np.empty_like(self.states)])
            self.fresh = np.concatenate([self.fresh, np.zeros(n, dtype=bool)])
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
        self.fresh[nodes] = False
        self.invalidated += len(nodes)

    def state(self, i: int) -> np.ndarray:
        """Node ``i``'s model state, recomputing stale ones from the nearest fresh ancestor."""
        if self.fresh[i]:
            return self.states[i]
        tree = self.tree
        chain = []
        while not self.fresh[i]:
            chain.append(i)
            i = int(tree.parents[i])
        model = self.model
        order = np.array(chain[::-1])                    # root side first
        parents = tree.parents[order]
        starts, ends = tree.nodes[parents], tree.nodes[order]
        # the observations do not depend on the states: one observer call for the chain
        features = model.observer.observe(self.problem, starts, ends, self.step_size)
        for j, p, a, b, f in zip(order.tolist(), parents.tolist(), starts, ends, features):
            self.states[j] = model.advance(self.states[p], a, b, f)
        self.fresh[order] = True
        self.recomputed += len(chain)
        return self.states[chain[0]]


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
