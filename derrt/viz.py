"""Pictures of plans: obstacles, the search tree, the path, start and goal.

Figures are built on matplotlib's Agg canvas directly (no pyplot, no global
backend change), so drawing works on machines without a display and leaves an
interactive user's matplotlib setup alone.
"""

from __future__ import annotations

from pathlib import Path as FilePath

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, PathPatch
from matplotlib.path import Path as MplPath
from shapely.geometry import MultiPolygon

from . import _validate
from .exceptions import InvalidInputError, InvalidTypeError
from .problem import PlanResult, Problem

#: Resolution of the pictures ``plot`` writes (dots per inch), also the figure's own, so the
#: figure's display coordinates are the written image's pixels.
DPI = 150
OBSTACLE_COLOR = "#555555"
#: Obstacles' outline, light and drawn over the tree and the path: a channel narrower than the
#: path line still shows as two bright walls with the path between them.
OUTLINE_COLOR = "#e0e0e0"
PATH_COLOR = "#d62728"
TREE_COLOR = "#4a90d9"


def plot(result: PlanResult | None, problem: Problem, path: str | FilePath | None = None, *,
         ax=None, show_tree: bool = True, title: str | None = None):
    """Draw ``problem`` and, if given, ``result``'s tree and path.

    ``path`` is a file to write (PNG, SVG, PDF, by extension). Returns the
    matplotlib ``Figure``.
    """
    if result is not None and not isinstance(result, PlanResult):
        raise InvalidTypeError(f"result must be a derrt.PlanResult or None, got {type(result).__name__}")
    if not isinstance(problem, Problem):
        raise InvalidTypeError(f"problem must be a derrt.Problem, got {type(problem).__name__}")
    _validate.flag("show_tree", show_tree)
    if problem.dim != 2 and not problem.turns:
        raise InvalidInputError(f"plot draws 2D problems and bodies in SE(2); this one has dim {problem.dim}")
    own = ax is None
    if own:
        fig = new_figure(problem)
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    draw_world(ax, problem)
    if result is not None:
        t = result.tree
        if show_tree and len(t) > 1:
            child = np.flatnonzero(t.parents >= 0)
            xy = t.nodes[:, :2]
            segs = np.stack([xy[t.parents[child]], xy[child]], axis=1)
            ax.add_collection(LineCollection(segs, colors=TREE_COLOR, linewidths=0.4, alpha=0.6, zorder=2))
        if len(result.path):
            style = "-" if result.solved else "--"
            detail = f", cost {result.cost:.2f}" if result.solved else ""
            # thinner than a narrow passage where it can be, a little see-through where it cannot
            ax.plot(result.path[:, 0], result.path[:, 1], style, color=PATH_COLOR, lw=1.4, alpha=0.9, zorder=3,
                    label=f"path ({result.status.value}{detail})")
            if problem.turns:
                draw_bodies(ax, problem, along(problem, result.path), color=PATH_COLOR, alpha=0.5)
        ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
        if title is None:
            s = result.stats
            title = f"{s.samples} samples, {s.nodes} nodes, {s.time_s * 1e3:.0f} ms"
    if title:
        ax.set_title(title, fontsize=10)
    if own:
        fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig


def new_figure(problem: Problem, width: float = 7.0) -> Figure:
    """A figure on an Agg canvas, shaped like the problem's world."""
    ratio = problem.world.extent[1] / problem.world.extent[0]
    fig = Figure(figsize=(width, width * ratio + 0.3), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def draw_world(ax, problem: Problem) -> None:
    """Bounds, obstacles (holes kept, outlined above everything but the markers), start, goal region."""
    w = problem.world
    (x0, x1), (y0, y1) = w.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    polys = []
    for g in w.obstacles:
        polys.extend(g.geoms if isinstance(g, MultiPolygon) else [g])
    for poly in polys:   # the fill without an edge: an edge would narrow a passage
        outline = _polygon_path(poly)
        ax.add_patch(PathPatch(outline, facecolor=OBSTACLE_COLOR, edgecolor="none", zorder=1))
        ax.add_patch(PathPatch(outline, facecolor="none", edgecolor=OUTLINE_COLOR, lw=0.6, zorder=4))
    # the goal region at least 1% of the map across, so a tiny one still shows
    shown = max(problem.goal_radius, 0.005 * w.diagonal) if problem.turns else max(problem.goal_radius, 0.3)
    ax.add_patch(Circle(problem.goal[:2], shown, color="#2ca02c", alpha=0.35, zorder=1.5))
    ax.plot(*problem.start[:2], "o", color="#1f77b4", ms=7, label="start", zorder=5)
    ax.plot(*problem.goal[:2], "*", color="#2ca02c", ms=11, label="goal", zorder=5)
    if problem.turns:
        draw_bodies(ax, problem, problem.start[None], color="#1f77b4", alpha=0.9)
        draw_bodies(ax, problem, problem.goal[None], color="#2ca02c", alpha=0.9)


def along(problem: Problem, path: np.ndarray) -> np.ndarray:
    """Poses along a path in SE(2), about one body radius of travel apart (each vertex too)."""
    space, radius = problem.space, max(problem.footprint.radius, 1e-9)
    poses = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(int(np.ceil(space.distance(a, b) / radius)), 1)
        poses.append(space.interpolate(a, b, np.arange(1, n + 1) / n))
    return np.concatenate(poses)


def draw_bodies(ax, problem: Problem, poses: np.ndarray, *, color: str, alpha: float) -> None:
    """The footprint's outline at each pose, with a tick from its reference point to its front."""
    rings = problem.footprint.placed(poses)
    closed = np.concatenate([rings, rings[:, :1]], axis=1)
    ax.add_collection(LineCollection(closed, colors=color, linewidths=0.7, alpha=alpha, zorder=3.5))
    front = problem.footprint.points[:, 0].max()
    tip = poses[:, :2] + front * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
    ax.add_collection(LineCollection(np.stack([poses[:, :2], tip], axis=1), colors=color, linewidths=0.7,
                                     alpha=alpha, zorder=3.5))


def _polygon_path(poly) -> MplPath:
    verts, codes = [], []
    for ring in (poly.exterior, *poly.interiors):
        c = np.asarray(ring.coords)
        verts.extend(c)
        codes.extend([MplPath.MOVETO] + [MplPath.LINETO] * (len(c) - 2) + [MplPath.CLOSEPOLY])
    return MplPath(np.asarray(verts), codes)
