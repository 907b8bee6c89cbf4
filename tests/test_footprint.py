"""Footprints and their checker: every motion the checker accepts is clear under an independent
dense sweep of the placed polygon (shapely's own transforms), and the checker is not much more
cautious than its stated margin."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.affinity import rotate
from shapely.geometry import Point, box

import derrt
from derrt.exceptions import InvalidInputError, InvalidTypeError
from derrt.footprint_checker import FootprintChecker
from tests.helpers import placed_body, sweep_clear

RECT = [[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]]


def random_footprint(rng) -> derrt.Footprint:
    """A star-shaped polygon about a point near the reference point (convex or not)."""
    m = int(rng.integers(3, 9))
    angles = np.sort(rng.uniform(0, 2 * math.pi, m))
    angles += np.linspace(0, 0.3, m)   # distinct
    radii = rng.uniform(0.1, 0.6, m)
    centre = rng.uniform(-0.1, 0.1, 2)
    pts = centre + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
    poly = shapely.Polygon(pts)
    if not poly.is_valid or poly.area < 1e-3:
        return derrt.Footprint(RECT)
    return derrt.Footprint(pts, margin=float(rng.uniform(0.005, 0.05)))


def random_room(rng) -> derrt.World:
    obstacles = []
    for _ in range(int(rng.integers(1, 7))):
        c, s = rng.uniform(0, 6, 2), rng.uniform(0.1, 1.5, 2)
        obstacles.append(rotate(box(*(c - s / 2), *(c + s / 2)), rng.uniform(0, 90)))
    for _ in range(int(rng.integers(0, 4))):   # thin walls and posts: what a coarse sweep would step over
        c, length, thick = rng.uniform(0, 6, 2), rng.uniform(0.3, 3.0), rng.uniform(0.005, 0.05)
        wall = box(c[0] - length / 2, c[1] - thick / 2, c[0] + length / 2, c[1] + thick / 2)
        obstacles.append(rotate(wall, rng.uniform(0, 180)) if rng.random() < 0.7 else Point(*c).buffer(thick))
    if rng.random() < 0.3:
        obstacles.append(Point(*rng.uniform(0, 6, 2)).buffer(rng.uniform(0.1, 0.8)))
    return derrt.World([(0.0, 6.0), (0.0, 6.0)], obstacles)


def random_motions(rng, n):
    a = np.column_stack([rng.uniform(0, 6, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    step = rng.uniform(0, 1.5, (n, 2)) * rng.choice([-1, 1], (n, 2))
    b = np.column_stack([np.clip(a[:, :2] + step, 0, 6), rng.uniform(-math.pi, math.pi, n)])
    return a, b


@given(seed=st.integers(0, 100_000))
def test_no_motion_the_checker_accepts_touches_an_obstacle(seed):
    rng = np.random.default_rng(seed)
    world, fp = random_room(rng), random_footprint(rng)
    problem = derrt.Problem(world, (0.0, 0.0, 0.0), (1.0, 1.0, 0.0), footprint=fp)
    checker = FootprintChecker(world, fp)
    a, b = random_motions(rng, 24)
    batch = checker.motions_valid(a, b)
    one = np.array([checker.motion_valid(x, y) for x, y in zip(a, b)])
    np.testing.assert_array_equal(batch, one)            # a batch answers as single checks do
    for x, y, ok in zip(a, b, batch):
        if ok:
            assert sweep_clear(problem, np.array([x, y])), (x, y)
    states = checker.states_valid(a)
    union = world.obstacle_union
    for x, ok in zip(a, states):
        body = placed_body(fp, x)
        if ok:
            assert not body.intersects(union)
        if body.buffer(fp.margin, quad_segs=16).intersects(union):   # within the margin: refused
            assert not ok


@settings(max_examples=80)
@given(seed=st.integers(0, 100_000))
def test_a_post_on_the_path_of_any_point_of_the_body_is_found(seed):
    """A post where some point of the body's outline passes mid-motion (at a random moment,
    mostly between the poses the checker places) makes the motion collide: it must be refused.
    Half the motions turn in place with the post where the farthest corner passes: touched for
    an instant only, which a sweep with too few poses steps over."""
    rng = np.random.default_rng(seed)
    fp = random_footprint(rng)
    a, b = random_motions(rng, 1)
    a, b = a[0], b[0]
    spin = seed % 2 == 0
    if spin:
        b[:2] = a[:2]
    turn = (b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi
    t = float(rng.uniform(0, 1))
    at_t = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * turn)
    outline = placed_body(fp, at_t).exterior
    if spin:
        corners = np.asarray(outline.coords)[:-1]
        post = Point(corners[np.argmax(np.hypot(*(corners - a[:2]).T))])
    else:
        post = outline.interpolate(float(rng.uniform(0, 1)), normalized=True)
    world = derrt.World([(-2.0, 8.0), (-2.0, 8.0)], [post.buffer(1e-4, quad_segs=2)])
    assert not FootprintChecker(world, fp).motion_valid(a, b)


@given(seed=st.integers(0, 100_000))
def test_the_checker_refuses_only_motions_that_come_near_an_obstacle(seed):
    """A rectangle's grown corners reach sqrt(2) margins out: a motion whose sweep keeps the body
    1.5 margins (plus the sampling's slack) from every obstacle is accepted."""
    rng = np.random.default_rng(seed)
    world, fp = random_room(rng), derrt.Footprint(RECT, margin=float(rng.uniform(0.01, 0.05)))
    checker = FootprintChecker(world, fp)
    union = world.obstacle_union
    a, b = random_motions(rng, 12)
    spacing = fp.margin / 10
    for x, y, ok in zip(a, b, checker.motions_valid(a, b)):
        turn = (y[2] - x[2] + math.pi) % (2 * math.pi) - math.pi
        n = max(int(np.ceil((np.hypot(*(y[:2] - x[:2])) + fp.radius * abs(turn)) / spacing)), 1)
        gap = min(placed_body(fp, (x[0] + t * (y[0] - x[0]), x[1] + t * (y[1] - x[1]), x[2] + t * turn))
                  .distance(union) for t in np.linspace(0, 1, n + 1))
        if gap > 1.5 * fp.margin + spacing:
            assert ok, (x, y, gap)


@given(seed=st.integers(0, 100_000))
def test_the_grown_body_holds_every_point_within_the_margin(seed):
    fp = random_footprint(np.random.default_rng(seed))
    grown = shapely.Polygon(fp.grown)
    assert grown.is_valid and shapely.is_ccw(grown.exterior)
    round_growth = fp.polygon.buffer(fp.margin * 0.999, quad_segs=64)
    assert grown.contains(round_growth)


def test_a_turn_that_swings_a_corner_into_a_wall_is_refused():
    # a pure rotation in place: the ends of a long body sweep a disc, the straight poses do not touch
    world = derrt.World([(0.0, 4.0), (0.0, 4.0)], [box(2.0, 2.45, 2.1, 2.55)])
    fp = derrt.Footprint([[0.6, 0.05], [-0.6, 0.05], [-0.6, -0.05], [0.6, -0.05]], margin=0.01)
    checker = FootprintChecker(world, fp)
    a, b = np.array([2.0, 2.0, 0.0]), np.array([2.0, 2.0, 3.0])   # through pi/2, where it hits the box
    assert checker.state_valid(a) and checker.state_valid(b)
    assert not checker.motion_valid(a, b)
    assert not sweep_clear(derrt.Problem(world, a, b, footprint=fp), np.array([a, b]))
    back = np.array([2.0, 2.0, -0.1])   # the short way round from 0 to -0.1: clear
    assert checker.motion_valid(a, back)


def test_the_heading_is_free_and_the_position_bounded():
    world = derrt.World([(0.0, 4.0), (0.0, 4.0)])
    checker = FootprintChecker(world, derrt.Footprint(RECT))
    assert checker.state_dim == 3
    assert checker.states_valid(np.array([[1.0, 1.0, 10.0], [5.0, 1.0, 0.0]])).tolist() == [True, False]


@pytest.mark.parametrize("points, error, match", [
    ([[0, 0], [1, 0]], InvalidInputError, "at least 3"),
    ([[0, 0], [1, 0], [1, float("nan")]], InvalidInputError, "finite"),
    ([[0, 0], [1, 1], [1, 0], [0, 1]], InvalidInputError, "not a simple polygon"),
    ([[0, 0], [1, 0], [2, 0]], InvalidInputError, "not a simple polygon"),
    ("not a list", InvalidInputError, "nav2"),
    ([["a", "b"], [1, 0], [0, 1]], InvalidTypeError, "vertices"),
])
def test_a_bad_footprint_is_named(points, error, match):
    with pytest.raises(error, match=match):
        derrt.Footprint.parse(points)


def test_footprints_read_as_nav2_writes_them():
    fp = derrt.Footprint.parse("[[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]]")
    assert fp == derrt.Footprint(RECT) and not fp.is_disc
    assert fp.radius == pytest.approx(math.hypot(0.3, 0.2))
    assert shapely.is_ccw(shapely.Polygon(fp.points).exterior)   # nav2's clockwise order, turned
    assert derrt.Footprint.parse(0.25) == derrt.Footprint.disc(0.25)
    with pytest.raises(InvalidInputError, match="margin"):
        derrt.Footprint(RECT, margin=0.0)
    with pytest.raises(InvalidInputError, match="radius"):
        derrt.Footprint.disc(-1.0)


@given(seed=st.integers(0, 100_000))
def test_the_clearance_shortcut_changes_no_answer(seed):
    """Poses and motions far from the walls are certified by the clearance map; every answer is
    the one the placed polygons give."""
    rng = np.random.default_rng(seed)
    world, fp = random_room(rng), random_footprint(rng)
    fast = FootprintChecker(world, fp)
    slow = FootprintChecker(world, fp)
    slow._far = None
    a, b = random_motions(rng, 30)
    np.testing.assert_array_equal(fast.states_valid(a), slow.states_valid(a))
    np.testing.assert_array_equal(fast.motions_valid(a, b), slow.motions_valid(a, b))
    assert [fast.motion_valid(x, y) for x, y in zip(a, b)] == [slow.motion_valid(x, y) for x, y in zip(a, b)]
    assert fast.poses_checked <= slow.poses_checked
