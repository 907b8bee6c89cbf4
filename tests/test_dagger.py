"""DAgger for the roundabout: resumed episodes, the teacher's traces from the student's states."""

import numpy as np
import pytest

import derrt
from derrt.agents import ForesightPlanner
from derrt.dagger import _takeover_times, aggregate, dagger, dagger_traces
from derrt.envs import roundabout
from derrt.models.multiagent import AgentsGRUSteering
from derrt.traces import TraceSet, collect_episode_traces


@pytest.fixture(scope="module")
def traces() -> TraceSet:
    return collect_episode_traces(4, agents=(1, 2), every=20, seed=0, n_jobs=1, progress=False)


def _tiny():
    return AgentsGRUSteering(hidden=8, embed=8, epochs=2, seed=0)


@pytest.mark.parametrize("planner", [None, ForesightPlanner(6)])
def test_a_resumed_episode_drives_on_as_the_whole_episode_did(planner):
    sc = roundabout(3, "train", 7)
    whole = derrt.simulate(sc, seed=5, planner=planner)
    t = whole.steps // 2
    rest = derrt.simulate(sc, seed=5, planner=planner, start_time=t, position=whole.path[t])
    assert rest.outcome == whole.outcome and rest.steps == whole.steps - t
    np.testing.assert_array_equal(rest.path, whole.path[t:])


def test_a_resumed_episode_refuses_a_time_past_its_end_or_a_position_in_the_obstacle():
    sc = roundabout(2, "test", 0)
    with pytest.raises(derrt.InvalidInputError, match="start_time"):
        derrt.simulate(sc, start_time=sc.time_limit)
    with pytest.raises(derrt.InvalidInputError, match="position"):
        derrt.simulate(sc, start_time=3, position=sc.centre)
    with pytest.raises(derrt.InvalidInputError, match="position"):
        derrt.simulate(sc, position=[1.0, 2.0, 3.0])


def test_takeover_times_cover_the_episode_and_the_steps_before_a_collision():
    assert _takeover_times(25, False, 10) == [0, 10, 20]
    # collided on step 25: its last state is at time 24, where it made the fatal move; the teacher
    # resumes there and 2 and 5 steps earlier too
    assert _takeover_times(25, True, 10) == [0, 10, 19, 20, 22, 24]
    assert _takeover_times(1, True, 10) == [0]          # hit on the first move: the start


def test_dagger_traces_start_where_the_student_stood_and_solve_their_snapshot(traces):
    student = _tiny().fit(traces)
    new = dagger_traces(student, 3, agents=(2,), seed=50, every=15, n_jobs=1, progress=False)
    assert len(new) > 0 and new.meta["dagger"] and 0 <= new.meta["student_successes"] <= 3
    runs = {}
    for i in range(len(new)):
        s, t0 = new.seeds[i], new.columns["t0"][i]
        if s not in runs:
            runs[s] = derrt.simulate(roundabout(2, "train", s), student, seed=s)
        # the trace starts at the student's own position at that time, not the teacher's
        np.testing.assert_allclose(new.paths[i][0], runs[s].path[t0])
        problem = new.problem(i)
        assert np.array_equal(problem.start, new.paths[i][0]) and len(problem.agents) == 2
        checker = derrt.collision.make_checker(problem.world, problem.robot_radius)
        assert all(checker.motion_valid(a, b) for a, b in zip(new.paths[i][:-1], new.paths[i][1:]))
        assert len(new.paths[i]) >= 3


def test_dagger_aggregates_the_rounds_and_reports_each(traces):
    seen = []
    model, grown = dagger(_tiny, traces, 1, 2, seed=60, on_round=lambda r, m, t: seen.append((r, len(t))),
                          n_jobs=1, progress=False, agents=(1,), every=20)
    assert [r for r, _ in seen] == [0, 1] and seen[0][1] == len(traces) and seen[1][1] == len(grown)
    assert grown.paths[:len(traces)] == traces.paths and grown.meta["rounds"] == 1
    assert isinstance(model, AgentsGRUSteering) and len(grown.columns["t0"]) == len(grown)
    other = TraceSet("roundabout", "val", traces.paths, traces.seeds, traces.step_size,
                     columns=traces.columns)
    with pytest.raises(derrt.InvalidInputError, match="aggregate"):
        aggregate(traces, other)
    with pytest.raises(derrt.InvalidInputError, match="roundabout traces"):
        dagger(_tiny, TraceSet("narrow_passage", "train", traces.paths, traces.seeds, 6.0), 1, 1)
