"""A planning problem together with how it is meant to be planned."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..problem import Problem


@dataclass(frozen=True)
class Scenario:
    """``problem`` plus its intended ``step_size`` and free-form ``metadata``."""

    name: str
    problem: Problem
    step_size: float | None = None
    metadata: dict = field(default_factory=dict)
