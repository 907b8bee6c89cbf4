"""The train / test / val splits every instance generator draws from.

An instance is named by its split and a seed. The split is part of the seed
sequence, so ``("train", 3)`` and ``("test", 3)`` share no random draws: training and
test instances are disjoint by construction, and val (for choosing settings) never
touches the test stream.
"""

from __future__ import annotations

import numpy as np

from .. import _validate
from ..exceptions import InvalidInputError

#: Each split's spawn key in the seed sequence.
SPLITS = {"train": 0, "test": 1, "val": 2}


def split_rng(split: str, seed: int) -> np.random.Generator:
    """The generator of one split's instance ``seed``: disjoint streams per split."""
    if split not in SPLITS:
        raise InvalidInputError(f"unknown split {split!r}; valid splits are {sorted(SPLITS)!r}")
    seed = _validate.integer("seed", seed, minimum=0)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(SPLITS[split],)))
