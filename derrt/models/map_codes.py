"""The CNN's codes of every cell of a map, computed a tile at a time as the tree needs them.

A :class:`~derrt.observers.LocalPatch` model's CNN sees the raster patch centred on a
point's cell, so its code is a function of the cell. :class:`MapCodes` tabulates it
fully convolutionally: the patch of cell (r, c) is the padded raster's window at
(r, c) (outside the map counts as occupied), and its 3x3 conv, 2x2 pool, 3x3 conv,
2x2 pool and linear layer read the map at fixed offsets from (r, c), so over a block of
cells each layer is computed once: the first conv at every position, the first pool
with stride 1, the second conv dilated by 2 over it, the second pool over offsets of 2,
and the linear layer as a 3x3 conv dilated by 4. That is about 40 thousand
multiply-adds per cell (including the tile's margin), against a million for one patch
through the CNN: 2-3 µs a cell on one core, about 0.6 s for a whole 512 x 512 map.

Blocks are square tiles of ``TILE`` cells, computed the first time a point in them
asks (a plan that explores a corner of a large map pays for that corner), and kept
with the world. A cell's code is always computed as part of its tile, so it does not
depend on which tiles were asked for first. The numbers equal the per-patch CNN's
(:meth:`derrt.models.gru.NumpyStep.patch_codes`) up to float32 rounding: the same
sums, grouped otherwise.
"""

from __future__ import annotations

import numpy as np

#: Side of a tile, in cells: each tile also computes a margin of 10 rows and columns of
#: the second conv, so larger tiles waste less but compute more that may not be needed.
TILE = 32


class MapCodes:
    """The codes of a (ny, nx) occupancy raster's cells under one CNN (:class:`NumpyStep`'s weights)."""

    def __init__(self, step, raster: np.ndarray) -> None:
        n = step.patch
        self.padded = np.pad(np.asarray(raster, dtype=np.float32), n // 2, constant_values=1.0)
        (self.w1, self.b1), (w2, self.b2) = step.conv1, step.conv2
        self.w2 = w2.reshape(3, 3, w2.shape[0] // 9, -1)                        # (ky, kx, in, out)
        self.side = ((n - 2) // 2 - 2) // 2                                     # the last pool's side: 3
        # the linear layer's weights per (row, column) of the last pool (torch flattens channel, row, column)
        fc = step.fc[0].astype(np.float32)
        self.fc_w = fc.reshape(-1, self.side * self.side, fc.shape[1]).transpose(1, 0, 2)   # (9, 64, E)
        self.fc_b = step.fc[1].astype(np.float32)
        self.shape = raster.shape
        self.codes = np.empty((*self.shape, fc.shape[1]))
        self.done = np.zeros((-(-self.shape[0] // TILE), -(-self.shape[1] // TILE)), dtype=bool)

    def lookup(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The codes of cells (rows[i], cols[i]): (m, E), computing the tiles not yet done."""
        ty, tx = rows // TILE, cols // TILE
        missing = ~self.done[ty, tx]
        if missing.any():
            for t in np.unique(ty[missing] * self.done.shape[1] + tx[missing]).tolist():
                self._tile(*divmod(t, self.done.shape[1]))
        return self.codes[rows, cols]

    def full(self) -> np.ndarray:
        """Every cell's code: (ny, nx, E)."""
        for ty, tx in zip(*np.nonzero(~self.done)):
            self._tile(int(ty), int(tx))
        return self.codes

    def _tile(self, ty: int, tx: int) -> None:
        r0, c0 = ty * TILE, tx * TILE
        rows, cols = min(TILE, self.shape[0] - r0), min(TILE, self.shape[1] - c0)
        reach = 4 * (self.side - 1)         # the linear layer reads the last pool at offsets 0, 4, 8
        h2, w2 = rows + reach + 2, cols + reach + 2          # the second conv's block
        h1, w1 = h2 + 5, w2 + 5                              # the first conv's block
        window = np.lib.stride_tricks.sliding_window_view(self.padded[r0:r0 + h1 + 2, c0:c0 + w1 + 2], (3, 3))
        c1 = np.maximum(window.reshape(-1, 9) @ self.w1 + self.b1, 0.0).reshape(h1, w1, -1)
        p1 = np.maximum(np.maximum(c1[:-1, :-1], c1[1:, :-1]), np.maximum(c1[:-1, 1:], c1[1:, 1:]))
        c2 = np.empty((h2, w2, self.w2.shape[3]), dtype=np.float32)
        c2[:] = self.b2
        for ky in range(3):                 # the second conv, dilated by 2 over the stride-1 pool
            for kx in range(3):
                c2 += p1[2 * ky:2 * ky + h2, 2 * kx:2 * kx + w2] @ self.w2[ky, kx]
        np.maximum(c2, 0.0, out=c2)
        p2 = np.maximum(np.maximum(c2[:-2, :-2], c2[2:, :-2]), np.maximum(c2[:-2, 2:], c2[2:, 2:]))
        code = np.zeros((rows, cols, self.fc_w.shape[2]), dtype=np.float32)
        for e in range(self.side):          # the linear layer, a 3x3 conv dilated by 4
            for f in range(self.side):
                code += p2[4 * e:4 * e + rows, 4 * f:4 * f + cols] @ self.fc_w[self.side * e + f]
        self.codes[r0:r0 + rows, c0:c0 + cols] = np.tanh(code + self.fc_b)
        self.done[ty, tx] = True
