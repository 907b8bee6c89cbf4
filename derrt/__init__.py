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
from .exceptions import DerrtError, EmptyIndexError, InvalidInputError, InvalidTypeError, NotFittedError
from .problem import Checkpoint, PlanResult, Problem, Stats, Status
from .rrtstar import PlannerConfig, plan
from .steering import CueSteer, ModelSteer, Steer
from .traces import TraceSet, collect_traces
from .tree import TreeSnapshot
from .world import World


def __getattr__(name: str):
    # derrt.viz imports matplotlib and derrt.models may import torch: load them when asked for
    if name in ("viz", "models"):
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'derrt' has no attribute {name!r}")

__all__ = [
    "Checkpoint",
    "agents",
    "DerrtError",
    "EmptyIndexError",
    "Episode",
    "InvalidInputError",
    "InvalidTypeError",
    "CueSteer",
    "ModelSteer",
    "NotFittedError",
    "PlanResult",
    "PlannerConfig",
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
    "models",
    "plan",
    "simulate",
    "viz",
    "__version__",
]
