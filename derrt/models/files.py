"""The model file layout: an ``.npz`` (no pickle) of the model's arrays plus one JSON header.

The header holds ``format`` (:data:`MODEL_FORMAT`), ``kind``, the
observer (name and config), the feature layout, the model's hyper-parameters, its
steering settings, the training recipe that made it (``recipe``: a name of
:data:`derrt.models.training.RECIPES`, or null for a model fitted by hand), what
:func:`derrt.models.training.train` trained it on (``trained_on``: the recipe, the traces'
environment, split and count, RRT*'s budget, the map files and the trace file; null for a
model fitted by hand) and the derrt version that wrote it. Model modules write through
:func:`save_model`; reading, which needs every model kind, lives in :mod:`derrt.models.io`
-- so imports run one way.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: Version of the saved-model file layout; bumped when it changes.
MODEL_FORMAT = 1
HEADER = "derrt_header"


def save_model(path: str | Path, model, arrays: dict, hyper: dict) -> None:
    from .._version import __version__

    header = {"format": MODEL_FORMAT, "kind": model.kind, "observer": model.observer.name,
              "observer_config": model.observer.config(), "features": list(model.feature_names),
              "hyper": hyper, "steering": model.steering_.to_dict(),
              "recipe": model.recipe_, "trained_on": model.trained_on_, "derrt_version": __version__}
    with open(path, "wb") as f:  # a file object: numpy must not append ".npz" to the name
        np.savez(f, **{HEADER: np.array(json.dumps(header))}, **arrays)
