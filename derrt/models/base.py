"""The sequence-model seam (DESIGN §4) and what every model shares.

A model follows a path step by step. Its *state* summarises the path from the root
to a tree node; DeRRT* caches one state per node. Per expansion it scores all ``k``
candidate steps from one node in a single vectorised call::

    log_p, next_states = model.score(state, x_from, candidates, mu, features)

``features`` is the observer's observation of each step ``x_from -> candidates[i]``
(:mod:`derrt.observers`); ``log_p[i]`` is the log-likelihood of that step given the
path so far and ``next_states[i]`` the state after it. ``advance`` computes one step's
state without scoring -- the planner calls it when rewiring gives a node a new
parent, where the original expansion's ``mu`` no longer applies, so a state may
depend on the path's points but not on ``mu``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..observers import Observer
from ..problem import Problem

#: Version of the saved-model file layout; bumped when it changes.
MODEL_FORMAT = 1


@runtime_checkable
class SequenceModel(Protocol):
    observer: Observer

    def initial_state(self, problem: Problem, step_size: float | None = None) -> np.ndarray:
        """State at the root, before any step: shape (state_size,). ``step_size`` is the
        planner's steering range (a model may observe the root in it)."""

    def score(self, state: np.ndarray, x_from: np.ndarray, candidates: np.ndarray, mu: np.ndarray,
              features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(k,) log-likelihoods and (k, state_size) next states, one vectorised call."""

    def advance(self, state: np.ndarray, x_from: np.ndarray, x_to: np.ndarray,
                features: np.ndarray) -> np.ndarray:
        """The state after the single step ``x_from -> x_to`` (its observation ``features``, (F,))."""

    def fit(self, traces) -> SequenceModel: ...

    def save(self, path) -> None: ...


class NotFittedError(ValueError):
    """A model was used before ``fit`` (or ``load``)."""
