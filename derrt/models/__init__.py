"""Sequence models that score DeRRT*'s candidate steps (the seam they fill: :mod:`derrt.seam`).

- :class:`HMMSteering` -- a Gaussian hidden Markov model (Baum-Welch, forward algorithm).
- :class:`GRUSteering` -- a recurrent net with a Gaussian proposal head (PyTorch; imported
  on first use, so HMM-only users never load torch).
- :class:`AgentsGRUSteering`, :class:`AgentsHMMSteering` -- one model per robot-agent pair
  (shared weights), mixed over the agents (:mod:`derrt.models.multiagent`; imports torch).
- :func:`load` / :func:`pretrained` -- model files and the models shipped in the package.
"""

from ..seam import SequenceModel, SteeringSettings
from .hmm import HMMSteering
from .io import load, pretrained


def __getattr__(name: str):
    if name == "GRUSteering":
        from .gru import GRUSteering

        return GRUSteering
    if name in ("AgentsGRUSteering", "AgentsHMMSteering"):
        from . import multiagent

        return getattr(multiagent, name)
    raise AttributeError(f"module 'derrt.models' has no attribute {name!r}")


__all__ = ["AgentsGRUSteering", "AgentsHMMSteering", "GRUSteering", "HMMSteering", "SequenceModel",
           "SteeringSettings", "load", "pretrained"]
