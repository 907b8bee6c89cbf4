"""Sequence models that score DeRRT*'s candidate steps (DESIGN §4).

- :class:`HMMSteering` -- a Gaussian hidden Markov model (Baum-Welch, forward algorithm).
- :func:`load` / :func:`pretrained` -- model files and the models shipped in the package.
"""

from .base import SequenceModel
from .hmm import HMMSteering
from .io import load, pretrained

__all__ = ["HMMSteering", "SequenceModel", "load", "pretrained"]
