"""OMPL's planners on derrt's instances, for benchmarks/classical.py (never imported by derrt).

Run by classical.py under a Python that has OMPL's bindings and shapely (a scratch
virtual environment: ``pip install ompl shapely numpy``); it reads a JSON job file and
writes one JSON row per run:

    python ompl_runner.py jobs.json rows.json

Every planner gets the instance's bounds, start, goal region (a ball), range (step
size) and the same geometry as derrt: a state is valid if the robot's disc keeps clear
of the obstacles, a motion if the swept disc does (GEOS, exact; touching collides).
Both checks are Python callbacks, so OMPL's times include the callbacks' cost.
"""

from __future__ import annotations

import json
import sys
import time

import shapely
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from shapely.geometry import LineString, Point, shape

PLANNERS = {"RRTstar": og.RRTstar, "InformedRRTstar": og.InformedRRTstar, "BITstar": og.BITstar,
            "RRTConnect": og.RRTConnect}
#: Planners whose loop draws one sample per iteration, so a sample budget means the same as derrt's.
PER_SAMPLE = ("RRTstar", "InformedRRTstar")


_geometry: dict[tuple[str, int], object] = {}


def obstacles_of(instance: dict):
    """The instance's obstacles as one prepared shapely geometry (None: none), built once."""
    key = (instance["family"], instance["id"])
    if key not in _geometry:
        g = shapely.union_all([shape(o) for o in instance["obstacles"]]) if instance["obstacles"] else None
        if g is not None:
            shapely.prepare(g)
        _geometry[key] = g
    return _geometry[key]


def setup(instance: dict):
    bounds = instance["bounds"]
    obstacles = obstacles_of(instance)
    radius = instance["robot_radius"]

    def clear(geometry) -> bool:
        if obstacles is None:
            return True
        return not (shapely.dwithin(obstacles, geometry, radius) if radius > 0 else obstacles.intersects(geometry))

    space = ob.RealVectorStateSpace(2)
    b = ob.RealVectorBounds(2)
    for i, (lo, hi) in enumerate(bounds):
        b.setLow(i, lo)
        b.setHigh(i, hi)
    space.setBounds(b)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: clear(Point(s[0], s[1])))

    class Motion(ob.MotionValidator):
        def checkMotion(self, s1, s2, *rest):
            return clear(LineString([(s1[0], s1[1]), (s2[0], s2[1])]))

    motion = Motion(si)
    si.setMotionValidator(motion)
    si.setup()
    return si, motion


def run(instance: dict, planner: str, budget: str, amount: float) -> dict:
    ou.RNG.setSeed(instance["seed"] + 1)
    si, _motion = setup(instance)
    start, goal = si.allocState(), si.allocState()
    start[0], start[1] = instance["start"]
    goal[0], goal[1] = instance["goal"]
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal, instance["goal_radius"])
    pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    p = PLANNERS[planner](si)
    if hasattr(p, "setRange"):
        p.setRange(instance["step"])
    if hasattr(p, "setGoalBias"):
        p.setGoalBias(0.05)
    p.setProblemDefinition(pdef)
    p.setup()
    if budget == "samples":   # the planner's own iteration counter (the termination test runs more often)
        condition = ob.PlannerTerminationCondition(lambda: p.numIterations() >= amount)
    else:
        condition = ob.timedPlannerTerminationCondition(amount)
    t0 = time.perf_counter()
    p.solve(condition)
    elapsed = time.perf_counter() - t0
    solved = bool(pdef.hasExactSolution())
    cost = pdef.getSolutionPath().length() if solved else None
    iterations = p.numIterations() if planner in PER_SAMPLE else None
    return {"family": instance["family"], "instance": instance["id"], "planner": f"OMPL {planner}",
            "budget": budget, "amount": amount, "solved": int(solved), "cost": cost, "time_s": elapsed,
            "samples": iterations}


def main() -> int:
    ou.setLogLevel(ou.LOG_NONE)
    jobs = json.loads(open(sys.argv[1]).read())
    rows = [run(jobs["instances"][j["instance"]], j["planner"], j["budget"], j["amount"]) for j in jobs["runs"]]
    with open(sys.argv[2], "w") as f:
        json.dump(rows, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
