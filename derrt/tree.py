"""The RRT* search tree as preallocated arrays.

Positions, parents and costs are NumPy arrays so the planner can gather the costs
of a whole neighbour set in one step. Children are Python lists: they are only
walked when rewiring moves a subtree, to propagate the cost change through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TreeSnapshot:
    """The tree as returned to users: ``nodes`` (n, d), ``parents`` (n,) (root -1), ``costs`` (n,)."""

    nodes: np.ndarray
    parents: np.ndarray
    costs: np.ndarray

    def __len__(self) -> int:
        return len(self.nodes)


class SearchTree:
    """A rooted tree of points whose costs are path lengths from the root."""

    def __init__(self, root: np.ndarray, capacity: int = 1024) -> None:
        root = np.asarray(root, dtype=float)
        cap = max(int(capacity), 1)
        self.dim = root.shape[0]
        self.nodes = np.empty((cap, self.dim))
        self.parents = np.empty(cap, dtype=np.intp)
        self.costs = np.empty(cap)
        self.children: list[list[int]] = []
        self.n = 0
        self._append(root, -1, 0.0)

    def __len__(self) -> int:
        return self.n

    def _append(self, x: np.ndarray, parent: int, cost: float) -> int:
        if self.n == len(self.costs):
            self._grow()
        i = self.n
        self.nodes[i] = x
        self.parents[i] = parent
        self.costs[i] = cost
        self.children.append([])
        self.n += 1
        return i

    def add(self, x: np.ndarray, parent: int, cost: float) -> int:
        """Add a node under ``parent`` with cost ``cost``; return its index."""
        i = self._append(x, parent, cost)
        self.children[parent].append(i)
        return i

    def _grow(self) -> None:
        cap = 2 * len(self.costs)
        for name in ("nodes", "parents", "costs"):
            old = getattr(self, name)
            new = np.empty((cap, *old.shape[1:]), dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def subtree(self, i: int) -> list[int]:
        """``i`` and all its descendants (preorder)."""
        out = [i]
        stack = [i]
        children = self.children
        while stack:
            c = children[stack.pop()]
            if c:
                out.extend(c)
                stack.extend(c)
        return out

    def reparent(self, i: int, parent: int, cost: float) -> list[int]:
        """Move node ``i`` under ``parent`` at ``cost``; shift its subtree's costs alike.

        Returns the nodes whose cost changed (``i`` and its descendants), which is
        also the set whose cached model states are now stale.
        """
        old = int(self.parents[i])
        self.children[old].remove(i)
        self.children[parent].append(i)
        self.parents[i] = parent
        delta = cost - self.costs[i]
        moved = self.subtree(i)
        if len(moved) == 1:
            self.costs[i] = cost
        else:
            self.costs[moved] += delta
        return moved

    def path_to(self, i: int) -> np.ndarray:
        """Positions from the root to node ``i``: (m, d)."""
        chain = []
        while i >= 0:
            chain.append(i)
            i = int(self.parents[i])
        return self.nodes[chain[::-1]].copy()

    def snapshot(self) -> TreeSnapshot:
        n = self.n
        return TreeSnapshot(self.nodes[:n].copy(), self.parents[:n].copy(), self.costs[:n].copy())
