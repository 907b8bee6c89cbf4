"""derrt: RRT* and DeRRT* -- RRT* whose steering is guided by a learned sequence model.

Quick start::

    import derrt
    from shapely.geometry import box

    world = derrt.World(bounds=[(0, 60), (0, 30)], obstacles=[box(20, 0, 42, 13.5), box(20, 14.5, 42, 30)])
    problem = derrt.Problem(world, start=(5, 5), goal=(55, 25), goal_radius=1.5)
    result = derrt.plan(problem, max_samples=2000, seed=0)
    result.status, result.cost
"""

from .exceptions import DerrtError, InvalidInputError, InvalidTypeError
from .problem import PlanResult, Problem, Stats, Status
from .rrtstar import PlannerConfig, plan
from .steering import Steer
from .tree import TreeSnapshot
from .world import World

__version__ = "0.1.0"

__all__ = [
    "DerrtError",
    "InvalidInputError",
    "InvalidTypeError",
    "PlanResult",
    "PlannerConfig",
    "Problem",
    "Stats",
    "Status",
    "Steer",
    "TreeSnapshot",
    "World",
    "plan",
    "__version__",
]
