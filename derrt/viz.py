"""Pictures of plans: obstacles, the search tree, the path, start and goal.

Uses matplotlib's Agg backend, so it works on machines without a display.
"""

from __future__ import annotations

from pathlib import Path as FilePath

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Circle, PathPatch  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402
from shapely.geometry import MultiPolygon  # noqa: E402

from .problem import PlanResult, Problem  # noqa: E402


def plot(result: PlanResult | None, problem: Problem, path: str | FilePath | None = None, *,
         ax=None, show_tree: bool = True, title: str | None = None):
    """Draw ``problem`` and, if given, ``result``'s tree and path.

    ``path`` is a file to write (PNG, SVG, PDF, by extension). Returns the
    matplotlib ``Figure``.
    """
    if problem.dim != 2:
        raise ValueError(f"plot draws 2D problems; this one has dim {problem.dim}")
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7, 7 * problem.world.extent[1] / problem.world.extent[0] + 0.3))
    else:
        fig = ax.figure
    draw_world(ax, problem)
    if result is not None:
        t = result.tree
        if show_tree and len(t) > 1:
            child = np.flatnonzero(t.parents >= 0)
            segs = np.stack([t.nodes[t.parents[child]], t.nodes[child]], axis=1)
            ax.add_collection(LineCollection(segs, colors="#4a90d9", linewidths=0.4, alpha=0.6))
        if len(result.path):
            style = "-" if result.solved else "--"
            ax.plot(result.path[:, 0], result.path[:, 1], style, color="#d62728", lw=2.2,
                    label=f"path ({result.status.value}" + (f", cost {result.cost:.2f})" if result.solved else ")"))
        ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
        if title is None:
            s = result.stats
            title = f"{s.samples} samples, {s.nodes} nodes, {s.time_s * 1e3:.0f} ms"
    if title:
        ax.set_title(title, fontsize=10)
    if own:
        fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    if own and path is not None:
        plt.close(fig)
    return fig


def draw_world(ax, problem: Problem) -> None:
    """Bounds, obstacles (holes kept), start, goal region."""
    w = problem.world
    (x0, x1), (y0, y1) = w.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    polys = []
    for g in w.obstacles:
        polys.extend(g.geoms if isinstance(g, MultiPolygon) else [g])
    for poly in polys:
        ax.add_patch(PathPatch(_polygon_path(poly), facecolor="#555555", edgecolor="#222222", lw=0.5))
    ax.add_patch(Circle(problem.goal, max(problem.goal_radius, 0.3), color="#2ca02c", alpha=0.35))
    ax.plot(*problem.start, "o", color="#1f77b4", ms=7, label="start")
    ax.plot(*problem.goal, "*", color="#2ca02c", ms=11, label="goal")


def _polygon_path(poly) -> MplPath:
    verts, codes = [], []
    for ring in (poly.exterior, *poly.interiors):
        c = np.asarray(ring.coords)
        verts.extend(c)
        codes.extend([MplPath.MOVETO] + [MplPath.LINETO] * (len(c) - 2) + [MplPath.CLOSEPOLY])
    return MplPath(np.asarray(verts), codes)
