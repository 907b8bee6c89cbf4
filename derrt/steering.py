"""Steering: where the tree grows toward, from its nearest node.

This is the one seam DeRRT* changes. The planner asks a steering object for the
new point (``propose``) and tells it when nodes appear or their parent changes,
so a steering that keeps per-node state (a sequence model's state) can cache it
on the tree. :class:`Steer` is the classic RRT* steer and keeps no state.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .tree import SearchTree


class Steer:
    """Classic RRT* steering: move from the nearest node toward ``x_rand`` by at most ``step_size``."""

    #: Whether the planner must call :meth:`node_added` / :meth:`parents_changed`.
    tracks_nodes = False

    def bind(self, tree: SearchTree, step_size: float, rng: np.random.Generator,
             problem: object = None) -> None:
        """Called once per plan, before the first ``propose``."""
        self.step_size = step_size

    def propose(self, tree: SearchTree, i_near: int, x_rand: np.ndarray) -> np.ndarray:
        """The point to try connecting from node ``i_near``."""
        return steer_point(tree.nodes[i_near], x_rand, self.step_size)

    def node_added(self, tree: SearchTree, i: int) -> None:
        """Node ``i`` was just added under ``tree.parents[i]``."""

    def parents_changed(self, tree: SearchTree, nodes: list[int]) -> None:
        """The root paths of ``nodes`` changed (rewiring moved their subtree)."""


def steer_point(x_near: np.ndarray, x_rand: np.ndarray, step_size: float) -> np.ndarray:
    """``mu``: the point at most ``step_size`` from ``x_near`` on the way to ``x_rand``."""
    diff = x_rand - x_near
    dist = float(np.sqrt(diff @ diff))
    if dist <= step_size:
        return x_rand.copy()
    return x_near + diff * (step_size / dist)
