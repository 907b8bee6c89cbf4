"""Kept for existing code: planning among agents moved to :mod:`derrt.agents`."""

from .agents.simulate import Episode, advance_along, simulate
from .agents.teacher import ForesightPlanner
from .collision import gap_closes, swept_contact

__all__ = ["Episode", "ForesightPlanner", "advance_along", "gap_closes", "simulate", "swept_contact"]
