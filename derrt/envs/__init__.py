"""Planning problems: built-in demo worlds now, the paper's generators as they arrive.

Every generator returns a :class:`Scenario` -- a :class:`derrt.Problem` plus the
planner settings the scenario is meant to be run with.
"""

from .bug_trap import bug_trap
from .demo import DEMOS, demo
from .narrow_passage import narrow_passage
from .roundabout import Roundabout, roundabout
from .scenario import Scenario

#: Instance generators ``(split, seed) -> Scenario`` by name.
ENVS = {"narrow_passage": narrow_passage, "bug_trap": bug_trap}

__all__ = ["DEMOS", "ENVS", "Roundabout", "Scenario", "bug_trap", "demo", "narrow_passage", "roundabout"]
