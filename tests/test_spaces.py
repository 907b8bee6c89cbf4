"""State spaces: SE(2)'s metric and motions from first principles, RealVector as the planner
always was, and the linear index against a plain Python scan."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from derrt.exceptions import EmptyIndexError, InvalidInputError
from derrt.neighbors import LinearIndex
from derrt.spaces import SE2, RealVector, steer_point, steer_points, wrap_angle

SPACE = SE2([0.0, 0.0], [10.0, 5.0])


def pose(rng):
    return np.array([rng.uniform(0, 10), rng.uniform(0, 5), rng.uniform(-math.pi, math.pi)])


def reference_distance(a, b, w=0.5):
    """OMPL's SE(2) distance, written out: position Euclidean, heading the shorter arc."""
    turn = abs(b[2] - a[2]) % (2 * math.pi)
    return math.hypot(b[0] - a[0], b[1] - a[1]) + w * min(turn, 2 * math.pi - turn)


@given(seed=st.integers(0, 10_000))
def test_se2_distance_is_omplss_metric(seed):
    rng = np.random.default_rng(seed)
    a, b, c = pose(rng), pose(rng), pose(rng)
    d = SPACE.distance
    assert d(a, b) == pytest.approx(reference_distance(a, b), abs=1e-12)
    assert d(a, a) == 0.0
    assert d(a, b) == pytest.approx(d(b, a), abs=1e-12)
    assert d(a, c) <= d(a, b) + d(b, c) + 1e-12
    turned = a + np.array([0.0, 0.0, 2 * math.pi])
    assert d(turned, b) == pytest.approx(d(a, b), abs=1e-9)
    rows = np.array([a, b, c])
    np.testing.assert_allclose(SPACE.distances(a, rows), [d(a, x) for x in rows], atol=1e-12)
    assert d(a, b) <= SPACE.extent + 1e-12


@given(seed=st.integers(0, 10_000), step=st.floats(0.05, 8.0))
def test_se2_steer_moves_at_most_the_step_along_the_motion(seed, step):
    rng = np.random.default_rng(seed)
    near, rand = np.array([pose(rng) for _ in range(6)]), np.array([pose(rng) for _ in range(6)])
    rows = SPACE.steer_points(near, rand, step)
    for a, b, mu in zip(near, rand, rows):
        one = SPACE.steer_point(a, b, step)
        np.testing.assert_array_equal(one, mu)                  # one and many agree bit for bit
        full = SPACE.distance(a, b)
        assert SPACE.distance(a, mu) == pytest.approx(min(step, full), abs=1e-9)
        assert SPACE.distance(a, mu) + SPACE.distance(mu, b) == pytest.approx(full, abs=1e-9)   # on the way
        assert -math.pi <= mu[2] < math.pi


@given(seed=st.integers(0, 10_000))
def test_se2_interpolation_turns_the_shorter_way_at_constant_rate(seed):
    rng = np.random.default_rng(seed)
    a, b = pose(rng), pose(rng)
    t = np.linspace(0.0, 1.0, 11)
    states = SPACE.interpolate(a, b, t)
    np.testing.assert_allclose(states[0], a, atol=1e-12)
    assert SPACE.distance(states[-1], b) == pytest.approx(0.0, abs=1e-9)
    full = SPACE.distance(a, b)
    np.testing.assert_allclose([SPACE.distance(a, s) for s in states], t * full, atol=1e-9)
    turn = wrap_angle(np.diff(np.unwrap(states[:, 2])))
    assert np.all(np.abs(turn) <= math.pi / 10 + 1e-9)   # never the long way round


def test_se2_refuses_bounds_outside_the_plane_and_a_bad_weight():
    with pytest.raises(InvalidInputError, match="2 coordinates"):
        SE2([0, 0, 0], [1, 1, 1])
    with pytest.raises(InvalidInputError, match="heading_weight"):
        SE2([0, 0], [1, 1], heading_weight=0.0)


@given(seed=st.integers(0, 10_000), dim=st.integers(2, 5))
def test_real_vector_is_the_planners_euclidean_geometry(seed, dim):
    rng = np.random.default_rng(seed)
    space = RealVector(np.zeros(dim), np.ones(dim))
    a, b = rng.uniform(0, 1, (2, 6, dim))
    np.testing.assert_array_equal(space.steer_points(a, b, 0.3), steer_points(a, b, 0.3))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(space.steer_point(x, y, 0.3), steer_point(x, y, 0.3))
        d = y - x
        assert space.distance(x, y) == math.sqrt(d @ d)
    assert space.extent == pytest.approx(math.sqrt(dim))


@given(seed=st.integers(0, 10_000), n=st.integers(1, 200))
def test_linear_index_answers_as_a_python_scan(seed, n):
    rng = np.random.default_rng(seed)
    points = np.array([pose(rng) for _ in range(n)])
    index = LinearIndex(SPACE, capacity=2)
    for i, x in enumerate(points):
        assert index.add(x) == i
    for q in (pose(rng) for _ in range(5)):
        d = [reference_distance(q, p) for p in points]
        i, dist = index.nearest(q)
        assert dist == pytest.approx(min(d), abs=1e-12) and d[i] == pytest.approx(min(d), abs=1e-12)
        r, k = float(rng.uniform(0.1, 6.0)), int(rng.integers(1, n + 3))
        idx, dist = index.k_nearest(q, k, r)
        inside = sorted(j for j in range(n) if d[j] <= r)
        want = sorted(sorted(inside, key=lambda j: d[j])[:k])
        if len(inside) > k:   # ties at the k-th distance may pick either
            assert len(idx) == k and max(dist) == pytest.approx(sorted(d[j] for j in inside)[k - 1], abs=1e-12)
        else:
            assert sorted(idx.tolist()) == want
        np.testing.assert_allclose(dist, [d[j] for j in idx], atol=1e-12)


@given(seed=st.integers(0, 10_000), n0=st.integers(1, 50), added=st.integers(0, 10))
def test_linear_lookahead_stays_exact_as_points_arrive(seed, n0, added):
    rng = np.random.default_rng(seed)
    index = LinearIndex(SPACE)
    for _ in range(n0):
        index.add(pose(rng))
    queries = np.array([pose(rng) for _ in range(8)])
    ahead = index.lookahead(queries)
    snapshot = [index.nearest(q)[0] for q in queries]
    np.testing.assert_array_equal(ahead.at_snapshot, snapshot)
    new = pose(rng)
    farther = ahead.farther_than_snapshot(new, 0, 8)
    for _ in range(added):
        index.add(new if rng.random() < 0.5 else pose(rng))
    for j, q in enumerate(queries):
        assert SPACE.distance(q, index.points[ahead.nearest(j)]) == pytest.approx(index.nearest(q)[1], abs=1e-12)
        assert farther[j] == (SPACE.distance(q, new) >= SPACE.distance(q, index.points[snapshot[j]]))


def test_an_empty_linear_index_says_so():
    with pytest.raises(EmptyIndexError):
        LinearIndex(SPACE).nearest(np.zeros(3))
    assert LinearIndex(SPACE).k_nearest(np.zeros(3), 3)[0].size == 0
