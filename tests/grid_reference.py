"""Shortest paths on a fine 8-connected grid: an independent estimate of the optimal cost.

An 8-connected grid path is at most 1/cos(22.5 deg) ~ 1.0824 times longer than the
Euclidean shortest path through the same free cells, so the true optimum lies in
[grid / 1.0824 - 2h, grid + 2h] for cell size h; a planner's cost below that range
would mean its path cuts through an obstacle.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

GRID_STRETCH = 1.0 / np.cos(np.pi / 8)


def grid_shortest_path(problem, h: float = 0.5) -> float:
    """Length of the shortest 8-connected path between free cell centres, start to goal region."""
    w = problem.world
    xs = np.arange(w.low[0] + h / 2, w.high[0], h)
    ys = np.arange(w.low[1] + h / 2, w.high[1], h)
    gx, gy = np.meshgrid(xs, ys)
    centres = np.column_stack([gx.ravel(), gy.ravel()])
    free = np.ones(len(centres), bool)
    if not w.obstacle_union.is_empty:
        free = shapely.distance(shapely.points(centres), w.obstacle_union) > problem.robot_radius + h
    ny, nx = gy.shape
    idx = np.arange(nx * ny).reshape(ny, nx)
    rows, cols, lens = [], [], []
    for dy, dx in [(0, 1), (1, 0), (1, 1), (1, -1)]:
        a = idx[max(0, -dy):ny - max(0, dy), max(0, -dx):nx - max(0, dx)]
        b = idx[max(0, dy):ny - max(0, -dy) or ny, max(0, dx):nx - max(0, -dx) or nx]
        a, b = a.ravel(), b.ravel()
        ok = free[a] & free[b]
        rows.append(a[ok])
        cols.append(b[ok])
        lens.append(np.full(ok.sum(), h * np.hypot(dx, dy)))
    n = nx * ny
    g = coo_matrix((np.concatenate(lens), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    start = int(np.argmin(np.linalg.norm(centres - problem.start, axis=1)))
    dist = dijkstra(g, directed=False, indices=start)
    in_goal = np.linalg.norm(centres - problem.goal, axis=1) <= problem.goal_radius
    return float(dist[in_goal].min())
