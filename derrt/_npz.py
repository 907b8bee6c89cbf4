"""Reading derrt's ``.npz`` files (models, traces) with messages meant for a user.

``numpy.load`` reads any file it does not recognise as a pickle and then advises
``allow_pickle=True``, which is wrong advice for a file that is simply not ours. This
reads the archive's arrays (never a pickle) and says what the file is instead.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from .exceptions import InvalidInputError, InvalidTypeError


def read_npz(path: str | Path, what: str) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` archive at ``path``, or an :class:`InvalidInputError`
    saying why it is not a ``what`` (e.g. "derrt model file")."""
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidTypeError(f"the path of a {what} must be a str or os.PathLike, got {type(path).__name__}")
    p = Path(path)
    if not p.exists():
        raise InvalidInputError(f"{path}: no such file")
    if p.is_dir():
        raise InvalidInputError(f"{path} is a folder, not a {what}")
    if not zipfile.is_zipfile(p):
        raise InvalidInputError(f"{path} is not a {what} (not an .npz archive)")
    try:
        with np.load(p, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    except ValueError as exc:   # an object array inside: a pickle, which derrt never writes
        raise InvalidInputError(f"{path} is not a {what} (it holds pickled data, which derrt files never do)") \
            from exc
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise InvalidInputError(f"{path} is not a readable {what} (a damaged archive: {exc})") from exc
