"""Loading models; the registry of model kinds; the models shipped inside the package.

Loading checks the whole file (:mod:`derrt.models.files` has the layout) and says what
is wrong with one that is corrupt, foreign, from another format version or
inconsistent. A file without steering settings (written before they were saved) gets
:func:`~derrt.seam.default_steering`; one without ``recipe``, ``trained_on`` or
``derrt_version`` loads with None for each.
"""

from __future__ import annotations

import importlib
import json
from importlib import resources
from pathlib import Path

from .._npz import read_npz
from ..exceptions import InvalidInputError
from ..observers import observer_from_config
from ..seam import SteeringSettings, default_steering
from .files import HEADER, MODEL_FORMAT

#: Every model kind a file may hold: kind -> (module, class). Modules load on demand
#: (the GRU kinds import torch).
KINDS = {
    "hmm": ("derrt.models.hmm", "HMMSteering"),
    "gru": ("derrt.models.gru", "GRUSteering"),
    "agents_hmm": ("derrt.models.multiagent", "AgentsHMMSteering"),
    "agents_gru": ("derrt.models.multiagent", "AgentsGRUSteering"),
    "pose_gru": ("derrt.models.pose_gru", "PoseGRUSteering"),
}


def model_class(kind: str):
    """The class of a registered model kind."""
    module, name = KINDS[kind]
    return getattr(importlib.import_module(module), name)


def load(path: str | Path):
    """Load a model saved with ``model.save(path)``."""
    arrays = read_npz(path, "derrt model file")
    if HEADER not in arrays:
        raise InvalidInputError(f"{path} is not a derrt model file (an .npz archive without derrt's header)")
    try:
        header = json.loads(str(arrays.pop(HEADER)))
    except ValueError as exc:
        raise InvalidInputError(f"{path}: the model header is not JSON ({exc})") from None
    if not isinstance(header, dict) or not isinstance(header.get("hyper"), dict) \
            or not isinstance(header.get("observer_config"), dict):
        raise InvalidInputError(f"{path}: the model header is malformed")
    if header.get("format") != MODEL_FORMAT:
        raise InvalidInputError(f"{path}: model format {header.get('format')!r}, this derrt reads {MODEL_FORMAT}")
    kind = header.get("kind")
    if kind not in KINDS:
        raise InvalidInputError(f"{path}: unknown model kind {kind!r}; known kinds are {sorted(KINDS)!r}")
    try:
        observer = observer_from_config(header["observer"], header["observer_config"])
        model = model_class(kind).from_saved(observer, header["hyper"], arrays)
        model.steering_ = SteeringSettings.from_dict(header["steering"]) if "steering" in header \
            else default_steering(model)
        recipe = header.get("recipe")   # absent in files written before recipes were recorded
        if recipe is not None and not isinstance(recipe, str):
            raise InvalidInputError(f"the recipe must be a name, got {recipe!r}")
        model.recipe_ = recipe
        model.trained_on_ = _trained_on(header.get("trained_on"))
        version = header.get("derrt_version")
        if version is not None and not isinstance(version, str):
            raise InvalidInputError(f"the derrt version must be a string, got {version!r}")
        model.derrt_version_ = version
    except KeyError as exc:
        raise InvalidInputError(f"{path}: the model file lacks {exc}") from None
    except (TypeError, ValueError) as exc:
        if isinstance(exc, InvalidInputError):
            raise InvalidInputError(f"{path}: {exc}") from None
        raise InvalidInputError(f"{path}: malformed model contents: {exc}") from None
    if list(model.feature_names) != header.get("features"):
        raise InvalidInputError(f"{path}: feature layout {header.get('features')!r} does not match "
                                f"the observer's {list(model.feature_names)!r}")
    return model


def _trained_on(value):
    """A header's ``trained_on``: None, or a dict of JSON scalars and lists of them."""
    scalar = (str, int, float, bool, type(None))

    def plain(v) -> bool:
        return isinstance(v, scalar) or isinstance(v, list) and all(isinstance(x, scalar) for x in v)

    if value is not None and not (isinstance(value, dict) and all(map(plain, value.values()))):
        raise InvalidInputError(f"trained_on must be a dict of numbers, strings and lists, got {value!r}")
    return value


def pretrained(name: str | None = None):
    """The model shipped as ``name``; with no name, the list of shipped names."""
    shipped = sorted(p.name[:-4] for p in resources.files("derrt.models").joinpath("pretrained").iterdir()
                     if p.name.endswith(".npz"))
    if name is None:
        return shipped
    if name not in shipped:
        raise InvalidInputError(f"no pretrained model {name!r}; shipped models are {sorted(shipped)!r}")
    with resources.as_file(resources.files("derrt.models").joinpath("pretrained", f"{name}.npz")) as p:
        return load(p)
