"""The roundabout generator and the replanning simulator."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import derrt
from derrt.agents import advance_along
from derrt.collision import swept_contact
from derrt.envs import roundabout


def test_a_crossing_between_time_steps_is_a_contact_though_the_end_points_are_clear():
    p0, p1 = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    q0, q1 = np.array([[5.0, 5.0]]), np.array([[5.0, -5.0]])       # they meet at (5, 0) halfway
    assert np.linalg.norm(p0 - q0) > 2.5 and np.linalg.norm(p1 - q1) > 2.5
    assert swept_contact(p0, p1, q0, q1, 2.5).tolist() == [True]
    assert swept_contact(p0, p1, q0 + [20.0, 0.0], q1 + [20.0, 0.0], 2.5).tolist() == [False]


coord = st.floats(-20, 20)


@given(st.lists(coord, min_size=8, max_size=8), st.floats(0.1, 5.0))
def test_swept_contact_matches_dense_sampling_of_the_motion(v, r):
    p0, p1, q0, q1 = np.array(v).reshape(4, 2)
    s = np.linspace(0.0, 1.0, 20001)[:, None]
    gap = np.linalg.norm((p0 + s * (p1 - p0)) - (q0 + s * (q1 - q0)), axis=1).min()
    hit = bool(swept_contact(p0, p1, q0[None], q1[None], r)[0])
    if gap < r - 1e-3:
        assert hit
    if hit:
        assert gap < r + 1e-3


def test_advance_along_walks_the_polyline():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]])
    np.testing.assert_allclose(advance_along(path, 2.0), [2.0, 0.0])
    np.testing.assert_allclose(advance_along(path, 5.0), [3.0, 2.0])
    np.testing.assert_allclose(advance_along(path, 50.0), [3.0, 4.0])


@pytest.mark.parametrize("n", [2, 8])
def test_agents_circle_counter_clockwise_around_the_obstacle_inside_the_map(n):
    for seed in range(10):
        sc = roundabout(n, "test", seed)
        rel = sc.tracks - sc.centre                                  # (T + 1, n, 2)
        step = np.diff(sc.tracks, axis=0)
        cross = rel[:-1, :, 0] * step[:, :, 1] - rel[:-1, :, 1] * step[:, :, 0]
        assert (cross > 0).all()                                     # counter-clockwise, always
        dist = np.linalg.norm(rel, axis=2)
        assert (dist > sc.obstacle_radius + sc.agent_radius).all()
        assert ((sc.tracks > 0) & (sc.tracks < 100)).all()
        speeds = np.linalg.norm(step, axis=2)
        assert speeds.std(axis=0).max() > 0                          # speeds drift over time
        p = sc.problem
        np.testing.assert_allclose((p.start + p.goal) / 2, sc.centre)   # a position swap
        assert np.linalg.norm(sc.tracks[0] - p.start, axis=1).min() >= 8.0


def test_roundabout_splits_and_errors():
    a = {tuple(roundabout(4, "train", s).problem.start) for s in range(50)}
    b = {tuple(roundabout(4, "test", s).problem.start) for s in range(50)}
    assert len(a) == 50 and not a & b
    with pytest.raises(derrt.InvalidInputError, match="n_agents must be >= 0"):
        roundabout(-1)
    with pytest.raises(derrt.InvalidInputError, match="unknown split"):
        roundabout(2, "holdout")


def test_episodes_are_reproducible_per_seed():
    sc = roundabout(4, "test", 1)
    a, b = derrt.simulate(sc, seed=3), derrt.simulate(sc, seed=3)
    assert a.outcome == b.outcome and np.array_equal(a.path, b.path)
    assert a.length == pytest.approx(np.linalg.norm(np.diff(a.path, axis=0), axis=1).sum())


def test_an_agent_sweeping_through_the_robot_between_steps_is_a_collision():
    sc = roundabout(1, "test", 0)
    start = sc.problem.start
    track = np.repeat(sc.tracks[:1], len(sc.tracks), axis=0).copy()
    track[0, 0] = start + [0.0, 4.0]              # 4 away at t = 0 and at t = 1 ...
    track[1:, 0] = start - [0.0, 4.0]             # ... but it passes straight through the robot
    slow = dataclasses.replace(sc, tracks=track, robot_speed=0.01)
    ep = derrt.simulate(slow, seed=0)
    assert ep.outcome == "collision" and ep.collided_with == "agent 0" and ep.steps == 1


@pytest.mark.parametrize("seed, outcome, hit", [(0, "success", None), (1, "success", None),
                                              (2, "collision", "agent 2"), (3, "collision", "agent 4")])
def test_episode_paths_avoid_obstacle_and_agents_at_every_instant(seed, outcome, hit):
    sc = roundabout(6, "test", seed)
    ep = derrt.simulate(sc, seed=seed)
    assert (ep.outcome, ep.collided_with) == (outcome, hit)
    p = sc.problem
    s = np.linspace(0.0, 1.0, 41)[:, None, None]
    legal = len(ep.path) - 1 if ep.outcome != "collision" else len(ep.path) - 2   # the last move hit
    for t in range(legal):
        robot = ep.path[t] + s[:, 0] * (ep.path[t + 1] - ep.path[t])                 # (41, 2)
        agents = sc.tracks[t] + s * (sc.tracks[t + 1] - sc.tracks[t])                # (41, n, 2)
        assert (np.linalg.norm(agents - robot[:, None], axis=2) >= p.robot_radius + sc.agent_radius).all()
        assert (np.linalg.norm(robot - sc.centre, axis=1) >= sc.obstacle_radius + p.robot_radius - 0.05).all()
        assert np.linalg.norm(ep.path[t + 1] - ep.path[t]) <= sc.robot_speed + 1e-9
    assert p.in_goal(ep.path[-1][None])[0] == (outcome == "success")


def test_simulate_rejects_bad_input():
    with pytest.raises(derrt.InvalidTypeError, match="scenario must be"):
        derrt.simulate(derrt.envs.narrow_passage("test", 0))
    with pytest.raises(derrt.InvalidInputError, match="samples_per_step must be >= 1"):
        derrt.simulate(roundabout(2), samples_per_step=0)


def test_simulate_can_bound_each_replanning_by_time():
    sc = roundabout(2, "test", 1, time_limit=3)
    ep = derrt.simulate(sc, samples_per_step=1_000_000, seed=0, time_limit_per_step=0.002)
    # each replanning stopped by the clock, long before its sample budget
    assert 0 < ep.samples < ep.steps * 100_000
    assert 0 < ep.loop_time_s <= ep.planning_time_s and ep.loop_time_s < ep.steps * 0.05
    with pytest.raises(derrt.InvalidInputError, match="time_limit_per_step must be > 0"):
        derrt.simulate(sc, time_limit_per_step=0.0)


@pytest.mark.slow   # whole episodes with the GRU: ~3 s
def test_every_outcome_reports_its_planning_loop_time():
    from derrt.models import pretrained

    outcomes = {}
    # of test instances 0-5 (collision, success, success, collision, collision, success) the
    # shortest episodes that give both outcomes
    for i in (1, 3, 4):
        ep = derrt.simulate(roundabout(6, "test", i), pretrained("roundabout_gru"), seed=i)
        outcomes.setdefault(ep.outcome, []).append(ep)
    assert {"success", "collision"} <= set(outcomes)
    for eps in outcomes.values():
        for ep in eps:
            assert 0 < ep.loop_time_s <= ep.planning_time_s and 0 < ep.samples <= 100 * ep.steps
