"""Planning problems: built-in demo worlds now, the paper's generators as they arrive.

Every generator returns a :class:`Scenario` -- a :class:`derrt.Problem` plus the
planner settings the scenario is meant to be run with.
"""

from .bug_trap import bug_trap
from .demo import DEMOS, demo
from .floors import floor
from .narrow_passage import narrow_passage
from .occupancy import occupancy_map
from .roundabout import Roundabout, roundabout
from .scenario import Scenario


def roundabout_instance(split: str, seed: int, n_agents: int = 4) -> Roundabout:
    """The roundabout in the registry's ``(split, seed)`` form (4 agents unless given)."""
    return roundabout(n_agents, split, seed)


#: Instance generators ``(split, seed) -> Scenario`` by name (the roundabout's scenario
#: is a :class:`Roundabout`: its agents move, see :func:`derrt.agents.simulate`).
ENVS = {"narrow_passage": narrow_passage, "bug_trap": bug_trap, "roundabout": roundabout_instance,
        "occupancy": occupancy_map, "floor": floor}

__all__ = ["DEMOS", "ENVS", "Roundabout", "Scenario", "bug_trap", "demo", "floor", "narrow_passage",
           "occupancy_map", "roundabout", "roundabout_instance"]
