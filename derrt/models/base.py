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
depend on the path's points but not on ``mu``. (A model may also offer
``point_codes``/``advance_chain``, the same states along a whole chain in fewer calls,
which the planner then uses instead; :class:`~derrt.models.GRUSteering` does.)

Every model also carries :class:`SteeringSettings` (``model.steering_``): how it
plans best, chosen by its training recipe on the val split and saved in its file.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Protocol, runtime_checkable

import numpy as np

from .. import _validate
from ..exceptions import InvalidInputError, NotFittedError
from ..observers import Observer
from ..problem import Problem
from ..steering import STEER_MODES, check_mode

#: Version of the saved-model file layout; bumped when it changes.
MODEL_FORMAT = 1

__all__ = ["MODEL_FORMAT", "NotFittedError", "RowScoring", "STEER_MODES", "SequenceModel", "SteeringSettings",
           "default_steering", "is_sequence_model"]


@dataclass(frozen=True)
class SteeringSettings:
    """How a model steers: ``k`` candidates, the classic steer's ``classic_weight`` in
    the mixture, the steering range (``None``: the model's training step) and the
    ``mode`` (one of :data:`STEER_MODES`). See :class:`derrt.steering.ModelSteer`."""

    k: int = 10
    classic_weight: float = 0.2
    step_size: float | None = None
    mode: str = "candidates"

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", _validate.integer("k", self.k, minimum=1))
        object.__setattr__(self, "classic_weight", _validate.probability("classic_weight", self.classic_weight))
        object.__setattr__(self, "step_size", _validate.real("step_size", self.step_size, minimum=0.0,
                                                             strict=True, allow_none=True))
        check_mode(self.mode)

    def override(self, **values) -> SteeringSettings:
        """These settings with every value that is not ``None`` replaced (an explicit value wins)."""
        return replace(self, **{k: v for k, v in values.items() if v is not None})

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: object) -> SteeringSettings:
        """Rebuild saved settings, naming what is wrong with malformed ones."""
        if not isinstance(data, dict) or set(data) - {"k", "classic_weight", "step_size", "mode"}:
            raise InvalidInputError(f"malformed steering settings {data!r}")
        return cls(**data)


@runtime_checkable
class SequenceModel(Protocol):
    """What :class:`derrt.steering.ModelSteer` needs of a model.

    ``score`` returns ``next_states=None`` when the model computes a node's state only
    with :meth:`advance` (the GRU: its forward step is deferred to the node's first
    expansion, so nodes never expanded never pay for it); ``advance`` is then called
    once per node whose state is needed. A model that also has ``proposal(state)``
    (a Gaussian mixture over the next step in the observer's step frame) can steer
    in ``"proposal"`` mode.
    """

    observer: Observer
    steering_: SteeringSettings

    def initial_state(self, problem: Problem, step_size: float | None = None) -> np.ndarray:
        """State at the root, before any step: shape (state_size,). ``step_size`` is the
        planner's steering range (a model may observe the root in it)."""

    def score(self, state: np.ndarray, x_from: np.ndarray, candidates: np.ndarray, mu: np.ndarray,
              features: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(k,) log-likelihoods and (k, state_size) next states (or None), one vectorised call."""

    def advance(self, state: np.ndarray, x_from: np.ndarray, x_to: np.ndarray,
                features: np.ndarray) -> np.ndarray:
        """The state after the single step ``x_from -> x_to`` (its observation ``features``, (F,))."""

    def fit(self, traces) -> SequenceModel: ...

    def save(self, path) -> None: ...


@runtime_checkable
class RowScoring(Protocol):
    """A model that scores many expansions in one call, which the batched steer of
    :class:`derrt.steering.ModelSteer` uses: row ``b`` holds the ``k`` candidates of one
    expansion from ``x_from[b]``. Each row's numbers must equal, bit for bit, what
    ``observe``/``score`` give for that expansion alone (so the batched and the
    one-by-one loop grow the same tree): the matrix products run per row's block."""

    def observe_rows(self, problem: Problem, x_from: np.ndarray, candidates: np.ndarray,
                     step_size: float) -> np.ndarray:
        """What :meth:`score_rows` needs of the candidates: x_from (B, 2), candidates (B, k, 2) -> (B, k, F)."""

    def score_rows(self, states: np.ndarray, x_from: np.ndarray, candidates: np.ndarray, mu: np.ndarray | None,
                   features: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """states (B, state_size) -> (B, k) log-likelihoods and (B, k, state_size) next states (or None)."""


def is_sequence_model(obj: object) -> bool:
    """Whether ``obj`` has the seam's methods and an observer (fitted or not)."""
    return all(callable(getattr(obj, m, None)) for m in ("initial_state", "score", "advance")) \
        and hasattr(obj, "observer")


def default_steering(model) -> SteeringSettings:
    """The settings of a model fitted without a recipe: k = 10, classic weight 0.2, its training step."""
    return SteeringSettings(step_size=getattr(model, "step_size_", None))
