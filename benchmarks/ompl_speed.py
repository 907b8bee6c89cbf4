"""OMPL's C++ RRT* timed per iteration on speed.py's problem (never imported by derrt).

Run by ``speed.py --ompl-python PY`` under a Python that has OMPL's bindings (a scratch
virtual environment: ``pip install ompl``). The problem is speed.py's: an empty
100 x 100 square, start (5, 5), goal (95, 95) with radius 5, range 28.28 (0.2 x the
diagonal), OMPL's default goal bias (0.05) and k-nearest rewiring, path length as the
objective. Validity is OMPL's own all-valid checker, so no Python callback is timed:
this is OMPL at its native speed. The loop stops after ``n`` iterations through a
termination condition that counts its calls (RRT* asks it once per iteration).

    python ompl_speed.py 2000 10000 50000
    # prints one line per size: "OMPL RRT*  2000 iterations:  45.4 us/iteration"
"""

from __future__ import annotations

import statistics
import sys
import time

from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

SEEDS = (1, 2, 3)


def seconds_per_iteration(iterations: int, seed: int) -> float:
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0.0)
    bounds.setHigh(100.0)
    space.setBounds(bounds)
    info = ob.SpaceInformation(space)
    info.setStateValidityChecker(ob.AllValidStateValidityChecker(info))
    info.setup()
    start, goal = info.allocState(), info.allocState()
    start[0], start[1] = 5.0, 5.0
    goal[0], goal[1] = 95.0, 95.0
    problem = ob.ProblemDefinition(info)
    problem.setStartAndGoalStates(start, goal, 5.0)
    problem.setOptimizationObjective(ob.PathLengthOptimizationObjective(info))
    planner = og.RRTstar(info)
    planner.setRange(0.2 * (2 * 100.0**2) ** 0.5)
    planner.setProblemDefinition(problem)
    planner.setup()
    asked = 0

    def stop() -> bool:
        nonlocal asked
        asked += 1
        return asked > iterations

    t0 = time.perf_counter()
    planner.solve(ob.PlannerTerminationCondition(stop))
    return (time.perf_counter() - t0) / iterations


if __name__ == "__main__":
    for n in map(int, sys.argv[1:] or ["2000", "10000", "50000"]):
        us = statistics.median(seconds_per_iteration(n, s) for s in SEEDS) * 1e6
        print(f"OMPL RRT* {n:6d} iterations: {us:7.1f} us/iteration")
