"""Saving and loading models; the models shipped inside the package.

A model file is an ``.npz`` (no pickle) holding the arrays of the model plus one JSON
header: ``format`` (:data:`MODEL_FORMAT`), ``kind``, the observer (name and config)
and the feature layout. Loading checks all of it and says what is wrong with a file
that is corrupt, foreign, from another format version or inconsistent.
"""

from __future__ import annotations

import json
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np

from ..exceptions import InvalidInputError
from ..observers import observer_from_config
from .base import MODEL_FORMAT

_HEADER = "derrt_header"


def save_model(path: str | Path, model, arrays: dict, hyper: dict) -> None:
    header = {"format": MODEL_FORMAT, "kind": model.kind, "observer": model.observer.name,
              "observer_config": model.observer.config(), "features": list(model.feature_names),
              "hyper": hyper}
    with open(path, "wb") as f:  # a file object: numpy must not append ".npz" to the name
        np.savez(f, **{_HEADER: np.array(json.dumps(header))}, **arrays)


def load(path: str | Path):
    """Load a model saved with ``model.save(path)``."""
    try:
        with np.load(path, allow_pickle=False) as f:
            if _HEADER not in f.files:
                raise InvalidInputError(f"{path} is not a derrt model file (no header)")
            header = json.loads(str(f[_HEADER]))
            arrays = {k: f[k] for k in f.files if k != _HEADER}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        if isinstance(exc, InvalidInputError):
            raise
        raise InvalidInputError(f"{path} is not a readable derrt model file: {exc}") from exc
    if not isinstance(header, dict) or not isinstance(header.get("hyper"), dict) \
            or not isinstance(header.get("observer_config"), dict):
        raise InvalidInputError(f"{path}: the model header is malformed")
    if header.get("format") != MODEL_FORMAT:
        raise InvalidInputError(f"{path}: model format {header.get('format')!r}, this derrt reads {MODEL_FORMAT}")
    kind = header.get("kind")
    kinds = ("hmm", "gru", "agents_hmm", "agents_gru")
    if kind not in kinds:
        raise InvalidInputError(f"{path}: unknown model kind {kind!r}; known kinds are {sorted(kinds)!r}")
    try:
        observer = observer_from_config(header["observer"], header["observer_config"])
        model = _model_class(kind).from_saved(observer, header["hyper"], arrays)
    except KeyError as exc:
        raise InvalidInputError(f"{path}: the model file lacks {exc}") from None
    except (TypeError, ValueError) as exc:
        if isinstance(exc, InvalidInputError):
            raise
        raise InvalidInputError(f"{path}: malformed model contents: {exc}") from None
    if list(model.feature_names) != header.get("features"):
        raise InvalidInputError(f"{path}: feature layout {header.get('features')!r} does not match "
                                f"the observer's {list(model.feature_names)!r}")
    return model


def _model_class(kind: str):
    if kind == "hmm":
        from .hmm import HMMSteering

        return HMMSteering
    if kind == "gru":
        from .gru import GRUSteering  # imports torch

        return GRUSteering
    from . import multiagent  # imports torch

    return multiagent.AgentsHMMSteering if kind == "agents_hmm" else multiagent.AgentsGRUSteering


def pretrained(name: str | None = None):
    """The model shipped as ``name``; with no name, the list of shipped names."""
    shipped = sorted(p.name[:-4] for p in resources.files("derrt.models").joinpath("pretrained").iterdir()
                     if p.name.endswith(".npz"))
    if name is None:
        return shipped
    if name not in shipped:
        raise InvalidInputError(f"no pretrained model {name!r}; shipped models are {shipped!r}")
    with resources.as_file(resources.files("derrt.models").joinpath("pretrained", f"{name}.npz")) as p:
        return load(p)
