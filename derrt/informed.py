"""Informed sampling (Gammell, Srinivasa, Barfoot, "Informed RRT*", IROS 2014).

Once a solution of cost ``c_best`` exists, only states ``x`` with
``|x - start| + |x - goal| < c_best`` can lie on a shorter path, and they fill a
prolate hyperspheroid with foci ``start`` and ``goal``. Sampling it uniformly
(instead of the whole space) concentrates the search where it can still pay.

derrt's goal is a ball of radius ``r`` around ``goal``: a path through ``x`` costs at
least ``|x - start| + |x - goal| - r``, so the set sampled here is the spheroid of
transverse diameter ``c_best + r`` -- it contains every state that can improve the
solution, and for ``r = 0`` it is Gammell's set exactly. The spheroid is clipped to
the bounds by rejection, from whichever of the two (the spheroid, the bounds) is
the smaller in volume, so that a large spheroid costs no more than plain sampling.
"""

from __future__ import annotations

import math

import numpy as np

#: Rounds of rejection before the draw gives up (never reached in practice).
MAX_ROUNDS = 64


class InformedSampler:
    """Uniform samples from ``{x in bounds : |x - a| + |x - b| <= diameter}``."""

    def __init__(self, a: np.ndarray, b: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        self.a, self.b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        self.dim = len(self.a)
        self.centre = 0.5 * (self.a + self.b)
        self.c_min = float(np.linalg.norm(self.b - self.a))
        self.rotation = rotation_to_world(self.b - self.a)
        self.bounds_volume = float(np.prod(self.high - self.low))

    def radii(self, diameter: float) -> np.ndarray:
        """The spheroid's semi-axes: ``diameter / 2`` along the foci, the rest equal."""
        r1 = 0.5 * diameter
        r2 = 0.5 * math.sqrt(max(diameter * diameter - self.c_min * self.c_min, 0.0))
        return np.array([r1] + [r2] * (self.dim - 1))

    def volume(self, diameter: float) -> float:
        d = self.dim
        return math.pi ** (d / 2) / math.gamma(d / 2 + 1) * float(np.prod(self.radii(diameter)))

    def inside(self, x: np.ndarray, diameter: float) -> np.ndarray:
        """(m, d) -> (m,) bool: in the spheroid (closed) and the bounds."""
        x = np.asarray(x, dtype=float)
        focal = np.linalg.norm(x - self.a, axis=1) + np.linalg.norm(x - self.b, axis=1)
        in_bounds = np.all((x >= self.low) & (x <= self.high), axis=1)
        return in_bounds & (focal <= diameter * (1.0 + 1e-12))

    def draw(self, rng: np.random.Generator, m: int, diameter: float) -> np.ndarray:
        """``m`` uniform samples of the clipped spheroid of transverse ``diameter``."""
        from_spheroid = self.volume(diameter) < self.bounds_volume
        out, have = np.empty((m, self.dim)), 0
        for _ in range(MAX_ROUNDS):
            n = 2 * (m - have) + 8
            x = self._spheroid(rng, n, diameter) if from_spheroid else rng.uniform(self.low, self.high,
                                                                                  (n, self.dim))
            x = x[self.inside(x, diameter)][:m - have]
            out[have:have + len(x)] = x
            have += len(x)
            if have == m:
                return out
        # practically unreachable (both sets hold the segment a-b, where a degenerate
        # spheroid lies): fill up from that segment rather than loop on
        t = rng.random((m - have, 1))
        out[have:] = self.a + t * (self.b - self.a)
        return out

    def _spheroid(self, rng: np.random.Generator, n: int, diameter: float) -> np.ndarray:
        """Uniform in the unit ball, scaled to the semi-axes, turned onto a-b, moved to the centre."""
        return self.centre + (unit_ball(rng, n, self.dim) * self.radii(diameter)) @ self.rotation.T


def unit_ball(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    """``n`` points uniform in the unit ``dim``-ball (a Gaussian direction, radius ``u^(1/d)``)."""
    z = rng.standard_normal((n, dim))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    return z * rng.random((n, 1)) ** (1.0 / dim)


def rotation_to_world(direction: np.ndarray) -> np.ndarray:
    """The rotation taking the first axis onto ``direction`` (Gammell et al., Eq. 9: the
    SVD of ``a1 e1^T``, made a proper rotation); the identity for a zero direction."""
    d = len(direction)
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        return np.eye(d)
    m = np.outer(direction / norm, np.eye(d)[0])
    u, _, vt = np.linalg.svd(m)
    s = np.ones(d)
    s[-1] = np.linalg.det(u) * np.linalg.det(vt)
    return u @ np.diag(s) @ vt
