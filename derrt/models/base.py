"""What every model shares: the seam's protocols and settings, and the file format's version.

The seam itself -- what the planner's steer asks of a model, and which optional
capabilities it can use -- is declared in :mod:`derrt.seam`, which imports neither the
planner nor any model; this module re-exports it for the models (and for code that
imports it from here).

Every model also carries :class:`SteeringSettings` (``model.steering_``): how it
plans best, chosen by its training recipe on the val split and saved in its file.
"""

from __future__ import annotations

from ..exceptions import NotFittedError
from ..seam import (
    STEER_MODES,
    CandidateObserving,
    CarriesSteering,
    ChainStepping,
    KnowsTrainingStep,
    ProposalModel,
    RowScoring,
    SequenceModel,
    SteeringSettings,
    default_steering,
    is_sequence_model,
)

#: Version of the saved-model file layout; bumped when it changes.
MODEL_FORMAT = 1

__all__ = ["MODEL_FORMAT", "STEER_MODES", "CandidateObserving", "CarriesSteering", "ChainStepping",
           "KnowsTrainingStep", "NotFittedError", "ProposalModel", "RowScoring", "SequenceModel",
           "SteeringSettings", "default_steering", "is_sequence_model"]
