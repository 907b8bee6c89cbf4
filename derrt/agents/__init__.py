"""Planning among moving agents (the roundabout): the replanning simulator, the
RRT*-joint baseline and the teacher that demonstrates for the per-agent models.

- :func:`simulate` / :class:`Episode` -- replan every time step, move one bounded step
  (:mod:`derrt.agents.simulate`);
- :func:`joint_planner`, :class:`JointChecker`, :func:`joint_problem` -- RRT* in the
  joint space of the robot and every agent (:mod:`derrt.agents.joint`);
- :class:`ForesightPlanner` -- RRT* among the agents' next moves, for demonstrations
  only; :class:`Forecast` -- their next moves as their last motion predicts them,
  for ``simulate(forecast=...)`` (:mod:`derrt.agents.teacher`).

The closest approach of two moving discs (``swept_contact``, ``gap_closes``) is
collision geometry and lives in :mod:`derrt.collision`.
"""

from .joint import JointChecker, JointProblem, joint_planner, joint_problem
from .simulate import Episode, advance_along, simulate
from .teacher import Forecast, ForesightPlanner

__all__ = ["Episode", "Forecast", "ForesightPlanner", "JointChecker", "JointProblem", "advance_along",
           "joint_planner", "joint_problem", "simulate"]
