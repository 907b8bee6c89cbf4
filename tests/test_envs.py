import numpy as np
import pytest

import derrt
from derrt.envs import narrow_passage
from derrt.envs.narrow_passage import SPECS


@pytest.mark.parametrize("split", ["train", "test"])
def test_narrow_passage_instances_follow_their_spec(split):
    spec = SPECS[split]
    for seed in range(40):
        sc = narrow_passage(split, seed)
        p, m = sc.problem, sc.metadata
        assert p.world.bounds.tolist() == [[0, spec.width], [0, spec.height]]
        assert spec.channel_width[0] <= m["channel_width"] <= spec.channel_width[1]
        assert spec.channel_length[0] <= m["channel_length"] <= spec.channel_length[1]
        assert sc.step_size == 6.0 and p.goal_radius == 1.5
        el, eu, xl, xu = p.landmarks   # entrance lower/upper, exit lower/upper
        assert el[0] == eu[0] < xl[0] == xu[0] and el[1] == xl[1] < eu[1] == xu[1]
        assert eu[1] - el[1] == pytest.approx(m["channel_width"])
        assert (el[0] + xl[0]) / 2 == pytest.approx(spec.width / 2)           # centred horizontally
        assert p.start[0] <= el[0] - 1.0 and p.goal[0] >= xl[0] + 1.0        # 1 m clear of the wall
        checker = derrt.collision.make_checker(p.world, 0.0)
        assert checker.states_valid(np.array([p.start, p.goal])).all()
        mid = (el + xu) / 2                                                   # the channel is open
        assert checker.motion_valid((el + eu) / 2, (xl + xu) / 2) and checker.state_valid(mid)


def test_splits_are_disjoint_and_seeded():
    a, b = narrow_passage("train", 5), narrow_passage("train", 5)
    np.testing.assert_array_equal(a.problem.landmarks, b.problem.landmarks)
    train = {tuple(narrow_passage("train", s).problem.start) for s in range(200)}
    test = {tuple(narrow_passage("test", s).problem.start) for s in range(200)}
    assert not train & test and len(train) == 200
    assert narrow_passage("test", 3).problem.world.bounds[0, 1] == 60


def test_bad_split_or_seed():
    with pytest.raises(derrt.InvalidInputError, match="unknown split .holdout."):
        narrow_passage("holdout", 0)
    with pytest.raises(derrt.InvalidInputError, match="seed must be >= 0"):
        narrow_passage("train", -1)


def _to_trap_frame(sc, pts):
    """Undo an instance's rotation and translation (and scale)."""
    m = sc.metadata
    a = np.radians(m["angle_deg"])
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return (np.atleast_2d(pts) - m["shift"]) @ rot / m["scale"]


def test_default_bug_trap_is_design_s_instance():
    from derrt.envs import bug_trap

    sc = bug_trap("default")
    p = sc.problem
    assert p.world.bounds.tolist() == [[-55, 55], [-55, 55]] and sc.step_size == 4.0
    assert p.start.tolist() == [7.02, -12.0] and p.goal.tolist() == [-36.98, -10.0]
    assert p.world.occupancy(1.0).shape == (110, 110)
    checker = derrt.collision.make_checker(p.world, 0.0)
    assert checker.states_valid(np.array([p.start, p.goal])).all()
    # the walls: 3 thick around [-20, 20]^2, the frame 5 thick; the channel mouth is open
    assert not checker.state_valid(np.array([-18.5, 0.0])) and not checker.state_valid(np.array([0.0, 18.5]))
    assert not checker.state_valid(np.array([10.0, 4.5])) and not checker.state_valid(np.array([-52.0, 0.0]))
    assert checker.state_valid(np.array([-16.5, 0.0])) and checker.state_valid(np.array([-21.0, 0.0]))
    assert checker.motion_valid(np.array([0.0, 0.0]), np.array([30.0, 0.0]))
    assert not checker.motion_valid(np.array([7.0, -12.0]), np.array([30.0, -12.0]))   # the pocket is closed


@pytest.mark.parametrize("split", ["train", "test"])
def test_bug_trap_instances_start_in_the_chamber_and_end_outside(split):
    from derrt.envs import bug_trap

    for seed in range(25):
        sc = bug_trap(split, seed)
        p = sc.problem
        s, g = _to_trap_frame(sc, p.start)[0], _to_trap_frame(sc, p.goal)[0]
        assert np.abs(s).max() <= 16.0 and not (s[0] > 2.0 and abs(s[1]) < 3.0)   # chamber, not channel
        assert np.abs(g).max() >= 22.0                                            # outside, 2 clear
        assert np.abs(p.goal).max() <= 48.0
        checker = derrt.collision.make_checker(p.world, 0.0)
        assert checker.states_valid(np.array([p.start, p.goal])).all()
        trap = [o for o in p.world.obstacles if np.abs(np.array(o.bounds)).max() < 50]
        assert max(np.abs(np.array(o.bounds)).max() for o in trap) < 50 - 6      # a way around it
        mouth_in, mouth_out = sc.metadata["shift"] + _rotate(sc, [[0, 0], [30, 0]])
        assert checker.motion_valid(mouth_in, mouth_out)                          # out through the channel


def _rotate(sc, pts):
    a = np.radians(sc.metadata["angle_deg"])
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return np.asarray(pts, float) @ rot.T


def test_bug_trap_splits_scale_and_errors():
    from derrt.envs import bug_trap

    train = {tuple(bug_trap("train", s).problem.start) for s in range(100)}
    test = {tuple(bug_trap("test", s).problem.start) for s in range(100)}
    assert len(train) == 100 and not train & test
    a, b = bug_trap("test", 7), bug_trap("test", 7)          # seeded: built twice, the same instance
    np.testing.assert_array_equal(a.problem.start, b.problem.start)
    np.testing.assert_array_equal(a.problem.goal, b.problem.goal)
    assert a.problem.world.obstacle_union.equals(b.problem.world.obstacle_union) and a.metadata == b.metadata
    assert not np.array_equal(a.problem.goal, bug_trap("test", 8).problem.goal)
    small = bug_trap("test", 7, scale=0.85)
    assert small.metadata["angle_deg"] == a.metadata["angle_deg"]   # the same draw, a smaller trap
    s = _to_trap_frame(small, small.problem.start)[0]
    assert np.abs(s).max() <= 17 and small.metadata["scale"] == 0.85
    with pytest.raises(derrt.InvalidInputError, match="unknown split"):
        bug_trap("holdout", 0)
    with pytest.raises(derrt.InvalidInputError, match="scale must be <= 1.4"):
        bug_trap("test", 0, scale=2.0)
    with pytest.raises(derrt.InvalidInputError, match="the default instance is the nominal trap"):
        bug_trap("default", scale=0.9)


def test_the_roundabout_is_a_registered_environment():
    from derrt.envs import ENVS, roundabout

    sc = ENVS["roundabout"]("test", 5)
    assert sc.n_agents == 4 and np.array_equal(sc.tracks, roundabout(4, "test", 5).tracks)
    with pytest.raises(derrt.InvalidInputError, match="collect_episode_traces"):
        derrt.collect_traces("roundabout", 2)
