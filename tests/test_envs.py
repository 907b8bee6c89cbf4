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
