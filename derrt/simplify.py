"""Path simplification: a planned path made shorter and smoother, every motion still valid.

A path RRT* returns is a chain of tree edges: it zigzags wherever the tree's random samples
led it, so a robot handed it would weave and turn for nothing. :func:`simplify_path` does
what OMPL's ``PathSimplifier`` does to a solution, in any :class:`derrt.spaces.StateSpace`
(the plane, a joint space, SE(2) poses), asking nothing but the space's metric and
interpolation and the collision checker's motion test:

1. **Shortcuts** (OMPL's ``reduceVertices`` and ``shortcutPath``): pick two random vertices
   ``i < j`` that are not neighbours, or two random points on two different segments (by
   arc length, snapped to a vertex when close to one); if the direct motion between them is
   valid and shorter than the stretch of path it replaces, cut that stretch out. Attempts
   are drawn in batches of :data:`BATCH` from the current path and their motions checked in
   one ``motions_valid`` call; of the valid ones that shorten the path, those replacing
   disjoint stretches are applied, largest gain first. Each applied change is a valid
   replacement of its own stretch, so the batch keeps the path valid, and the draw and the
   choice depend on the seed alone: the result is deterministic (unless a ``time_limit``
   cuts the work short, which depends on the machine).
2. **Smoothing** (OMPL's ``smoothBSpline``): every segment is cut at its midpoint, then an
   interior vertex moves to the midpoint of its neighbours' midpoints (a step of a
   B-spline's corner cutting), every other vertex at a time so that the moves of one
   half-pass are independent and their motions are checked in one call. A move is kept
   only if both new motions are valid and it shortens the path; a few passes round the
   corners the shortcuts left. Midpoints nothing moved, between vertices nothing moved, are
   dropped again.
3. **A final check**: every motion of the result is checked again in one ``motions_valid``
   call, and its cost (the sum of the space's distances along it) compared with the input's.
   Were a motion invalid or the cost larger (neither can happen), the input is returned.

A state repeated at once (a motion of length 0) is kept once. The first and last states
are the input's, bit for bit (the last lies in the goal region);
the states between are in the space's canonical form (:meth:`StateSpace.normalise`).
"""

from __future__ import annotations

import time

import numpy as np

from . import _validate
from .collision import CollisionChecker
from .exceptions import InvalidInputError, InvalidTypeError
from .spaces import SE2, RealVector, StateSpace

__all__ = ["BATCH", "SMOOTH_PASSES", "SNAP", "simplify_path"]

#: Shortcut attempts drawn from the path and checked together in one ``motions_valid`` call.
BATCH = 16
#: A random point on the path within this fraction of the path's cost of a vertex is that
#: vertex (OMPL's ``snapToVertex``).
SNAP = 0.005
#: Smoothing passes at most (OMPL's ``smoothBSpline`` default); each moves every interior vertex once.
SMOOTH_PASSES = 5
#: A change is kept only if it shortens the path by more than this fraction of the input's cost,
#: so that float rounding in the sums can never make the result longer than the input.
MIN_GAIN = 1e-10


def simplify_path(path: np.ndarray, space: StateSpace, checker: CollisionChecker, *, seed: int = 0,
                  max_steps: int | None = None, smooth: bool = True,
                  time_limit: float | None = None) -> np.ndarray:
    """``path`` ((n, space.dim) states, start to goal) shortened by shortcuts, then smoothed,
    with every motion valid under ``checker`` (module docstring).

    ``max_steps`` caps the shortcut attempts (default ``max(50, 10 * n)``); they also stop
    once ``max(3 * BATCH, 2 * n)`` attempts in a row change nothing, or when the path is down
    to a single motion. ``smooth=False`` skips the smoothing. ``time_limit`` (seconds) stops
    the shortcuts and the smoothing when spent (the final check still runs). A path of 1 or 2
    states is returned as it is (a float copy). The result's cost is never above the input's,
    and the same arguments (without a ``time_limit``) give the same result.

    Typical use, with the checker the planner used::

        result = derrt.plan(problem, seed=0)
        checker = derrt.rrtstar._checker_for(problem, "auto")
        path = simplify_path(result.path, problem.space, checker)
    """
    started = time.perf_counter()
    if not isinstance(space, StateSpace):
        raise InvalidTypeError(f"space must be a derrt.spaces.StateSpace, got {type(space).__name__}")
    if not isinstance(checker, CollisionChecker):
        raise InvalidTypeError(f"checker must be a derrt CollisionChecker, got {type(checker).__name__}")
    if checker.state_dim != space.dim:
        raise InvalidInputError(f"the checker checks states of dim {checker.state_dim}, the space's have dim "
                                f"{space.dim} ({space!r})")
    seed = _validate.integer("seed", seed, minimum=0)
    max_steps = _validate.integer("max_steps", max_steps, minimum=0, allow_none=True)
    smooth = _validate.flag("smooth", smooth)
    time_limit = _validate.real("time_limit", time_limit, minimum=0.0, allow_none=True)
    original = _check_path(path, space)
    n = len(original)
    if n <= 2:
        return original.copy()
    deadline = None if time_limit is None else started + time_limit

    work = original.copy()
    work[1:-1] = space.normalise(work[1:-1])
    work = _drop_repeats(work)
    cost = _cost(space, original)
    tol = MIN_GAIN * cost
    steps = max(50, 10 * n) if max_steps is None else max_steps
    work = _shortcut(work, space, checker, np.random.default_rng(seed), steps, max(3 * BATCH, 2 * n), tol,
                     deadline)
    if smooth:
        work = _smooth(work, space, checker, tol, deadline)

    out = work.copy()
    out[1:-1] = space.normalise(out[1:-1])
    out[0], out[-1] = original[0], original[-1]
    if not checker.motions_valid(out[:-1], out[1:]).all() or _cost(space, out) > cost:
        return original.copy()
    return out


def _check_path(path, space: StateSpace) -> np.ndarray:
    """``path`` as a finite float (n, space.dim) array, n >= 1, or an error naming what is wrong."""
    shape = f"(n, {space.dim})"
    if isinstance(path, (str, bytes)):
        raise InvalidTypeError(f"path must be an {shape} array of states of {space!r}, got {path!r}")
    try:
        raw = np.asarray(path)
    except ValueError:   # ragged rows
        raise InvalidInputError(f"path must be an {shape} array of states of {space!r}; its rows differ in "
                                f"length: {path!r}") from None
    if raw.dtype.kind not in "iuf":
        raise InvalidTypeError(f"path must be an {shape} array of numbers, got dtype {raw.dtype} from {path!r}")
    arr = raw.astype(float)
    if arr.ndim != 2 or arr.shape[1] != space.dim or len(arr) == 0:
        raise InvalidInputError(f"path must have shape {shape} with n >= 1 (states of {space!r}), "
                                f"got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        raise InvalidInputError(f"path must be finite: state {int(bad[0])} is {arr[bad[0]].tolist()}")
    return arr


def _drop_repeats(path: np.ndarray) -> np.ndarray:
    """``path`` with each run of equal states kept once (a motion of length 0 moves nothing:
    the motions left are the same), the first and last states kept."""
    same = (path[1:] == path[:-1]).all(axis=1)
    if not same.any():
        return path
    keep = np.concatenate([[True], ~same])
    if same[-1]:                       # the last run ends the path: keep its last state, not its first
        first = np.flatnonzero(keep)[-1]
        if first > 0:
            keep[first] = False
        keep[-1] = True
    return path[keep]


def _cost(space: StateSpace, path: np.ndarray) -> float:
    """The path's cost: the sum of the space's distances along it."""
    return float(np.sum(space.distances(path[:-1], path[1:])))


def _late(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() >= deadline


def _between(space: StateSpace, a: np.ndarray, b: np.ndarray, t) -> np.ndarray:
    """The states at fractions ``t[i]`` of the motions ``a[i] -> b[i]``: (m, d). The built-in
    spaces interpolate rows at once; another space is asked one motion at a time, as its
    :meth:`~derrt.spaces.StateSpace.interpolate` promises no more."""
    t = np.asarray(t, dtype=float)
    if type(space).interpolate in (RealVector.interpolate, SE2.interpolate):
        return space.interpolate(a, b, t)
    out = [space.interpolate(x, y, np.array([s]))[0] for x, y, s in zip(a, b, t.tolist())]
    return np.array(out, dtype=float).reshape(len(t), space.dim)


# --------------------------------------------------------------------------------------
# shortcuts
# --------------------------------------------------------------------------------------
def _shortcut(path: np.ndarray, space: StateSpace, checker: CollisionChecker, rng: np.random.Generator,
              max_steps: int, max_empty: int, tol: float, deadline: float | None) -> np.ndarray:
    steps = empty = 0
    while steps < max_steps and empty < max_empty and len(path) > 2 and not _late(deadline):
        k = min(BATCH, max_steps - steps)
        steps += k
        shorter = _shortcut_batch(path, space, checker, rng, k, tol)
        if shorter is None:
            empty += k
        else:
            path, empty = shorter, 0
    return path


def _propose(rng: np.random.Generator, seg: np.ndarray, k: int):
    """``k`` attempts on a path whose segments cost ``seg``: rows ``(s0, t0, s1, t1)``, the
    point at fraction ``t0`` of segment ``s0`` to the one at ``t1`` of segment ``s1``, and
    whether each is an attempt at all (two points on two different segments). Half are
    vertex pairs (``t0 = 0``, ``t1 = 1``: OMPL's ``reduceVertices``), half points drawn by arc
    length (``shortcutPath``). The random numbers drawn depend on ``k`` alone."""
    m = len(seg)                        # segments; vertices 0..m
    vertex = rng.random(k) < 0.5
    pairs = np.sort(rng.integers(0, m + 1, (k, 2)), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.sort(rng.random((k, 2)), axis=1) * cum[-1]

    s = np.clip(np.searchsorted(cum, u, side="right") - 1, 0, m - 1)
    off = u - cum[s]
    rem = seg[s] - off
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(seg[s] > 0, off / seg[s], 0.0)
    snap = SNAP * cum[-1]
    s0, t0, s1, t1 = s[:, 0].copy(), t[:, 0].copy(), s[:, 1].copy(), t[:, 1].copy()
    a_start = off[:, 0] <= snap              # the first point is its segment's start vertex
    a_end = ~a_start & (rem[:, 0] <= snap)   # ... its end vertex: the next segment's start
    t0[a_start | a_end] = 0.0
    s0[a_end] += 1
    b_end = rem[:, 1] <= snap                # the second point is its segment's end vertex
    b_start = ~b_end & (off[:, 1] <= snap)   # ... its start vertex: the previous segment's end
    t1[b_end | b_start] = 1.0
    s1[b_start] -= 1

    s0 = np.where(vertex, pairs[:, 0], s0)
    t0 = np.where(vertex, 0.0, t0)
    s1 = np.where(vertex, pairs[:, 1] - 1, s1)
    t1 = np.where(vertex, 1.0, t1)
    return s0, t0, s1, t1, s0 < s1


def _shortcut_batch(path: np.ndarray, space: StateSpace, checker: CollisionChecker, rng: np.random.Generator,
                    k: int, tol: float) -> np.ndarray | None:
    """One batch of ``k`` attempts on ``path``: the shortened path, or None if none applied."""
    seg = space.distances(path[:-1], path[1:])
    s0, t0, s1, t1, live = _propose(rng, seg, k)
    if not live.any():
        return None
    s0, t0, s1, t1 = s0[live], t0[live], s1[live], t1[live]
    # the new states: a vertex exactly where a point snapped to one
    a = path[s0].copy()
    inner_a = t0 > 0
    if inner_a.any():
        a[inner_a] = _between(space, path[s0[inner_a]], path[s0[inner_a] + 1], t0[inner_a])
    b = path[s1 + 1].copy()
    inner_b = t1 < 1
    if inner_b.any():
        b[inner_b] = _between(space, path[s1[inner_b]], path[s1[inner_b] + 1], t1[inner_b])
    # the motions that replace segments s0..s1: [path[s0] -> a], a -> b, [b -> path[s1 + 1]]
    new = space.distances(a, b)
    new[inner_a] += space.distances(path[s0[inner_a]], a[inner_a])
    new[inner_b] += space.distances(b[inner_b], path[s1[inner_b] + 1])
    old = np.array([seg[i:j + 1].sum() for i, j in zip(s0.tolist(), s1.tolist())])
    gain = old - new
    worth = np.flatnonzero(gain > tol)
    if not worth.size:
        return None

    starts = [a[worth], a[worth[inner_a[worth]]], b[worth[inner_b[worth]]]]
    ends = [b[worth], path[s0[worth[inner_a[worth]]]], path[s1[worth[inner_b[worth]]] + 1]]
    owner = np.concatenate([worth, worth[inner_a[worth]], worth[inner_b[worth]]])
    ok = checker.motions_valid(np.concatenate(starts), np.concatenate(ends))
    valid = np.zeros(len(s0), dtype=bool)
    valid[worth] = True
    valid[owner[~ok]] = False
    if not valid.any():
        return None

    # the valid ones on disjoint stretches, largest gain first (ties: the earlier attempt)
    taken = np.zeros(len(seg), dtype=bool)
    chosen = []
    for c in sorted(np.flatnonzero(valid).tolist(), key=lambda c: (-gain[c], c)):
        if not taken[s0[c]:s1[c] + 1].any():
            taken[s0[c]:s1[c] + 1] = True
            chosen.append(c)
    out = path
    for c in sorted(chosen, key=lambda c: -s0[c]):   # from the end: earlier indices stay put
        middle = [a[c:c + 1]] if inner_a[c] else []
        if inner_b[c]:
            middle.append(b[c:c + 1])
        out = np.concatenate([out[:s0[c] + 1], *middle, out[s1[c] + 1:]])
    return out


# --------------------------------------------------------------------------------------
# smoothing
# --------------------------------------------------------------------------------------
def _smooth(path: np.ndarray, space: StateSpace, checker: CollisionChecker, tol: float,
            deadline: float | None) -> np.ndarray:
    if len(path) < 3 or _late(deadline):
        return path
    n = len(path)
    sub = np.empty((2 * n - 1, path.shape[1]))
    sub[0::2] = path
    sub[1::2] = _between(space, path[:-1], path[1:], np.full(n - 1, 0.5))
    moved = np.zeros(len(sub), dtype=bool)
    for _ in range(SMOOTH_PASSES):
        changed = False
        for first in (1, 2):   # the midpoints, then the vertices: no two neighbours move at once
            if _late(deadline):
                break
            i = np.arange(first, len(sub) - 1, 2)
            if not i.size:
                continue
            prev, cur, nxt = sub[i - 1], sub[i], sub[i + 1]
            half = np.full(len(i), 0.5)
            c = _between(space, _between(space, prev, cur, half), _between(space, cur, nxt, half), half)
            old = space.distances(prev, cur) + space.distances(cur, nxt)
            new = space.distances(prev, c) + space.distances(c, nxt)
            keep = np.flatnonzero((old - new > tol) & (space.distances(cur, c) > tol))
            if not keep.size:
                continue
            ok = checker.motions_valid(np.concatenate([prev[keep], c[keep]]), np.concatenate([c[keep], nxt[keep]]))
            keep = keep[ok[:len(keep)] & ok[len(keep):]]
            if keep.size:
                sub[i[keep]] = c[keep]
                moved[i[keep]] = True
                changed = True
        if not changed:
            break
    # a midpoint nothing moved between vertices nothing moved lies on the segment it cut: drop it
    drop = np.zeros(len(sub), dtype=bool)
    drop[1::2] = ~moved[1::2] & ~moved[0:-1:2] & ~moved[2::2]
    return sub[~drop]
