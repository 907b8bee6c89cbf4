"""Collision backends: each other, GEOS (shapely) and hand-made cases."""

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import Point, box

from derrt import InvalidInputError, World
from derrt.collision import make_checker, segment_segment_distance

from .helpers import random_world


def _reference(world, r, a, b):
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    if world.obstacle_union.is_empty:
        return world.in_bounds(a) & world.in_bounds(b)
    return (shapely.distance(lines, world.obstacle_union) > r) & world.in_bounds(a) & world.in_bounds(b)


@given(seed=st.integers(0, 5000), r=st.sampled_from([0.0, 0.25, 1.5]))
def test_backends_agree_with_each_other_and_with_geos(seed, r):
    world = random_world(seed)
    rng = np.random.default_rng(seed)
    a = rng.uniform(world.low - 1, world.high + 1, (200, 2))
    b = a + rng.normal(0, 6, (200, 2))
    results = {name: make_checker(world, r, name).motions_valid(a, b)
               for name in ("vector", "fcl", "geos", "auto")}
    ref = _reference(world, r, a, b)
    for name, got in results.items():
        assert np.array_equal(got, ref), name
    p = rng.uniform(world.low, world.high, (200, 2))
    states = {name: make_checker(world, r, name).states_valid(p) for name in ("vector", "fcl", "geos")}
    ref_states = ~shapely.dwithin(shapely.points(p), world.obstacle_union, r) \
        if not world.obstacle_union.is_empty else np.ones(200, bool)
    for name, got in states.items():
        assert np.array_equal(got, ref_states), name


@pytest.mark.parametrize("backend", ["vector", "fcl", "geos", "auto"])
def test_hand_made_cases(backend):
    # a square with a square hole; a disc robot of radius 0.5
    world = World([(0, 20), (0, 20)], [box(5, 5, 15, 15).difference(box(8, 8, 12, 12))])
    c = make_checker(world, 0.5, backend)
    ok = c.motions_valid(np.array([[1, 1], [1, 1], [10, 10], [1, 4.4], [1, 4.6], [10, 10], [-1, 1]]),
                         np.array([[19, 1], [19, 19], [11, 11], [19, 4.4], [19, 4.6], [10, 10], [1, 1]]))
    #            below   diagonal  in hole  clear 0.6  grazes 0.4  point in hole  out of bounds
    assert ok.tolist() == [True, False, True, True, False, True, False]
    assert c.states_valid(np.array([[10, 10], [6, 6], [4.6, 10], [4.4, 10]])).tolist() == \
        [True, False, False, True]
    assert c.motion_checks == 7 and c.state_checks == 4 and c.checks == 11


def test_a_motion_wholly_inside_an_obstacle_collides():
    world = World([(0, 10), (0, 10)], [box(2, 2, 8, 8)])
    for backend in ("vector", "fcl", "geos"):
        assert not make_checker(world, 0.0, backend).motion_valid(np.array([4.0, 4.0]), np.array([5.0, 5.0]))


def test_point_robot_touching_a_corner_collides():
    world = World([(0, 10), (0, 10)], [box(4, 4, 6, 6)])
    for backend in ("vector", "fcl"):
        c = make_checker(world, 0.0, backend)
        assert not c.motion_valid(np.array([3.0, 5.0]), np.array([5.0, 7.0])), backend  # through (4, 6)
        assert c.motion_valid(np.array([3.0, 5.0]), np.array([3.9, 7.0])), backend


def test_segment_distance_matches_geos():
    rng = np.random.default_rng(0)
    p1, p2, q1, q2 = (rng.uniform(0, 10, (2000, 2)) for _ in range(4))
    p2[:50] = p1[:50]  # degenerate segments are points
    got = segment_segment_distance(p1, p2, q1, q2)
    lines_p = shapely.linestrings(np.stack([p1, p2], 1))
    lines_p[:50] = shapely.points(p1[:50])
    want = shapely.distance(lines_p, shapely.linestrings(np.stack([q1, q2], 1)))
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_concave_obstacle_split_for_fcl():
    u_shape = box(0, 0, 10, 10).difference(box(3, 3, 7, 10))
    world = World([(-5, 15), (-5, 15)], [u_shape, Point(12, 12).buffer(1)])
    v, f = make_checker(world, 0.2, "vector"), make_checker(world, 0.2, "fcl")
    pts = np.random.default_rng(1).uniform(-5, 15, (500, 2))
    assert np.array_equal(v.states_valid(pts), f.states_valid(pts))


def test_unknown_backend_and_bad_radius():
    world = World([(0, 1), (0, 1)])
    with pytest.raises(InvalidInputError, match="unknown collision backend 'gpu'"):
        make_checker(world, 0.0, "gpu")
    with pytest.raises(InvalidInputError, match="robot_radius"):
        make_checker(world, -1.0)


@pytest.mark.parametrize("backend", ["vector", "fcl", "geos", "auto"])
def test_contact_is_a_collision_on_slanted_edges(backend):
    tri = shapely.Polygon([(0.3, 0.1), (7.7, 1.9), (3.1, 8.3)])
    world = World([(-1, 10), (-1, 10)], [tri])
    c = make_checker(world, 0.0, backend)
    t = np.linspace(0.01, 0.99, 200)[:, None]
    on_edge = np.array([0.3, 0.1]) + t * np.array([7.4, 1.8])
    assert not c.states_valid(on_edge).any()
    outside = np.array([[5.0, -0.9]] * len(on_edge))
    assert not c.motions_valid(outside, on_edge).any()
    normal = np.array([1.8, -7.4]) / np.hypot(1.8, 7.4)          # outward, away from the triangle
    assert c.states_valid(on_edge + 1e-6 * normal).all()


@given(seed=st.integers(0, 5000), m=st.integers(1, 11))
def test_auto_small_batches_agree_with_geos(seed, m):
    world = random_world(seed)
    rng = np.random.default_rng(seed)
    a = rng.uniform(world.low, world.high, (m, 2))
    b = np.clip(a + rng.normal(0, 5, (m, 2)), world.low, world.high)
    assert np.array_equal(make_checker(world, 0.4, "auto").motions_valid(a, b), _reference(world, 0.4, a, b))


@pytest.mark.parametrize("scale", [1e-8, 1e-3, 1e4, 1e9])
@pytest.mark.parametrize("backend", ["vector", "fcl", "geos"])
def test_backends_are_exact_at_any_scale(scale, backend):
    world = World([(0, 20 * scale), (0, 20 * scale)], [box(8 * scale, 0, 10 * scale, 12 * scale)])
    c = make_checker(world, 0.5 * scale, backend)
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 20 * scale, (300, 2))
    b = rng.uniform(0, 20 * scale, (300, 2))
    assert np.array_equal(c.motions_valid(a, b), _reference(world, 0.5 * scale, a, b))
    inside = np.array([[8.5, 3.0], [9.0, 11.0]]) * scale          # wholly inside the wall
    assert not c.motions_valid(inside[:1], inside[1:]).any()


# -- the grid backend ------------------------------------------------------------------------


def _grid_world(seed: int, shape=(24, 30), density=0.25, resolution=0.5, origin=(-3.0, 2.0)) -> World:
    rng = np.random.default_rng(seed)
    return World.from_occupancy(rng.random(shape) < density, resolution=resolution, origin=origin)


@given(seed=st.integers(0, 5000), length=st.sampled_from([0.3, 2.0, 9.0]))
def test_the_grid_backend_agrees_with_geos_on_random_motions(seed, length):
    world = _grid_world(seed)
    rng = np.random.default_rng(seed)
    a = rng.uniform(world.low - 0.5, world.high + 0.5, (300, 2))
    angle = rng.uniform(0, 2 * np.pi, 300)
    b = a + length * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    grid, geos = make_checker(world, 0.0, "grid"), make_checker(world, 0.0, "geos")
    assert np.array_equal(grid.motions_valid(a, b), geos.motions_valid(a, b))
    assert np.array_equal(grid.states_valid(a), geos.states_valid(a))
    assert isinstance(make_checker(world, 0.0), type(grid))            # "auto" on a grid world
    assert not isinstance(make_checker(world, 0.1), type(grid))        # a disc robot: GEOS


def test_the_grid_backend_counts_touching_a_cell_as_collision():
    grid = np.zeros((6, 6), bool)
    grid[2, 2] = True                                  # the cell [2, 3] x [2, 3]
    c = make_checker(World.from_occupancy(grid), 0.0, "grid")
    a = np.array([[1.0, 4.0], [0.5, 2.5], [3.0, 0.5], [0.5, 0.5], [0.5, 0.5], [2.0, 0.5], [2.5, 3.0]])
    b = np.array([[3.0, 2.0], [1.99, 2.5], [3.0, 5.5], [4.5, 1.5], [2.0, 2.0], [2.0, 5.5], [2.5, 3.0]])
    #   corner (2, 3) on the diagonal / stops short / along the right side / clear below /
    #   ends on the corner (2, 2) / along the left side / a point on the top edge
    assert c.motions_valid(a, b).tolist() == [False, True, False, True, False, False, False]
    assert c.states_valid(np.array([[2.0, 2.0], [3.0, 3.0], [2.5, 2.5], [1.999, 2.5], [3.5, 3.5]])).tolist() \
        == [False, False, False, True, True]
    single = [c.motion_valid(x, y) for x, y in zip(a, b)]
    assert single == c.motions_valid(a, b).tolist()


def test_the_grid_backend_refuses_what_it_cannot_check():
    with pytest.raises(InvalidInputError, match="grid"):
        make_checker(World([(0, 1), (0, 1)], [box(0.2, 0.2, 0.4, 0.4)]), 0.0, "grid")
    with pytest.raises(InvalidInputError, match="robot_radius=0"):
        make_checker(_grid_world(0), 0.5, "grid")


@pytest.mark.parametrize("backend", ["geos", "grid", "vector"])
def test_one_motion_row_against_many_broadcasts(backend):
    grid = np.zeros((4, 4), bool)
    grid[2, 2] = True                                                      # the cell [2, 3] x [2, 3]
    world = World.from_occupancy(grid)
    c = make_checker(world, 0.0, backend)
    a = np.array([[0.5, 0.5]])
    b = np.array([[0.5, 3.5], [3.5, 3.5], [5.0, 0.5]])                   # clear, through a block, out of bounds
    assert c.motions_valid(a, b).tolist() == [True, False, False]
    assert c.motions_valid(b, a).tolist() == [True, False, False]
