"""derrt: RRT* and DeRRT* -- RRT* whose steering is guided by a learned sequence model.

Quick start::

    import derrt
    from shapely.geometry import box

    world = derrt.World(bounds=[(0, 60), (0, 30)], obstacles=[box(20, 0, 42, 13.5), box(20, 14.5, 42, 30)])
    problem = derrt.Problem(world, start=(5, 5), goal=(55, 25), goal_radius=1.5)
    result = derrt.plan(problem, max_samples=2000, seed=0)
    result.status, result.cost
"""

from . import collision, envs
from ._version import __version__
from .agents import Episode, simulate
from .envs import Scenario
from .exceptions import DerrtError, InvalidInputError, InvalidTypeError, NotFittedError
from .footprint import Footprint
from .problem import Checkpoint, PlanResult, Problem, Stats, Status
from .rrtstar import plan
from .simplify import simplify_path
from .steering import CueSteer, ModelSteer, Steer
from .traces import TraceSet, collect_traces
from .tree import TreeSnapshot
from .world import World

#: Names the top level no longer exports, and where they live: an internal index's error and
#: plan()'s internal settings record (plan() takes keywords, never a config object).
_MOVED = {"EmptyIndexError": "exceptions", "PlannerConfig": "rrtstar"}


def __getattr__(name: str):
    import importlib

    # derrt.viz imports matplotlib and derrt.models torch: loaded when asked for, and left out
    # of __all__ so that `from derrt import *` loads neither
    if name in ("viz", "models"):
        return importlib.import_module(f".{name}", __name__)
    if name in _MOVED:
        import warnings

        warnings.warn(f"derrt.{name} is derrt.{_MOVED[name]}.{name}; the top-level name will go",
                      DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(f".{_MOVED[name]}", __name__), name)
    raise AttributeError(f"module 'derrt' has no attribute {name!r}")


__all__ = [
    "Checkpoint",
    "agents",
    "DerrtError",
    "Episode",
    "Footprint",
    "InvalidInputError",
    "InvalidTypeError",
    "CueSteer",
    "ModelSteer",
    "NotFittedError",
    "PlanResult",
    "Scenario",
    "Problem",
    "Stats",
    "Status",
    "Steer",
    "TraceSet",
    "TreeSnapshot",
    "World",
    "collect_traces",
    "collision",
    "envs",
    "plan",
    "simplify_path",
    "simulate",
    "__version__",
]
