"""Planning a body that turns: RRT* in SE(2) grows the tree a plain reference grows, its paths
pass an independent dense sweep, and a disc footprint is still the point planner exactly."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import box

import derrt
from derrt.exceptions import InvalidInputError
from derrt.spaces import SE2

from .helpers import assert_tree_consistent, random_problem, sweep_clear
from .reference_rrtstar import reference_se2_rrtstar

ROBOT = derrt.Footprint([[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]])


def door_world(door: float = 0.7) -> derrt.World:
    """Two rooms of 3 x 4 m with a 0.2 m wall between them and a door of ``door`` m."""
    lo, hi = 2.0 - door / 2, 2.0 + door / 2
    return derrt.World([(0.0, 6.0), (0.0, 4.0)], [box(2.9, 0.0, 3.1, lo), box(2.9, hi, 3.1, 4.0)])


def door_problem(door: float = 0.7, **kw) -> derrt.Problem:
    return derrt.Problem(door_world(door), start=(1.0, 1.0, math.pi / 2), goal=(5.0, 3.0, 0.0),
                         goal_radius=0.2, footprint=ROBOT, **kw)


def se2_costs(path: np.ndarray) -> float:
    return float(SE2([0, 0], [1, 1]).distances(path[:-1], path[1:]).sum())


def test_a_body_turns_through_a_door_it_cannot_pass_sideways():
    problem = door_problem()
    result = derrt.plan(problem, max_samples=2500, seed=2, step_size=1.0)
    assert result.solved and result.path.shape[1] == 3
    path = result.path
    np.testing.assert_array_equal(path[0], problem.start)
    assert problem.in_goal(path[-1]) and abs(path[-1, 2] - problem.goal[2]) <= problem.heading_tolerance
    assert np.all((path[:, 2] >= -math.pi) & (path[:, 2] < math.pi))
    assert result.cost == pytest.approx(se2_costs(path), rel=1e-12)
    assert sweep_clear(problem, path)
    # it crossed the wall (through the door: the sweep above is clear)
    crossing = np.flatnonzero((path[:-1, 0] < 3.0) & (path[1:, 0] >= 3.0))
    assert crossing.size
    # and the tree is one: costs are root-path lengths in SE(2)'s metric
    tree = result.tree
    child = np.arange(1, len(tree))
    edge = SE2([0, 0], [1, 1]).distances(tree.nodes[tree.parents[child]], tree.nodes[child])
    np.testing.assert_allclose(tree.costs[child], tree.costs[tree.parents[child]] + edge, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_tree_is_the_plain_reference_ones(seed):
    problem = door_problem(1.0)
    result = derrt.plan(problem, max_samples=300, seed=seed, step_size=1.2)
    nodes, parents, costs = reference_se2_rrtstar(problem, 300, 1.2, seed)
    assert len(result.tree) == len(nodes) > 50
    np.testing.assert_allclose(result.tree.nodes, nodes, atol=1e-9)
    np.testing.assert_array_equal(result.tree.parents, parents)
    np.testing.assert_allclose(result.tree.costs, costs, atol=1e-9)


@given(seed=st.integers(0, 1000))
def test_a_disc_footprint_is_the_robot_radius_tree_for_tree(seed):
    problem = random_problem(seed, robot_radius=0.5)
    disc = derrt.Problem(problem.world, problem.start, problem.goal, goal_radius=problem.goal_radius,
                         footprint=derrt.Footprint.disc(0.5))
    a = derrt.plan(problem, max_samples=200, seed=seed)
    b = derrt.plan(disc, max_samples=200, seed=seed)
    assert disc.dim == 2 and not disc.turns and disc.robot_radius == 0.5
    for x, y in ((a.tree.nodes, b.tree.nodes), (a.tree.parents, b.tree.parents), (a.tree.costs, b.tree.costs)):
        np.testing.assert_array_equal(x, y)
    assert_tree_consistent(disc, b.tree)


def test_a_body_that_does_not_fit_is_a_status_naming_the_end():
    world = derrt.World([(0.0, 6.0), (0.0, 4.0)], [box(0.0, 0.0, 6.0, 0.9)])
    start_hits = derrt.Problem(world, (1.0, 1.0, math.pi / 2), (5.0, 3.0, 0.0), footprint=ROBOT)
    assert derrt.plan(start_hits, max_samples=10, seed=0).status is derrt.Status.INVALID_START
    goal_hits = derrt.Problem(world, (5.0, 3.0, 0.0), (1.0, 1.0, math.pi / 2), goal_radius=0.05,
                              heading_tolerance=0.01, footprint=ROBOT)
    assert derrt.plan(goal_hits, max_samples=10, seed=0).status is derrt.Status.INVALID_GOAL
    # turned, the same body fits where the goal is: some pose of the goal region is free
    turned = derrt.Problem(world, (5.0, 3.0, 0.0), (1.0, 1.25, 0.0), goal_radius=0.05, footprint=ROBOT)
    assert derrt.plan(turned, max_samples=10, seed=0).status is not derrt.Status.INVALID_GOAL


def test_the_goal_region_is_a_position_disc_and_a_heading_interval():
    problem = door_problem(heading_tolerance=0.1)
    g = problem.goal
    inside = [g + [0.19, 0.0, 0.0], g + [0.0, 0.0, 0.099], g + [0.1, 0.1, -0.099], g + [0, 0, 2 * math.pi]]
    outside = [g + [0.21, 0.0, 0.0], g + [0.0, 0.0, 0.101], g + [0.0, 0.0, math.pi]]
    assert problem.in_goal(np.array(inside)).all() and not problem.in_goal(np.array(outside)).any()
    for x in inside:
        assert problem.goal_gap_sq(x) <= problem.goal_radius_sq
    for x in outside:
        assert problem.goal_gap_sq(x) > problem.goal_radius_sq


def test_headings_are_wrapped_and_the_problem_round_trips():
    problem = derrt.Problem(door_world(), (1.0, 1.0, 3 * math.pi), (5.0, 3.0, -math.pi), footprint=ROBOT)
    assert problem.start[2] == pytest.approx(-math.pi) and problem.goal[2] == pytest.approx(-math.pi)
    again = derrt.Problem.from_dict(problem.to_dict())
    np.testing.assert_array_equal(again.start, problem.start)
    assert again.footprint == problem.footprint and again.heading_tolerance == problem.heading_tolerance
    assert "footprint=" in repr(problem)


@pytest.mark.parametrize("kwargs, match", [
    ({"start": (1.0, 1.0)}, "pose \\(x, y, heading\\)"),
    ({"goal": (5.0, 3.0, 0.0, 1.0)}, "pose \\(x, y, heading\\)"),
    ({"robot_radius": 0.3}, "not both"),
    ({"heading_tolerance": -0.1}, "heading_tolerance"),
    ({"start": (7.0, 1.0, 0.0)}, "outside the world bounds"),
])
def test_bad_poses_and_bodies_are_named(kwargs, match):
    args = {"start": (1.0, 1.0, 0.0), "goal": (5.0, 3.0, 0.0), "footprint": ROBOT, **kwargs}
    with pytest.raises(InvalidInputError, match=match):
        derrt.Problem(door_world(), **args)


def test_a_heading_needs_a_body_that_turns():
    with pytest.raises(InvalidInputError, match="no heading"):
        derrt.Problem(door_world(), (1.0, 1.0), (5.0, 3.0), heading_tolerance=0.2)
    with pytest.raises(InvalidInputError, match="shape \\(2,\\)"):
        derrt.Problem(door_world(), (1.0, 1.0, 0.0), (5.0, 3.0, 0.0), footprint=derrt.Footprint.disc(0.2))


def test_what_does_not_plan_in_se2_says_so():
    problem = door_problem()
    with pytest.raises(InvalidInputError, match="SE\\(2\\)"):
        derrt.plan(problem, informed=True, max_samples=10)
    with pytest.raises(InvalidInputError, match="GEOS"):
        derrt.plan(problem, collision="grid", max_samples=10)
    with pytest.raises(InvalidInputError, match="SE\\(2\\): plan it without a model, with steer=derrt.CueSteer"):
        derrt.plan(problem, model=derrt.models.pretrained("bug_trap_gru"), max_samples=10)


def test_the_cue_without_pull_is_rrtstar_and_batched_is_one_by_one():
    problem = door_problem(0.5)
    plain = derrt.plan(problem, max_samples=400, seed=3, step_size=1.0)
    still = derrt.plan(problem, max_samples=400, seed=3, step_size=1.0, steer=derrt.CueSteer(pull=0.0))
    np.testing.assert_array_equal(plain.tree.nodes, still.tree.nodes)

    class OneByOne(derrt.CueSteer):
        batches = False

    batched = derrt.plan(problem, max_samples=400, seed=4, step_size=1.0, steer=derrt.CueSteer())
    single = derrt.plan(problem, max_samples=400, seed=4, step_size=1.0, steer=OneByOne())
    np.testing.assert_array_equal(batched.tree.nodes, single.tree.nodes)
    np.testing.assert_array_equal(batched.tree.parents, single.tree.parents)
    assert sweep_clear(problem, batched.path)


def test_a_pulled_step_turns_the_body_along_the_way_the_shorter_way():
    from derrt.steering import TURN_FIRST, _facing

    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 3.0], [0.0, 0.0, math.pi / 2 - TURN_FIRST / 2],
                      [0.0, 0.0, 0.0]])
    to = np.array([[1.0, 1.0], [1.0, 1.0], [0.0, 1.0], [1.0, 1.0]])
    ahead = np.array([[np.nan, np.nan], [np.nan, np.nan], [np.nan, np.nan], [1.0, 0.0]])
    got = _facing(poses, to, ahead)
    # forwards or backwards along the way, whichever turns less; the way on from there where known
    np.testing.assert_allclose(got[:, 2], [math.pi / 4, math.pi / 4 - math.pi, math.pi / 2, 0.0], atol=1e-12)
    # turned more than TURN_FIRST from it: turn in place first; nearly lined up: go
    np.testing.assert_array_equal(got[:, :2], [[0.0, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 1.0]])


def test_the_field_of_a_body_keeps_its_inner_radius_clear():
    from derrt.distance_field import distance_field

    assert ROBOT.inner_radius == pytest.approx(0.2)
    wide, narrow = door_problem(0.5), door_problem(0.38)   # the disc of 0.2 + margin fits through 0.5, not 0.38
    assert distance_field(wide, 1.0).reaches(wide.start[:2])
    assert not distance_field(narrow, 1.0).reaches(narrow.start[:2])


def test_a_default_step_counts_turning():
    problem = door_problem()
    space = problem.space
    assert space.extent == pytest.approx(math.hypot(6.0, 4.0) + 0.5 * math.pi)
    result = derrt.plan(problem, max_samples=64, seed=0)
    tree = result.tree
    edges = space.distances(tree.nodes[tree.parents[1:]], tree.nodes[1:])
    assert edges.max() <= 0.2 * space.extent * (1 + 1e-9)


def test_the_usage_pages_body_example_plans_through_its_door():
    import re
    from pathlib import Path

    page = (Path(__file__).parent.parent / "docs" / "usage.md").read_text()
    block = re.search(r"<!-- example: a body through a door -->\n```python\n(.*?)```", page, re.S)
    namespace: dict = {}
    exec(compile(block.group(1), "docs/usage.md", "exec"), namespace)
    result, smooth, problem = namespace["result"], namespace["smooth"], namespace["problem"]
    assert result.solved and result.path.shape[1] == 3
    assert smooth.cost <= result.cost and sweep_clear(problem, smooth.path)


def test_a_pickled_result_simplifies_with_the_checker_it_was_planned_with():
    import pickle

    from derrt.collision import make_checker

    world = derrt.World([(0.0, 10.0), (0.0, 10.0)], [box(4.0, 3.0, 6.0, 7.0)])
    problem = derrt.Problem(world, (1.0, 5.0), (9.0, 5.0), goal_radius=0.5)   # a point; planned as a disc
    fat = make_checker(world, 0.45)
    result = pickle.loads(pickle.dumps(derrt.plan(problem, checker=fat, max_samples=1500, seed=0)))
    assert result.solved
    path = result.simplified().path
    assert make_checker(world, 0.45).motions_valid(path[:-1], path[1:]).all()


@pytest.mark.parametrize("footprint", ["[[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]]",
                                       [[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]]])
def test_a_problem_file_reads_a_footprint_as_nav2_writes_it_with_its_margin(footprint):
    data = door_problem().to_dict()
    data.update(footprint=footprint, footprint_margin=0.03)
    again = derrt.Problem.from_dict(data)
    assert again.footprint.margin == 0.03 and again.footprint == derrt.Footprint(ROBOT.points, margin=0.03)
    data.update(footprint=0.3, start=[1.0, 1.0], goal=[5.0, 3.0])
    del data["heading_tolerance"]
    assert derrt.Problem.from_dict(data).robot_radius == 0.3
