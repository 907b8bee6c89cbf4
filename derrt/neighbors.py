"""Incremental nearest-neighbour index for RRT*: nearest, k-nearest and radius queries.

:class:`IncrementalKDTree` applies Bentley and Saxe's *logarithmic method*
("Decomposable searching problems I: static-to-dynamic transformation",
J. Algorithms 1980) to ``scipy.spatial.cKDTree``: points live in static k-d tree
blocks whose sizes are distinct powers of two times ``buffer_size``, plus a small
buffer searched by brute force. Adding a point fills the buffer; a full buffer
becomes a block, merging with equal-sized blocks like a binary counter. Each point
is rebuilt into O(log n) blocks over its life, so insertion is amortised
O(log n) tree-building work, and a query visits O(log n) blocks.

Blocks always cover contiguous runs of insertion order, so a block is just
``(start, tree)`` and an index's answer is the insertion number of the point.
Coordinates are stored column-wise, ``(d, n)``: NumPy broadcasts over an ``(n, 2)``
array with an inner loop of length 2, which made the brute-force scans and gathers
here several times slower.

In the plane, radius queries (RRT*'s near set) are answered from a :class:`CellRows`
instead, once the index holds a block: ``cKDTree.query_ball_point`` returns a Python
list, and turning a few hundred neighbours into an array cost more than finding
them (on an empty square at 10,000 nodes, about 87 of an iteration's 156 µs).

:class:`BruteForceIndex` answers the same queries by scanning every point: it is
the reference the tests compare against (as OMPL's ``NearestNeighborsLinear``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from .exceptions import EmptyIndexError

#: k-nearest asks for a radius this much above the last k-th neighbour distance ...
HINT_MARGIN = 1.3
#: ... and widens it by this factor when that held fewer than k points.
HINT_GROWTH = 1.3
#: In the plane, radius queries read cells this many times smaller than the radius ...
CELLS_PER_RADIUS = 2.0
#: ... binned anew once more than max(ROWS_MIN_SLACK, ROWS_SLACK_FACTOR * sqrt(n)) points
#: arrived since (they are scanned one by one until then): rebinning n points costs about as
#: much as scanning sqrt(n) of them many times over, so this keeps both small.
ROWS_MIN_SLACK = 256
ROWS_SLACK_FACTOR = 8.0


@dataclass(frozen=True)
class _Block:
    start: int
    stop: int
    tree: cKDTree


class IncrementalKDTree:
    """Points added one at a time; queries return insertion indices and distances."""

    def __init__(self, dim: int, buffer_size: int = 2048, capacity: int = 1024) -> None:
        self.dim = int(dim)
        self.buffer_size = int(buffer_size)
        self._cols = np.empty((self.dim, max(capacity, 1)))  # (d, capacity)
        self._n = 0
        self._blocks: list[_Block] = []  # sizes strictly decreasing, contiguous ranges
        self._buffer_start = 0           # points[_buffer_start:_n] are the buffer
        self._radius_hint = np.inf       # last k-th neighbour distance, for k-nearest
        self._rows: CellRows | None = None   # in the plane: the points binned for radius queries

    def __len__(self) -> int:
        return self._n

    @property
    def points(self) -> np.ndarray:
        """(n, d) view of the points in insertion order."""
        return self._cols[:, : self._n].T

    @property
    def block_sizes(self) -> list[int]:
        return [b.stop - b.start for b in self._blocks]

    def add(self, x: np.ndarray) -> int:
        """Insert one point; return its index."""
        if self._n == self._cols.shape[1]:
            grown = np.empty((self.dim, 2 * self._n))
            grown[:, : self._n] = self._cols[:, : self._n]
            self._cols = grown
        i = self._n
        self._cols[:, i] = x
        self._n += 1
        if self._rows is not None:
            self._rows.append(x, i)
        if self._n - self._buffer_start >= self.buffer_size:
            self._flush_buffer()
        return i

    def _flush_buffer(self) -> None:
        start, size = self._buffer_start, self._n - self._buffer_start
        while self._blocks and self.block_sizes[-1] <= size:
            merged = self._blocks.pop()
            start, size = merged.start, size + (merged.stop - merged.start)
        tree = cKDTree(self._cols[:, start:self._n].T.copy(), balanced_tree=False, compact_nodes=False)
        self._blocks.append(_Block(start, self._n, tree))
        self._buffer_start = self._n

    # -- queries ---------------------------------------------------------------------
    def nearest(self, x: np.ndarray) -> tuple[int, float]:
        """Index and distance of the point nearest to ``x`` (the index must not be empty)."""
        best_i, best_d2 = -1, np.inf
        if self._buffer_start < self._n:
            diff = self._cols[:, self._buffer_start:self._n] - x[:, None]
            d2 = np.einsum("ij,ij->j", diff, diff)
            j = int(d2.argmin())
            best_i, best_d2 = self._buffer_start + j, float(d2[j])
        for b in self._blocks:
            d, j = b.tree.query(x, k=1)
            if d * d < best_d2:
                best_i, best_d2 = b.start + int(j), float(d * d)
        if best_i < 0:
            raise EmptyIndexError("nearest() on an empty index: add a point first")
        return best_i, float(np.sqrt(best_d2))

    def within(self, x: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """All points at distance <= r from ``x``: (indices, distances), unordered."""
        idx, d2 = self._ball(x, r)
        return idx, np.sqrt(d2)

    def _ball(self, x: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """Radius query returning (indices, squared distances); the k-nearest workhorse."""
        if self.dim == 2 and self._blocks:   # (while all points are in the buffer, one scan is cheaper)
            return self._plane_ball(x, r)
        cols = self._cols
        xc = x[:, None]
        parts = []
        for b in self._blocks:
            found = b.tree.query_ball_point(x, r, return_sorted=False)
            if found:
                ids = np.fromiter(found, np.intp, len(found))
                parts.append(ids + b.start if b.start else ids)
        bs, n = self._buffer_start, self._n
        if bs < n:
            diff = cols[:, bs:n] - xc
            d2 = np.einsum("ij,ij->j", diff, diff)
            sel = (d2 <= r * r).nonzero()[0]
            if not parts:
                return sel + bs, d2[sel]
            parts.append(sel + bs)
        if not parts:
            return np.empty(0, np.intp), np.empty(0)
        idx = parts[0] if len(parts) == 1 else np.concatenate(parts)
        diff = cols.take(idx, axis=1) - xc
        return idx, np.einsum("ij,ij->j", diff, diff)

    def _plane_ball(self, x: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_ball` in the plane, from a :class:`CellRows` of the points: no Python list
        per query, unlike ``cKDTree.query_ball_point``."""
        rows, n = self._rows, self._n
        if rows is None or rows.added > max(ROWS_MIN_SLACK, ROWS_SLACK_FACTOR * math.sqrt(n)):
            hint = min(self._radius_hint, r)
            rows = self._rows = CellRows(self._cols[:, :n], hint / CELLS_PER_RADIUS)
        return rows.ball(x, r)

    def k_nearest(self, x: np.ndarray, k: int, max_radius: float = np.inf
                  ) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` points nearest to ``x`` among those within ``max_radius``.

        Returns (indices, distances), unordered. This is RRT*'s near set: k-nearest
        with connections limited to the steering range. It is answered by radius
        queries from a remembered estimate of the k-th distance, widened until
        they hold ``k`` points (then exact: all k nearest lie within that radius)
        or reach ``max_radius``.
        """
        if k <= 0 or self._n == 0:
            return np.empty(0, np.intp), np.empty(0)
        if not np.isfinite(max_radius):
            if k >= self._n:
                idx = np.arange(self._n)
                diff = self._cols[:, : self._n] - x[:, None]
                return idx, np.sqrt(np.einsum("ij,ij->j", diff, diff))
            if not np.isfinite(self._radius_hint):
                idx, dist = self._k_nearest_unbounded(x, k)
                keep = np.argpartition(dist, k - 1)[:k]
                self._radius_hint = float(dist[keep].max())
                return idx[keep], dist[keep]
        r = min(self._radius_hint, max_radius)
        while True:
            idx, d2 = self._ball(x, r)
            if len(idx) >= k:
                if len(idx) > k:
                    keep = np.argpartition(d2, k - 1)[:k]
                    idx, d2 = idx[keep], d2[keep]
                dk = float(np.sqrt(d2.max()))
                if dk > 0:
                    self._radius_hint = HINT_MARGIN * dk
                return idx, np.sqrt(d2)
            if r >= max_radius:
                return idx, np.sqrt(d2)
            # too few within the estimate: a bounded query goes straight to its bound (a sparse
            # tree, as in a maze's corridors, would otherwise widen several times per query)
            r = max_radius if np.isfinite(max_radius) else HINT_GROWTH * r

    def _k_nearest_unbounded(self, x: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        ids, ds = [], []
        for b in self._blocks:
            kk = min(k, b.stop - b.start)
            d, j = b.tree.query(x, k=kk)
            ids.append(np.atleast_1d(j) + b.start)
            ds.append(np.atleast_1d(d))
        if self._buffer_start < self._n:
            ids.append(np.arange(self._buffer_start, self._n))
            diff = self._cols[:, self._buffer_start:self._n] - x[:, None]
            ds.append(np.sqrt(np.einsum("ij,ij->j", diff, diff)))
        return np.concatenate(ids), np.concatenate(ds)

    def lookahead(self, queries: np.ndarray) -> NearestLookahead:
        """Batch nearest-neighbour answers for query points known in advance."""
        return NearestLookahead(self, queries)

    def _nearest_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest point for each of (m, d) queries: (indices, squared distances)."""
        best_i = np.full(len(q), -1, np.intp)
        best_d2 = np.full(len(q), np.inf)
        for b in self._blocks:
            d, j = b.tree.query(q, k=1)
            d2 = d * d
            better = d2 < best_d2
            best_i[better] = j[better] + b.start
            best_d2[better] = d2[better]
        if self._buffer_start < self._n:
            buf = np.ascontiguousarray(self._cols[:, self._buffer_start:self._n].T)
            d2 = _squared_distances(q, buf)
            j = d2.argmin(axis=1)
            d2j = d2[np.arange(len(q)), j]
            better = d2j < best_d2
            best_i[better] = j[better] + self._buffer_start
            best_d2[better] = d2j[better]
        return best_i, best_d2


class CellRows:
    """Points in the plane binned in square cells and stored sorted row by row.

    A radius query then reads one contiguous slice per row of cells the query's
    square spans (a handful), and filters them by distance in one vectorised pass.
    The cells are sized from the radius asked for (a fraction of it), so the square
    read holds about twice the disc's points. Each point is a column (x, y,
    insertion index) of one table, so a query gathers its slices in one call; points
    added after the binning go at the table's end and every query reads them too,
    until the owner bins anew.
    """

    def __init__(self, cols: np.ndarray, cell: float) -> None:
        self.size = n = cols.shape[1]
        self.added = 0
        origin = cols.min(axis=1)
        extent = cols.max(axis=1) - origin
        # at most a few cells per point: a tiny radius on a wide spread would need millions
        most = 4.0 * n + 16.0
        floor = max(math.sqrt(float(extent[0] * extent[1]) / most), float(extent.max()) / most)
        c = max(float(cell), floor, 1e-12) if np.isfinite(cell) else max(float(extent.max()), 1e-12)
        self.cell, self.ox, self.oy = c, float(origin[0]), float(origin[1])
        self.nx, self.ny = int(extent[0] // c) + 1, int(extent[1] // c) + 1
        cell_of = (((cols[1] - origin[1]) // c).astype(np.intp) * self.nx
                   + ((cols[0] - origin[0]) // c).astype(np.intp))
        order = np.argsort(cell_of, kind="stable")
        self.table = np.empty((3, n + max(ROWS_MIN_SLACK, n // 4)))   # x, y, index; sorted by cell
        self.table[:2, :n] = cols[:, order]
        self.table[2, :n] = order
        counts = np.bincount(cell_of, minlength=self.nx * self.ny)
        self.starts = [0] + np.cumsum(counts).tolist()   # a list: read a few at a time

    def append(self, x: np.ndarray, i: int) -> None:
        """Point ``i`` (the next insertion index), scanned by every query until the next binning."""
        lo = self.size + self.added
        if lo == self.table.shape[1]:
            grown = np.empty((3, 2 * lo))
            grown[:, :lo] = self.table
            self.table = grown
        self.table[:2, lo] = x
        self.table[2, lo] = i
        self.added += 1

    def ball(self, x: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """(indices, squared distances) of the points within ``r`` of ``x``, unordered."""
        table, starts, nx, end = self.table, self.starts, self.nx, self.size + self.added
        if not r < 1e15 * self.cell:      # all of them (a huge radius over the cells would overflow int)
            near = table[:, :end]
        else:
            c, px, py = self.cell, float(x[0]), float(x[1])
            x0, x1 = max(int((px - r - self.ox) // c), 0), min(int((px + r - self.ox) // c), nx - 1)
            y0, y1 = max(int((py - r - self.oy) // c), 0), min(int((py + r - self.oy) // c), self.ny - 1)
            if x0 > x1 or y0 > y1:
                spans = []
            elif x0 == 0 and x1 == nx - 1:      # whole rows: one slice
                spans = [(starts[y0 * nx], starts[(y1 + 1) * nx])]
            else:
                spans = [(starts[b + x0], starts[b + x1 + 1]) for b in range(y0 * nx, (y1 + 1) * nx, nx)]
            if self.added:
                spans.append((self.size, end))
            if len(spans) == 1:
                near = table[:, spans[0][0]:spans[0][1]]
            elif spans:
                near = np.concatenate([table[:, a:b] for a, b in spans], axis=1)
            else:
                return np.empty(0, np.intp), np.empty(0)
        diff = near[:2] - x[:, None]
        d2 = np.einsum("ij,ij->j", diff, diff)
        sel = (d2 <= r * r).nonzero()[0]
        return near[2].take(sel).astype(np.intp), d2.take(sel)


class NearestLookahead:
    """Nearest neighbours of query points drawn ahead of time, kept exact as points arrive.

    RRT* draws its random samples independently of the tree, so a chunk of them can
    be answered against the index in one batched call per block. Points inserted
    after the snapshot are few (at most the chunk length) and are scanned by brute
    force when each query is read, so every answer equals a fresh ``nearest()``.
    """

    def __init__(self, index: IncrementalKDTree, queries: np.ndarray) -> None:
        self._index = index
        self.queries = np.asarray(queries, dtype=float)
        self._query_cols = np.ascontiguousarray(self.queries.T)[:, :, None]  # (d, m, 1)
        self._n0 = len(index)
        if self._n0:
            self._idx, self._d2 = index._nearest_many(self.queries)
        else:
            self._idx = np.full(len(self.queries), -1, np.intp)
            self._d2 = np.full(len(self.queries), np.inf)

    def __len__(self) -> int:
        return len(self.queries)

    @property
    def at_snapshot(self) -> np.ndarray:
        """Each query's nearest point among those in the index when the lookahead was made
        (``nearest(j)`` differs only where a point added since is nearer)."""
        return self._idx

    @property
    def snapshot_d2(self) -> np.ndarray:
        """Each query's squared distance to its :attr:`at_snapshot` point: a point added since is
        the nearest (``nearest(j)``) exactly when it is strictly nearer than this."""
        return self._d2

    def farther_than_snapshot(self, x: np.ndarray, start: int, stop: int) -> np.ndarray:
        """Whether ``x`` is no nearer to each of ``queries[start:stop]`` than its snapshot point:
        where False, a node added at ``x`` may now be that query's nearest."""
        rest = x - self.queries[start:stop]
        return np.einsum("ij,ij->i", rest, rest) >= self._d2[start:stop]

    def nearest(self, j: int) -> int:
        """Index of the point nearest to ``queries[j]`` in the index as it is now."""
        n = len(self._index)
        if n == self._n0:
            return int(self._idx[j])
        diff = self._index._cols[:, self._n0:n] - self._query_cols[:, j]   # points added since
        d2 = np.einsum("ij,ij->j", diff, diff)
        m = int(d2.argmin())
        return self._n0 + m if d2[m] < self._d2[j] else int(self._idx[j])


class LinearIndex:
    """Exact nearest neighbours under any state space's metric, by scanning every point (OMPL's
    ``NearestNeighborsLinear``): the index of a space without a k-d tree (SE(2), whose heading
    wraps and whose metric is a weighted sum). A scan is one vectorised distance computation
    over the points, which at the few thousand nodes of a plan costs tens of microseconds.
    Ties go to the earliest point. Same queries as :class:`IncrementalKDTree`."""

    def __init__(self, space, capacity: int = 1024) -> None:
        self.space = space
        self.dim = space.dim
        self._cols = np.empty((self.dim, max(int(capacity), 1)))   # (d, capacity), as IncrementalKDTree's
        self._n = 0

    def __len__(self) -> int:
        return self._n

    @property
    def points(self) -> np.ndarray:
        """(n, d) view of the points in insertion order."""
        return self._cols[:, : self._n].T

    def add(self, x: np.ndarray) -> int:
        if self._n == self._cols.shape[1]:
            grown = np.empty((self.dim, 2 * self._n))
            grown[:, : self._n] = self._cols[:, : self._n]
            self._cols = grown
        self._cols[:, self._n] = x
        self._n += 1
        return self._n - 1

    def _scan(self, x: np.ndarray, start: int = 0) -> np.ndarray:
        return self.space.column_distances(x, self._cols[:, start:self._n])

    def nearest(self, x: np.ndarray) -> tuple[int, float]:
        if not self._n:
            raise EmptyIndexError("nearest() on an empty index: add a point first")
        d = self._scan(x)
        i = int(d.argmin())
        return i, float(d[i])

    def within(self, x: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        d = self._scan(x)
        idx = (d <= r).nonzero()[0]
        return idx, d[idx]

    def k_nearest(self, x: np.ndarray, k: int, max_radius: float = np.inf
                  ) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` points nearest to ``x`` among those within ``max_radius`` (unordered)."""
        if k <= 0 or not self._n:
            return np.empty(0, np.intp), np.empty(0)
        idx, d = self.within(x, max_radius)
        if len(idx) > k:
            keep = np.argpartition(d, k - 1)[:k]
            idx, d = idx[keep], d[keep]
        return idx, d

    def lookahead(self, queries: np.ndarray) -> LinearLookahead:
        return LinearLookahead(self, queries)


class LinearLookahead:
    """:class:`NearestLookahead` for a :class:`LinearIndex`: a chunk's nearest points in one
    (m, n) distance computation, kept exact as points arrive."""

    def __init__(self, index: LinearIndex, queries: np.ndarray) -> None:
        self._index = index
        self.queries = np.asarray(queries, dtype=float)
        self._n0 = n = len(index)
        if n:
            d = index.space.distances(self.queries[:, None, :], index.points[None, :, :])
            self._idx = d.argmin(axis=1)
            self._d = d[np.arange(len(d)), self._idx]
        else:
            self._idx = np.full(len(self.queries), -1, np.intp)
            self._d = np.full(len(self.queries), np.inf)

    def __len__(self) -> int:
        return len(self.queries)

    @property
    def at_snapshot(self) -> np.ndarray:
        return self._idx

    def farther_than_snapshot(self, x: np.ndarray, start: int, stop: int) -> np.ndarray:
        return self._index.space.distances(x, self.queries[start:stop]) >= self._d[start:stop]

    def nearest(self, j: int) -> int:
        n = len(self._index)
        if n == self._n0:
            return int(self._idx[j])
        d = self._index._scan(self.queries[j], self._n0)
        m = int(d.argmin())
        return self._n0 + m if d[m] < self._d[j] else int(self._idx[j])


class BruteForceIndex:
    """Linear-scan reference with the same queries as :class:`IncrementalKDTree`."""

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self._pts: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._pts)

    def add(self, x: np.ndarray) -> int:
        self._pts.append(np.array(x, dtype=float))
        return len(self._pts) - 1

    def _dist(self, x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.asarray(self._pts) - x, axis=1)

    def nearest(self, x: np.ndarray) -> tuple[int, float]:
        if not self._pts:
            raise EmptyIndexError("nearest() on an empty index: add a point first")
        d = self._dist(x)
        i = int(np.argmin(d))
        return i, float(d[i])

    def within(self, x: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        d = self._dist(x)
        idx = np.flatnonzero(d <= r)
        return idx, d[idx]

    def k_nearest(self, x: np.ndarray, k: int, max_radius: float = np.inf
                  ) -> tuple[np.ndarray, np.ndarray]:
        d = self._dist(x)
        order = np.argsort(d, kind="stable")[:k]
        order = order[d[order] <= max_radius]
        return order, d[order]


def _squared_distances(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    return cdist(q, p, "sqeuclidean")
