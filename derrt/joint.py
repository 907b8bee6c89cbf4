"""Kept for existing code: RRT*-joint moved to :mod:`derrt.agents.joint`."""

from .agents.joint import JointChecker, JointProblem, joint_planner, joint_problem, pair_contacts

__all__ = ["JointChecker", "JointProblem", "joint_planner", "joint_problem", "pair_contacts"]
