import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import box

import derrt
from derrt.collision import make_checker
from derrt.observers import Landmarks
from derrt.traces import TraceSet, collect_episode_traces, collect_traces, resample_path

from .helpers import segments_clear_exact


@given(seed=st.integers(0, 1000), step=st.floats(0.3, 8.0))
def test_resampled_paths_keep_step_length_and_validity(seed, step):
    world = derrt.World([(0, 20), (0, 20)], [box(8, 0, 10, 12)])
    problem = derrt.Problem(world, (2, 2), (18, 2), goal_radius=1.0)
    checker = make_checker(world, 0.0)
    rng = np.random.default_rng(seed)
    # a valid path around the wall's top corner, with random extra vertices on its legs
    legs = [np.array([2.0, 2.0]), np.array([7.9, 12.1]), np.array([10.1, 12.1]), np.array([18.0, 2.0])]
    path = [legs[0]]
    for a, b in zip(legs[:-1], legs[1:]):
        for t in np.sort(rng.uniform(0, 1, rng.integers(0, 3))):
            path.append(a + t * (b - a))
        path.append(b)
    path = np.asarray(path)
    out = resample_path(path, step, checker.motion_valid)
    np.testing.assert_allclose(out[0], path[0])
    np.testing.assert_allclose(out[-1], path[-1])
    steps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert np.all(steps <= step + 1e-9) and np.all(steps > 0)
    assert segments_clear_exact(problem, out[:-1], out[1:]).all()
    line = shapely.LineString(path)
    assert np.all(shapely.distance(shapely.points(out), line) < 1e-9)   # on the original path


def test_collect_save_load_round_trip(tmp_path):
    traces = collect_traces("narrow_passage", 3, max_samples=2500, n_jobs=1, progress=False)
    assert len(traces) == 3 and traces.step_size == 6.0
    for i, path in enumerate(traces.paths):
        p = traces.problem(i)
        np.testing.assert_allclose(path[0], p.start)
        assert np.linalg.norm(path[-1] - p.goal) <= p.goal_radius + 1e-9
        assert segments_clear_exact(p, path[:-1], path[1:]).all()
        feats = Landmarks().observe(p, path[:-1], path[1:], traces.step_size)
        assert feats.shape == (len(path) - 1, 6) and feats[:, 3].max() == 1.0   # it went through
        assert np.all(np.hypot(feats[:, 0], feats[:, 1]) <= 1 + 1e-9)           # steps within range
    traces.save(tmp_path / "t.npz")
    again = TraceSet.load(tmp_path / "t.npz")
    assert again.seeds == traces.seeds and again.env == "narrow_passage"
    for a, b in zip(again.paths, traces.paths):
        np.testing.assert_array_equal(a, b)
    x, lengths = again.concatenated()
    assert x.shape == (lengths.sum(), 2)


def test_bad_trace_files_and_arguments(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(derrt.InvalidInputError, match="not a derrt trace file"):
        TraceSet.load(bad)
    np.savez(tmp_path / "foreign.npz", something=np.zeros(3))
    with pytest.raises(derrt.InvalidInputError, match="not a derrt trace file"):
        TraceSet.load(tmp_path / "foreign.npz")
    with pytest.raises(derrt.InvalidInputError, match="unknown environment 'moon'"):
        collect_traces("moon", 1)
    with pytest.raises(derrt.InvalidInputError, match="n_traces must be >= 1"):
        collect_traces("narrow_passage", 0)


def test_landmarks_observer_needs_corners():
    world = derrt.World([(0, 10), (0, 10)])
    with pytest.raises(derrt.InvalidInputError, match="four corners"):
        Landmarks().observe(derrt.Problem(world, (1, 1), (9, 9)), np.zeros(2), np.zeros((1, 2)), 1.0)


def test_landmark_observations_do_not_depend_on_the_passage_pose():
    """Rotating, moving and mirroring a passage and its steps changes no observation
    (positions scale with the map's diagonal)."""
    from shapely.affinity import affine_transform

    sc = derrt.envs.narrow_passage("train", 4)
    p = sc.problem
    rng = np.random.default_rng(0)
    x_from = rng.uniform(p.world.low, p.world.high, (50, 2))
    pts = x_from + rng.normal(0, 2, (50, 2))
    ref = Landmarks().observe(p, x_from, pts, 6.0)
    for angle, mirror in [(np.pi / 2, 1), (2.0, 1), (0.7, -1)]:
        c, s = np.cos(angle), np.sin(angle)
        m = np.array([[c, -s], [s, c]]) @ np.diag([1, mirror])
        t = np.array([100.0, 50.0])

        def move(q, m=m, t=t):
            return q @ m.T + t
        corners = move(p.landmarks)
        if mirror < 0:                                   # mirrored: lower and upper swap
            corners = corners[[1, 0, 3, 2]]
        geoms = [affine_transform(g, [*m.ravel(), *t]) for g in p.world.obstacles]
        allc = np.concatenate([move(np.array(g.exterior.coords)) for g in p.world.obstacles])
        lo, hi = allc.min(0) - 40, allc.max(0) + 40
        world = derrt.World([(lo[0], hi[0]), (lo[1], hi[1])], geoms)
        q = derrt.Problem(world, move(p.start), move(p.goal), goal_radius=1.5, landmarks=corners)
        got = Landmarks().observe(q, move(x_from), move(pts), 6.0)
        scale = p.world.diagonal / world.diagonal        # positions are over the map's diagonal
        np.testing.assert_allclose(got[:, [0, 1, 3]], ref[:, [0, 1, 3]], atol=1e-9)
        np.testing.assert_allclose(got[:, [2, 4, 5]], ref[:, [2, 4, 5]] * scale, atol=1e-9)


def test_meta_survives_a_round_trip_and_old_files_without_it_still_load(tmp_path):
    meta = {"samples": np.int64(2500), "attempts": 7, "note": "x"}
    traces = TraceSet("narrow_passage", "train", [np.zeros((3, 2)), np.ones((2, 2))], [4, 9], 6.0, meta,
                      columns={"t0": [0, 5]})
    traces.save(tmp_path / "t.npz")
    back = TraceSet.load(tmp_path / "t.npz")
    assert back.meta == {"samples": 2500, "attempts": 7, "note": "x"} and back.columns == {"t0": [0, 5]}
    x, lengths = traces.concatenated()
    np.savez_compressed(tmp_path / "old.npz", format=1, env="narrow_passage", split="train", points=x,
                        lengths=lengths, seeds=np.array([4, 9]), step_size=6.0)   # as saved before meta
    old = TraceSet.load(tmp_path / "old.npz")
    assert old.meta == {} and old.source == {} and old.seeds == [4, 9]
    with pytest.raises(derrt.InvalidTypeError, match="meta values must be JSON data, got object"):
        TraceSet("narrow_passage", "train", [np.zeros((1, 2))], [0], 6.0, {"bad": object()}).save(tmp_path / "b")
    with pytest.raises(derrt.InvalidTypeError, match="source must be JSON data"):
        TraceSet("maps", "train", [np.zeros((1, 2))], [0], 6.0, source={(1, 2): 3}).save(tmp_path / "b")
    assert not list(tmp_path.glob("b*"))


def test_an_empty_trace_set_or_a_trace_it_does_not_hold_is_an_input_error(tmp_path):
    with pytest.raises(derrt.InvalidInputError, match="holds no paths"):
        TraceSet("narrow_passage", "train", [], [], 6.0).save(tmp_path / "t.npz")
    traces = TraceSet("narrow_passage", "train", [np.zeros((1, 2))] * 3, [0, 1, 2], 6.0)
    with pytest.raises(derrt.InvalidInputError, match="there is no trace 99: this TraceSet holds 3 traces"):
        traces.problem(99)
    with pytest.raises(derrt.InvalidTypeError, match="i must be an integer"):
        traces.problem("0")
    assert traces.problem(-1).start.tolist() == traces.problem(2).start.tolist()
    with pytest.raises(derrt.InvalidTypeError, match="must be a str or os.PathLike, got int"):
        TraceSet.load(3)


@pytest.mark.parametrize("collect", [lambda **kw: collect_traces("narrow_passage", 1, **kw),
                                     lambda **kw: collect_episode_traces(1, **kw)])
@pytest.mark.parametrize("argument, value, error, says", [
    ("n_jobs", 0, derrt.InvalidInputError, "n_jobs must be >= 1, or negative to count back from all cores"),
    ("n_jobs", "x", derrt.InvalidTypeError, "n_jobs must be an integer, got 'x'"),
    ("n_jobs", 1.0, derrt.InvalidTypeError, "n_jobs must be an integer"),
    ("progress", 1, derrt.InvalidTypeError, "progress must be True or False, got 1"),
    ("progress", "no", derrt.InvalidTypeError, "progress must be True or False"),
])
def test_collecting_checks_n_jobs_and_progress(collect, argument, value, error, says):
    with pytest.raises(error, match=says):
        collect(**{argument: value})


def test_the_progress_bar_moves_as_traces_arrive(monkeypatch):
    """Each trace counts on the bar when it arrives, not when its whole batch is done."""
    import tqdm.auto

    from derrt import traces as module

    events = []

    def one_trace(env, split, seed, samples):
        events.append(("trace", seed))
        return None if seed == 1 else np.zeros((2, 2))          # instance 1 goes unsolved

    class Bar:
        def __init__(self, total, **kwargs):
            self.total = total

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            events.append(("closed",))

        def update(self, n):
            events.append(("update", n))

    monkeypatch.setattr(module, "_one_trace", one_trace)
    monkeypatch.setattr(tqdm.auto, "tqdm", Bar)
    traces = collect_traces("narrow_passage", 3, max_samples=10, n_jobs=1)
    assert traces.seeds == [0, 2, 3]
    assert events == [("trace", 0), ("update", 1), ("trace", 1), ("trace", 2), ("update", 1),
                      ("trace", 3), ("update", 1), ("closed",)]


def test_trace_kinds_rebuild_their_problems_by_asking_the_registry(monkeypatch):
    from derrt import traces as module

    problem = derrt.Problem(derrt.World([(0, 10), (0, 10)]), (1, 1), (9, 9))
    monkeypatch.setitem(module.KINDS, "custom", module.TraceKind(lambda t, i: problem, "custom traces: by hand"))
    assert TraceSet("custom", "train", [np.zeros((1, 2))], [0], 1.0).problem(0) is problem
    monkeypatch.setitem(derrt.envs.ENVS, "custom", lambda split, seed: None)
    with pytest.raises(derrt.InvalidInputError, match="custom traces: by hand"):
        collect_traces("custom", 1)
    with pytest.raises(derrt.InvalidInputError, match="collect_episode_traces"):
        collect_traces("roundabout", 1)


@given(seed=st.integers(0, 1000))
def test_a_shortcut_path_is_valid_no_longer_and_keeps_its_ends(seed):
    from derrt.traces import shortcut_path

    world = derrt.World([(0, 20), (0, 20)], [box(8, 0, 10, 12)])
    checker = make_checker(world, 0.0)
    rng = np.random.default_rng(seed)
    # a wandering valid path over the wall: random points on either side, then over its top
    left = np.column_stack([rng.uniform(1, 7.5, 6), rng.uniform(1, 19, 6)])
    right = np.column_stack([rng.uniform(10.5, 19, 6), rng.uniform(1, 19, 6)])
    path = np.vstack([[2.0, 2.0], left, [[7.9, 13.0], [10.1, 13.0]], right, [18.0, 2.0]])
    assert checker.motions_valid(path[:-1], path[1:]).all()
    short = shortcut_path(path, checker.motions_valid)
    assert np.array_equal(short[0], path[0]) and np.array_equal(short[-1], path[-1])
    assert checker.motions_valid(short[:-1], short[1:]).all()
    length = lambda p: float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())   # noqa: E731
    assert length(short) <= length(path) + 1e-9
    assert len(short) <= 4                 # at most: start, over the corners, goal


def test_shortcut_traces_shorten_every_path_and_drop_the_straight_queries():
    from derrt.envs import narrow_passage
    from derrt.traces import shortcut_traces

    traces = collect_traces("narrow_passage", 4, max_samples=1500, n_jobs=1, progress=False)
    p0 = narrow_passage("train", traces.seeds[0]).problem
    # a fifth "trace" whose first point sees its last: no wall between them to learn about
    straight = np.array([p0.start, p0.start + [0.5, 0.0], p0.start + [1.0, 0.0]])
    both = TraceSet(traces.env, traces.split, traces.paths + [straight], traces.seeds + [traces.seeds[0]],
                    traces.step_size, dict(traces.meta))
    out = shortcut_traces(both)
    assert out.seeds == traces.seeds and out.meta["kept"] == 4 and out.meta["of"] == 5
    assert out.meta["teacher"] == "shortcut"
    for i, (before, after) in enumerate(zip(traces.paths, out.paths)):
        p = traces.problem(i)
        c = make_checker(p.world, p.robot_radius)
        assert c.motions_valid(after[:-1], after[1:]).all()
        assert np.array_equal(after[0], before[0]) and np.array_equal(after[-1], before[-1])
        steps = np.linalg.norm(np.diff(after, axis=0), axis=1)
        assert steps.sum() <= np.linalg.norm(np.diff(before, axis=0), axis=1).sum() + 1e-9
        assert (steps <= traces.step_size + 1e-9).all()
    assert len(shortcut_traces(both, drop_straight=False)) == 5
    with pytest.raises(derrt.InvalidInputError, match="straight line"):
        shortcut_traces(TraceSet(traces.env, traces.split, [straight], [traces.seeds[0]], traces.step_size))


def test_perturbed_copies_stay_valid_keep_their_ends_and_share_their_demonstrations_group():
    from derrt.models import GRUSteering
    from derrt.observers import LocalPatch
    from derrt.traces import perturbed_traces

    traces = collect_traces("bug_trap", 3, max_samples=3000, n_jobs=1, progress=False)
    noisy = perturbed_traces(traces, copies=2, sigma=0.5, seed=1)
    assert len(noisy) == 3 * len(traces) and noisy.meta["perturbed"] == {"copies": 2, "sigma": 0.5, "seed": 1}
    assert noisy.paths[:len(traces)] == traces.paths and noisy.seeds[:3] == traces.seeds
    moved = 0
    for i in range(len(traces), len(noisy)):
        original = traces.paths[traces.seeds.index(noisy.seeds[i])]
        path = noisy.paths[i]
        p = noisy.problem(i)
        c = make_checker(p.world, p.robot_radius)
        assert path.shape == original.shape and c.motions_valid(path[:-1], path[1:]).all()
        assert np.array_equal(path[[0, -1]], original[[0, -1]])
        moved += int((path != original).any(axis=1).sum())
    assert moved > 0
    _, groups = GRUSteering(LocalPatch(11)).sequence_groups(noisy)
    assert len(set(groups.tolist())) == len(traces)                     # copies validate with their original
    assert groups.tolist() == [groups[traces.seeds.index(s)] for s in noisy.seeds]
    assert np.array_equal(perturbed_traces(traces, copies=2, sigma=0.5, seed=1).paths[-1], noisy.paths[-1])
