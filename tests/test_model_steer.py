"""DeRRT*: the model seam, cached states on the tree, HMMSteering, model files."""

import json

import numpy as np
import pytest

import derrt
from derrt.envs import narrow_passage
from derrt.models import HMMSteering, load
from derrt.observers import Landmarks
from derrt.steering import ModelSteer
from derrt.traces import collect_traces

from .helpers import MinimalModel, assert_tree_consistent, segments_clear_exact, state_from_root


@pytest.fixture(scope="module")
def traces():
    return collect_traces("narrow_passage", 6, max_samples=2500, n_jobs=1, progress=False)


@pytest.fixture(scope="module")
def hmm(traces):
    return HMMSteering(seed=0).fit(traces)


def test_hmm_restarts_keep_the_most_likely_fit(traces):
    """n_init EM starts: the first is the single start's fit, and the kept one is the most likely."""
    single = HMMSteering(n_states=4, seed=3).fit(traces)
    starts = [HMMSteering(n_states=4, n_init=n, seed=3).fit(traces) for n in (1, 5)]
    np.testing.assert_array_equal(starts[0].params_.means, single.params_.means)
    assert starts[1].monitor_.history[-1] >= single.monitor_.history[-1]
    x, lengths = single.observations(traces)
    from derrt.models import hmm_math

    rng = np.random.default_rng(3)
    each = [hmm_math.fit_hmm(x, lengths, 4, rng, tol=single.tol)[1].history[-1] for _ in range(5)]
    assert starts[1].monitor_.history[-1] == max(each)


def _depths(tree):
    depth = np.zeros(len(tree), int)
    for i in range(1, len(tree)):   # parents may come after children after rewiring: iterate
        j, d = i, 0
        while j > 0:
            j, d = int(tree.parents[j]), d + 1
        depth[i] = d
    return depth


def test_all_candidates_scored_in_one_call_and_states_track_the_tree():
    problem = narrow_passage("train", 1).problem
    model = MinimalModel()
    steer = ModelSteer(model, k=12, classic_weight=0.0)
    result = derrt.plan(problem, steer=steer, max_samples=800, seed=2, step_size=6.0)
    assert len(model.calls) == result.stats.samples          # one call per expansion (no classic draws)
    assert max(model.calls) == 12 and steer.scored == sum(model.calls)
    states = np.array([steer.state(i)[0] for i in range(len(result.tree))])
    np.testing.assert_array_equal(states, _depths(result.tree))   # the state is the depth
    assert_tree_consistent(problem, result.tree)
    assert steer.recomputed > 0                               # rewiring did move subtrees


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cached_hmm_states_equal_states_recomputed_from_the_root(hmm, seed):
    sc = narrow_passage("test", 900 + seed)
    steer = ModelSteer(hmm, k=10)
    result = derrt.plan(sc.problem, steer=steer, max_samples=600, seed=seed, step_size=6.0)
    tree = result.tree
    for i in range(len(tree)):
        np.testing.assert_allclose(steer.state(i), state_from_root(hmm, sc.problem, tree, i, 6.0), atol=1e-9)
    assert_tree_consistent(sc.problem, tree)
    path = result.path   # solved or not, the returned path is collision-free
    assert len(path) == 1 or segments_clear_exact(sc.problem, path[:-1], path[1:]).all()


def test_hmm_score_is_the_forward_increment(hmm, traces):
    problem = traces.problem(0)
    path = traces.paths[0]
    obs = hmm.observer.observe(problem, path[:-1], path[1:], traces.step_size)
    from derrt.models.hmm_math import forward

    p = hmm.params_
    full, _ = forward(p.log_pi, p.log_a, p.log_b(obs))
    s, total = hmm.initial_state(problem), 0.0
    for t in range(len(path) - 1):
        log_p, nxt = hmm.score(s, path[t], path[t + 1][None], None, obs[t][None])
        total += log_p[0]
        s = nxt[0]
    assert total == pytest.approx(full, rel=1e-9)


def test_model_planning_is_deterministic_and_argmax_is_an_option(hmm):
    sc = narrow_passage("test", 3)
    a, b = (derrt.plan(sc.problem, model=hmm, max_samples=300, seed=5, step_size=6.0) for _ in range(2))
    np.testing.assert_array_equal(a.tree.nodes, b.tree.nodes)
    c = derrt.plan(sc.problem, steer=ModelSteer(hmm, argmax=True), max_samples=300, seed=5, step_size=6.0)
    assert not np.array_equal(c.tree.nodes, a.tree.nodes)


def test_save_load_round_trip_and_bad_files(hmm, tmp_path):
    path = tmp_path / "m.npz"
    hmm.save(path)
    again = load(path)
    problem = narrow_passage("test", 0).problem
    cands = np.array([[10.0, 10.0], [12.0, 11.0]])
    f = again.observer.observe(problem, np.array([9.0, 9.0]), cands, 6.0)
    np.testing.assert_allclose(again.score(again.initial_state(problem), np.array([9.0, 9.0]), cands, None, f)[0],
                               hmm.score(hmm.initial_state(problem), np.array([9.0, 9.0]), cands, None, f)[0])
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(derrt.InvalidInputError, match=r"not a derrt model file \(not an .npz archive\)"):
        load(tmp_path / "junk.npz")
    np.savez(tmp_path / "foreign.npz", weights=np.zeros(3))
    with pytest.raises(derrt.InvalidInputError, match="not a derrt model file"):
        load(tmp_path / "foreign.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays.pop("derrt_header")))
    for change, match in [({"format": 99}, "model format 99"), ({"kind": "svm"}, "unknown model kind"),
                          ({"observer": "sonar"}, "unknown observer 'sonar'")]:
        with open(tmp_path / "bad.npz", "wb") as fh:
            np.savez(fh, derrt_header=np.array(json.dumps(header | change)), **arrays)
        with pytest.raises(derrt.InvalidInputError, match=match):
            load(tmp_path / "bad.npz")
    arrays_wrong = arrays | {"means": arrays["means"][:, :3], "variances": arrays["variances"][:, :3]}
    with open(tmp_path / "bad.npz", "wb") as fh:
        np.savez(fh, derrt_header=np.array(json.dumps(header)), **arrays_wrong)
    with pytest.raises(derrt.InvalidInputError, match="features but its observer"):
        load(tmp_path / "bad.npz")


def test_unfitted_model_and_bad_model_arguments():
    problem = narrow_passage("test", 0).problem
    with pytest.raises(ValueError, match="not fitted"):
        derrt.plan(problem, model=HMMSteering(), max_samples=10)
    with pytest.raises(derrt.InvalidTypeError, match="model must be a derrt sequence model"):
        derrt.plan(problem, model=object(), max_samples=10)
    with pytest.raises(derrt.InvalidInputError, match="classic_weight must be in"):
        ModelSteer(HMMSteering(), classic_weight=2.0)


def test_the_shipped_model_loads_plans_and_sees_any_passage_pose_alike():
    from shapely.affinity import affine_transform

    from derrt.models import pretrained

    assert "narrow_passage_hmm" in pretrained()
    model = pretrained("narrow_passage_hmm")
    sc = narrow_passage("test", 7)
    result = derrt.plan(sc.problem, model=model, max_samples=300, seed=1, step_size=6.0)
    assert_tree_consistent(sc.problem, result.tree)
    # the same passage turned by 90 degrees and moved: identical scores for the turned steps
    p = sc.problem
    m, t = np.array([[0.0, -1.0], [1.0, 0.0]]), np.array([40.0, 0.0])
    world = derrt.World([(10, 40), (0, 60)], [affine_transform(g, [*m.ravel(), *t]) for g in p.world.obstacles])
    turned = derrt.Problem(world, p.start @ m.T + t, p.goal @ m.T + t, goal_radius=1.5,
                           landmarks=p.landmarks @ m.T + t)
    rng = np.random.default_rng(0)
    x = p.start
    cands = x + rng.uniform(-6, 6, (20, 2))
    obs = model.observer.observe(p, x, cands, 6.0)
    obs_t = model.observer.observe(turned, x @ m.T + t, cands @ m.T + t, 6.0)
    state = model.initial_state(p)
    np.testing.assert_allclose(model.score(state, x, cands, None, obs)[0],
                               model.score(state, x, cands, None, obs_t)[0], rtol=1e-9)
    with pytest.raises(derrt.InvalidInputError, match="no pretrained model 'nope'"):
        pretrained("nope")


def test_malformed_model_contents_are_clear_errors(hmm, tmp_path):
    path = tmp_path / "m.npz"
    hmm.save(path)
    raw = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "empty.npz").write_bytes(b"")
    for name in ("cut.npz", "empty.npz"):
        with pytest.raises(derrt.InvalidInputError, match="not a derrt model file"):
            load(tmp_path / name)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    header = arrays.pop("derrt_header")
    bad_cases = [
        ({"derrt_header": np.array(json.dumps([1, 2]))}, "header is malformed"),
        ({"means": np.full_like(arrays["means"], np.nan)}, "finite with positive variances"),
        ({"variances": -arrays["variances"]}, "finite with positive variances"),
        ({"log_a": arrays["log_a"] + 1.0}, "log_a is not a"),
        ({"means": arrays["means"].astype(str)}, "not numeric"),
        ({"means": arrays["means"][0]}, "inconsistent HMM parameter shapes"),
    ]
    for change, match in bad_cases:
        with open(tmp_path / "bad.npz", "wb") as fh:
            np.savez(fh, **({"derrt_header": header} | arrays | change))
        with pytest.raises(derrt.InvalidInputError, match=match):
            load(tmp_path / "bad.npz")


def test_degenerate_landmarks_are_rejected():
    world = derrt.World([(0, 10), (0, 10)])
    for corners in ([(5, 5)] * 4, [(2, 4), (2, 6), (8, 6), (8, 4)]):   # a point; a crossed order
        p = derrt.Problem(world, (1, 1), (9, 9), landmarks=corners)
        with pytest.raises(derrt.InvalidInputError, match="convex quadrilateral"):
            Landmarks().observe(p, np.zeros(2), np.ones((1, 2)), 1.0)


def test_a_model_plans_with_its_training_step_by_default(hmm):
    sc = narrow_passage("test", 2)
    a = derrt.plan(sc.problem, model=hmm, max_samples=200, seed=0)
    b = derrt.plan(sc.problem, model=hmm, max_samples=200, seed=0, step_size=hmm.step_size_)
    np.testing.assert_array_equal(a.tree.nodes, b.tree.nodes)


def test_softmax_edge_cases():
    from derrt.steering import _softmax

    np.testing.assert_allclose(_softmax(np.array([0.0, np.inf, -1.0])), [0, 1, 0])
    np.testing.assert_allclose(_softmax(np.array([-np.inf, np.nan])), [0.5, 0.5])
    np.testing.assert_allclose(_softmax(np.array([0.0, np.log(3.0)])), [0.25, 0.75])
