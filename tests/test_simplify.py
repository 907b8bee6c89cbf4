"""The path simplifier: a planned path comes back no longer, with the same ends and every motion
clear under independent checks (GEOS on the segments, a dense sweep of the placed body in
SE(2)); the same seed gives the same path; bad input is named."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import box

import derrt
from derrt.collision import CollisionChecker, make_checker
from derrt.exceptions import InvalidInputError, InvalidTypeError
from derrt.footprint_checker import FootprintChecker
from derrt.rrtstar import _checker_for
from derrt.simplify import simplify_path
from derrt.spaces import SE2, RealVector

from .helpers import path_clear_sampled, random_problem, segments_clear_exact, sweep_clear

ROBOT = derrt.Footprint([[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]])
EMPTY = derrt.World([(0.0, 20.0), (0.0, 10.0)], [])


def cost(space, path: np.ndarray) -> float:
    """The path's cost as the simplifier counts it (the space's distances, summed)."""
    return float(np.sum(space.distances(path[:-1], path[1:])))


def zigzag() -> np.ndarray:
    return np.array([[1.0, 1.0]] + [[1.0 + 2 * i, 9.0 if i % 2 else 1.0] for i in range(1, 9)] + [[19.0, 5.0]])


class Recording(CollisionChecker):
    """A user's checker: the disc of radius 2 about (10, 5) is blocked (tested by sampling the
    motion densely); it records the motions of every ``motions_valid`` call."""

    def __init__(self, world):
        super().__init__(world)
        self.calls = []

    def motions_valid(self, a, b):
        self.calls.append((np.array(a, dtype=float), np.array(b, dtype=float)))
        return super().motions_valid(a, b)

    def _states_clear(self, p):
        return np.hypot(p[:, 0] - 10.0, p[:, 1] - 5.0) > 2.0

    def _motions_clear(self, a, b):
        t = np.linspace(0.0, 1.0, 401)[:, None, None]
        pts = a + t * (b - a)
        return (np.hypot(pts[..., 0] - 10.0, pts[..., 1] - 5.0) > 2.0).all(axis=0)


# --------------------------------------------------------------------------------------
# in the plane
# --------------------------------------------------------------------------------------
def test_a_zigzag_in_an_empty_world_becomes_the_straight_motion():
    space, path = RealVector(EMPTY.low, EMPTY.high), zigzag()
    out = simplify_path(path, space, make_checker(EMPTY))
    np.testing.assert_array_equal(out, path[[0, -1]])
    assert cost(space, out) < cost(space, path)


def test_a_path_under_a_users_obstacle_stays_round_it_and_the_last_call_checks_the_whole_result():
    space, checker = RealVector(EMPTY.low, EMPTY.high), Recording(EMPTY)
    path = np.array([[1.0, 5.0], [4.0, 1.0], [7.0, 3.0], [10.0, 1.0], [13.0, 3.0], [16.0, 1.0], [19.0, 5.0]])
    assert checker.motions_valid(path[:-1], path[1:]).all()
    checker.calls.clear()
    out = simplify_path(path, space, checker, seed=3)
    assert cost(space, out) < cost(space, path)
    np.testing.assert_array_equal(out[[0, -1]], path[[0, -1]])
    a, b = checker.calls[-1]                       # the final check: every motion of the result at once
    np.testing.assert_array_equal(a, out[:-1])
    np.testing.assert_array_equal(b, out[1:])
    assert checker._motions_clear(out[:-1], out[1:]).all()
    # the attempts were checked in batches: far fewer calls than motions checked
    assert len(checker.calls) * 4 < checker.motion_checks


@settings(max_examples=25)
@given(seed=st.integers(0, 10_000), radius=st.sampled_from([0.0, 0.5]), fine=st.booleans())
def test_a_planned_path_comes_back_no_longer_and_clear(seed, radius, fine):
    problem = random_problem(seed, robot_radius=radius)
    step = 0.03 * problem.world.diagonal if fine else None   # fine: a long zigzag of short edges
    result = derrt.plan(problem, max_samples=800, seed=seed, step_size=step)
    if not result.solved:
        return
    path, space = result.path, problem.space
    out = simplify_path(path, space, _checker_for(problem, "auto"), seed=seed)
    np.testing.assert_array_equal(out[0], path[0])
    np.testing.assert_array_equal(out[-1], path[-1])
    assert cost(space, out) <= cost(space, path)
    assert len(out) == 1 or segments_clear_exact(problem, out[:-1], out[1:]).all()
    assert path_clear_sampled(problem, out)
    if fine and len(path) > 4:
        assert cost(space, out) < cost(space, path)
    # deterministic for the seed
    again = simplify_path(path, space, _checker_for(problem, "auto"), seed=seed)
    np.testing.assert_array_equal(again, out)


def test_smoothing_rounds_a_corner_and_never_cuts_into_an_obstacle():
    space = RealVector(EMPTY.low, EMPTY.high)
    corner = np.array([[2.0, 2.0], [8.0, 8.0], [14.0, 2.0]])
    free = simplify_path(corner, space, make_checker(EMPTY), max_steps=0)
    assert len(free) > 3 and cost(space, free) < cost(space, corner)
    np.testing.assert_array_equal(free[[0, -1]], corner[[0, -1]])
    # a wall under the corner: the path bends round it, and every move is refused or kept clear
    world = derrt.World(EMPTY.bounds.tolist(), [box(7.5, 0.0, 8.5, 7.0)])
    problem = derrt.Problem(world, corner[0], corner[-1], goal_radius=0.5)
    out = simplify_path(corner, space, make_checker(world))
    assert cost(space, out) <= cost(space, corner)
    assert segments_clear_exact(problem, out[:-1], out[1:]).all()
    assert path_clear_sampled(problem, out)


def test_an_invalid_path_comes_back_as_it_was():
    world = derrt.World(EMPTY.bounds.tolist(), [box(9.0, 0.0, 11.0, 10.0)])   # a wall across the world
    path = np.array([[1.0, 5.0], [10.0, 5.0], [19.0, 5.0], [19.0, 1.0]])
    out = simplify_path(path, RealVector(world.low, world.high), make_checker(world))
    np.testing.assert_array_equal(out, path)
    assert out is not path


def test_a_space_with_its_own_interpolation_gets_the_same_path():
    class OwnInterpolation(RealVector):     # asked one motion at a time
        def interpolate(self, a, b, t):
            assert np.ndim(a) == 1 and np.ndim(b) == 1
            return super().interpolate(a, b, t)

    problem = random_problem(5)
    result = derrt.plan(problem, max_samples=800, seed=5, step_size=0.03 * problem.world.diagonal)
    assert result.solved and len(result.path) > 4
    checker = _checker_for(problem, "auto")
    mine = simplify_path(result.path, OwnInterpolation(problem.world.low, problem.world.high), checker, seed=1)
    np.testing.assert_array_equal(mine, simplify_path(result.path, problem.space, checker, seed=1))


def test_no_work_allowed_is_the_input():
    space, path = RealVector(EMPTY.low, EMPTY.high), zigzag()
    checker = make_checker(EMPTY)
    np.testing.assert_array_equal(simplify_path(path, space, checker, max_steps=0, smooth=False), path)
    np.testing.assert_array_equal(simplify_path(path, space, checker, time_limit=0.0), path)
    assert len(simplify_path(path, space, checker, max_steps=1, smooth=False)) >= 2


def test_a_repeated_state_is_dropped():
    space, checker = RealVector(EMPTY.low, EMPTY.high), make_checker(EMPTY)
    path = np.array([[1.0, 1.0], [1.0, 1.0], [5.0, 1.0], [5.0, 1.0], [5.0, 9.0], [5.0, 9.0]])
    out = simplify_path(path, space, checker, max_steps=0, smooth=False)
    np.testing.assert_array_equal(out, path[[0, 2, 5]])
    assert cost(space, out) == cost(space, path)


def test_one_or_two_states_come_back_unchanged():
    space, checker = RealVector(EMPTY.low, EMPTY.high), make_checker(EMPTY)
    for path in (np.array([[1.0, 2.0]]), np.array([[1.0, 2.0], [3.0, 4.0]])):
        out = simplify_path(path, space, checker)
        np.testing.assert_array_equal(out, path)
        assert out is not path
    assert simplify_path([[1, 2], [3, 4]], space, checker).dtype == float


# --------------------------------------------------------------------------------------
# in SE(2)
# --------------------------------------------------------------------------------------
def room(seed: int) -> derrt.Problem:
    """A 6 x 6 m room with one or two boxes between a start on the left and a goal on the right."""
    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(int(rng.integers(1, 3))):
        c, s = rng.uniform([2.2, 0.5], [3.8, 5.5]), rng.uniform(0.4, 1.6, 2)
        obstacles.append(box(*(c - s / 2), *(c + s / 2)))
    world = derrt.World([(0.0, 6.0), (0.0, 6.0)], obstacles)
    start = (0.8, float(rng.uniform(0.8, 5.2)), float(rng.uniform(-math.pi, math.pi)))
    goal = (5.2, float(rng.uniform(0.8, 5.2)), float(rng.uniform(-math.pi, math.pi)))
    return derrt.Problem(world, start=start, goal=goal, goal_radius=0.3, footprint=ROBOT)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_planned_pose_path_comes_back_shorter_and_its_sweep_clear(seed):
    problem = room(seed)
    result = derrt.plan(problem, max_samples=1500, seed=seed, step_size=1.0)
    assert result.solved and len(result.path) > 3
    path, space = result.path, problem.space
    checker = FootprintChecker(problem.world, problem.footprint)
    out = simplify_path(path, space, checker, seed=seed)
    np.testing.assert_array_equal(out[0], path[0])
    np.testing.assert_array_equal(out[-1], path[-1])
    assert problem.in_goal(out[-1])
    assert cost(space, out) < cost(space, path)
    assert np.all((out[:, 2] >= -math.pi) & (out[:, 2] < math.pi))
    assert sweep_clear(problem, out)
    np.testing.assert_array_equal(simplify_path(path, space, checker, seed=seed), out)


def test_headings_across_the_wrap_turn_the_short_way():
    space = SE2(EMPTY.low[:2], EMPTY.high[:2])
    checker = FootprintChecker(EMPTY, ROBOT)
    path = np.array([[2.0, 5.0, 3.0], [4.0, 7.0, -3.0], [6.0, 3.0, 3.1], [8.0, 5.0, -3.1]])
    out = simplify_path(path, space, checker)
    np.testing.assert_array_equal(out, path[[0, -1]])     # one motion, turning 0.18 rad through pi
    assert cost(space, out) == pytest.approx(math.hypot(6.0, 0.0) + 0.5 * (2 * math.pi - 6.1))


# --------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, error, match", [
    (dict(path=np.zeros((3, 3))), InvalidInputError, r"shape \(n, 2\).*\(3, 3\)"),
    (dict(path=np.zeros(4)), InvalidInputError, r"shape \(n, 2\).*\(4,\)"),
    (dict(path=np.zeros((0, 2))), InvalidInputError, r"n >= 1.*\(0, 2\)"),
    (dict(path=[[1.0, 1.0], [np.nan, 2.0], [3.0, 3.0]]), InvalidInputError, r"finite: state 1 is \[nan, 2.0\]"),
    (dict(path=[[1.0, 1.0], [np.inf, 2.0]]), InvalidInputError, "finite: state 1"),
    (dict(path=[[1.0, 1.0], [2.0]]), InvalidInputError, "rows differ"),
    (dict(path="path"), InvalidTypeError, "'path'"),
    (dict(path=[["a", "b"], ["c", "d"]]), InvalidTypeError, "numbers"),
    (dict(max_steps=-1), InvalidInputError, "max_steps must be >= 0, got -1"),
    (dict(max_steps=2.5), InvalidTypeError, "max_steps must be an integer, got 2.5"),
    (dict(seed=-3), InvalidInputError, "seed must be >= 0, got -3"),
    (dict(smooth=1), InvalidTypeError, "smooth must be True or False, got 1"),
    (dict(time_limit=-1.0), InvalidInputError, "time_limit must be >= 0.0, got -1.0"),
    (dict(time_limit=math.nan), InvalidInputError, "time_limit must be finite"),
    (dict(space="plane"), InvalidTypeError, "StateSpace, got str"),
    (dict(checker=None), InvalidTypeError, "CollisionChecker, got NoneType"),
    (dict(space=SE2([0, 0], [20, 10])), InvalidInputError, "checks states of dim 2, the space's have dim 3"),
])
def test_bad_input_is_named(kwargs, error, match):
    args = dict(path=zigzag(), space=RealVector(EMPTY.low, EMPTY.high), checker=make_checker(EMPTY))
    args.update(kwargs)
    path, space, checker = args.pop("path"), args.pop("space"), args.pop("checker")
    with pytest.raises(error, match=match):
        simplify_path(path, space, checker, **args)
