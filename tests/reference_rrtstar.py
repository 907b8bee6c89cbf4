"""A slow, plain RRT* written from the paper's pseudocode, to check the fast one against.

Brute-force neighbours, one GEOS (shapely) distance query per motion, Python lists.
It consumes the same random samples as derrt's planner (``draw_samples`` on the
same generator), so on the same seed both must grow the same tree.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from derrt.collision import CONTACT_TOL
from derrt.rrtstar import COST_EPS, SAMPLE_CHUNK, draw_samples, k_rrt, rewire_neighbors


def reference_rrtstar(problem, max_samples: int, step_size: float, seed: int, goal_bias: float = 0.05):
    union = problem.world.obstacle_union
    r = problem.robot_radius + CONTACT_TOL * problem.world.diagonal   # contact counts as collision
    eps = COST_EPS * problem.world.diagonal
    low, high = problem.world.low, problem.world.high

    def valid(a, b):
        if not (problem.world.in_bounds(a[None])[0] and problem.world.in_bounds(b[None])[0]):
            return False
        if union.is_empty:
            return True
        geom = shapely.Point(a) if np.array_equal(a, b) else shapely.LineString([a, b])
        return shapely.distance(geom, union) > r

    nodes, parents, costs = [problem.start.copy()], [-1], [0.0]
    sample_rng = np.random.default_rng(seed).spawn(2)[0]
    kc = k_rrt(2)
    reach = step_size * (1.0 + 1e-9)
    done = 0
    while done < max_samples:
        m = min(SAMPLE_CHUNK, max_samples - done)
        for x_rand in draw_samples(sample_rng, SAMPLE_CHUNK, low, high, problem.goal, goal_bias)[:m]:
            done += 1
            pts = np.asarray(nodes)
            i_near = int(np.argmin(np.linalg.norm(pts - x_rand, axis=1)))
            d = np.linalg.norm(x_rand - pts[i_near])
            x_new = x_rand.copy() if d <= step_size else pts[i_near] + (x_rand - pts[i_near]) * (step_size / d)
            if not valid(pts[i_near], x_new):
                continue
            d_near = float(np.linalg.norm(x_new - pts[i_near]))
            if d_near == 0.0:
                continue
            dist = np.linalg.norm(pts - x_new, axis=1)
            k = rewire_neighbors(len(nodes), kc)
            near = [int(i) for i in np.argsort(dist, kind="stable")[:k] if dist[i] <= reach]
            parent, cost = i_near, costs[i_near] + d_near
            for i in sorted(near, key=lambda i: costs[i] + dist[i]):
                if costs[i] + dist[i] >= cost - eps:
                    break
                if valid(pts[i], x_new):
                    parent, cost = i, costs[i] + dist[i]
                    break
            nodes.append(x_new)
            parents.append(parent)
            costs.append(cost)
            new = len(nodes) - 1
            through = {i: cost + dist[i] for i in near}
            for i in sorted(i for i in near if through[i] < costs[i] - eps):
                if valid(x_new, pts[i]) and through[i] < costs[i] - eps:
                    delta = costs[i] - through[i]
                    parents[i] = new
                    stack = [i]
                    while stack:  # lower the whole subtree's cost
                        j = stack.pop()
                        costs[j] -= delta
                        stack.extend(c for c, p in enumerate(parents) if p == j)
    return np.asarray(nodes), np.asarray(parents), np.asarray(costs)


__all__ = ["reference_rrtstar", "reference_se2_rrtstar", "math"]


def reference_se2_rrtstar(problem, max_samples: int, step_size: float, seed: int, goal_bias: float = 0.05):
    """The same plain RRT* for a body in SE(2): OMPL's metric written out here (position
    Euclidean plus half the shorter turn), the heading turned the shorter way; the validity of
    a pose or motion is the footprint checker's (tested against a dense sweep on its own)."""
    from derrt.footprint_checker import FootprintChecker

    checker = FootprintChecker(problem.world, problem.footprint)
    eps = COST_EPS * problem.world.diagonal
    low, high = problem.space.low, problem.space.high

    def turn(a, b):   # the signed shorter turn from heading a to heading b
        return (b - a + math.pi) % (2 * math.pi) - math.pi

    def dist(a, b):
        return math.hypot(b[0] - a[0], b[1] - a[1]) + 0.5 * abs(turn(a[2], b[2]))

    def toward(a, b, t):
        h = (a[2] + t * turn(a[2], b[2]) + math.pi) % (2 * math.pi) - math.pi
        return np.array([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), h])

    nodes, parents, costs = [problem.start.copy()], [-1], [0.0]
    sample_rng = np.random.default_rng(seed).spawn(2)[0]
    kc = k_rrt(3)
    reach = step_size * (1.0 + 1e-9)
    done = 0
    while done < max_samples:
        m = min(SAMPLE_CHUNK, max_samples - done)
        for x_rand in draw_samples(sample_rng, SAMPLE_CHUNK, low, high, problem.goal, goal_bias)[:m]:
            done += 1
            d_all = [dist(p, x_rand) for p in nodes]
            i_near = int(np.argmin(d_all))
            x_near = nodes[i_near]
            d = d_all[i_near]
            x_new = x_rand.copy() if d <= step_size else toward(x_near, x_rand, step_size / d)
            if not checker.motion_valid(x_near, x_new):
                continue
            d_near = dist(x_near, x_new)
            if d_near == 0.0:
                continue
            dist_new = np.array([dist(p, x_new) for p in nodes])
            k = rewire_neighbors(len(nodes), kc)
            near = [int(i) for i in np.argsort(dist_new, kind="stable")[:k] if dist_new[i] <= reach]
            parent, cost = i_near, costs[i_near] + d_near
            for i in sorted(near, key=lambda i: costs[i] + dist_new[i]):
                if costs[i] + dist_new[i] >= cost - eps:
                    break
                if checker.motion_valid(nodes[i], x_new):
                    parent, cost = i, costs[i] + dist_new[i]
                    break
            nodes.append(x_new)
            parents.append(parent)
            costs.append(cost)
            new = len(nodes) - 1
            through = {i: cost + dist_new[i] for i in near}
            for i in sorted(i for i in near if through[i] < costs[i] - eps):
                if checker.motion_valid(x_new, nodes[i]) and through[i] < costs[i] - eps:
                    delta = costs[i] - through[i]
                    parents[i] = new
                    stack = [i]
                    while stack:
                        j = stack.pop()
                        costs[j] -= delta
                        stack.extend(c for c, p in enumerate(parents) if p == j)
    return np.asarray(nodes), np.asarray(parents), np.asarray(costs)
