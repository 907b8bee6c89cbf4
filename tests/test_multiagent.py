"""Planning among agents: the Agents observer, per-agent models, roundabout traces, RRT*-joint."""

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import derrt
from derrt.agents import JointChecker, joint_planner, joint_problem
from derrt.envs import roundabout
from derrt.models.hmm import HMMSteering
from derrt.models.multiagent import AgentsGRUSteering, AgentsHMMSteering
from derrt.observers import Agents
from derrt.traces import TraceSet, collect_episode_traces

from .helpers import assert_tree_consistent


@pytest.fixture(scope="module")
def traces() -> TraceSet:
    return collect_episode_traces(6, agents=(1, 3), every=20, seed=0, n_jobs=1, progress=False)


@pytest.fixture(scope="module")
def gru(traces) -> AgentsGRUSteering:
    return AgentsGRUSteering(hidden=8, embed=8, epochs=3, seed=0).fit(traces)


@pytest.fixture(scope="module")
def gated(traces) -> AgentsGRUSteering:
    """A per-agent GRU with the learned gate over pairs and the foresight features."""
    return AgentsGRUSteering(Agents(foresight=True), gate=True, hidden=8, embed=8, epochs=3, seed=0).fit(traces)


@pytest.fixture(scope="module")
def hmm(traces) -> AgentsHMMSteering:
    return AgentsHMMSteering(n_states=3, n_iter=10, seed=0).fit(traces)


def _with_agents(problem: derrt.Problem, agents) -> derrt.Problem:
    return derrt.Problem(problem.world, problem.start, problem.goal, goal_radius=problem.goal_radius,
                         robot_radius=problem.robot_radius, agents=agents)


# -- the observer -----------------------------------------------------------------------------------------------
def test_problem_agents_are_validated_and_round_trip():
    p = roundabout(3, "test", 0).snapshot(0)
    assert p.agents.shape == (3, 4)
    q = derrt.Problem.from_dict(p.to_dict())
    np.testing.assert_array_equal(q.agents, p.agents)
    with pytest.raises(derrt.InvalidInputError, match=r"agents must have shape \(n, 4\)"):
        _with_agents(p, np.zeros((2, 2)))
    with pytest.raises(derrt.InvalidInputError, match="finite"):
        _with_agents(p, [[0.0, 0.0, np.nan, 0.0]])


def test_observed_velocity_is_the_last_displacement_not_the_next():
    import dataclasses

    sc = roundabout(2, "test", 3)
    seen = sc.observed_agents(5)
    np.testing.assert_array_equal(seen[:, :2], sc.tracks[5])
    np.testing.assert_allclose(seen[:, 2:], sc.tracks[5] - sc.tracks[4])
    # at t = 0 (and at any t) nothing after t enters: change the future, see the same
    for t in (0, 5):
        future = sc.tracks.copy()
        future[t + 1:] += 3.0
        np.testing.assert_array_equal(dataclasses.replace(sc, tracks=future).observed_agents(t),
                                      sc.observed_agents(t))
    v0 = sc.observed_agents(0)[:, 2:]
    assert (np.linalg.norm(v0, axis=1) > 0.9).all()                   # moving at their starting speed
    rel = sc.tracks[0] - sc.centre
    assert (rel[:, 0] * v0[:, 1] - rel[:, 1] * v0[:, 0] > 0).all()     # counter-clockwise


@given(st.floats(0, 2 * np.pi), st.floats(-20, 20), st.floats(-20, 20), st.integers(0, 30))
def test_agents_features_do_not_change_when_the_scene_is_turned_and_moved(angle, dx, dy, seed):
    rng = np.random.default_rng(seed)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    world = derrt.World([(-200, 200), (-200, 200)])
    start, goal = rng.uniform(-40, 40, 2), rng.uniform(-40, 40, 2)
    agents = np.hstack([rng.uniform(-40, 40, (3, 2)), rng.normal(0, 1, (3, 2))])
    x, pts = rng.uniform(-40, 40, 2), rng.uniform(-40, 40, (5, 2))
    shift = np.array([dx, dy])

    def moved(v):
        return v @ rot.T + shift

    a = Agents().observe(derrt.Problem(world, start, goal, agents=agents), x, pts, 6.0)
    turned = derrt.Problem(world, moved(start), moved(goal),
                           agents=np.hstack([moved(agents[:, :2]), agents[:, 2:] @ rot.T]))
    b = Agents().observe(turned, moved(x), moved(pts), 6.0)
    np.testing.assert_allclose(a, b, atol=1e-9)
    assert a.shape == (5, 5 + 5 * 3)
    np.testing.assert_allclose(Agents().steps(turned, moved(x), moved(pts), 6.0), b[:, :2], atol=1e-12)


def test_pairs_hold_the_local_pair_and_one_pair_per_agent():
    p = roundabout(3, "test", 2).snapshot(0)
    obs = Agents(reach=4.0)
    f = obs.observe(p, p.start, p.start[None] + [[1.0, 2.0], [-3.0, 0.5]], 6.0)
    pairs = obs.pairs(f)
    assert pairs.shape == (2, 4, 11)
    np.testing.assert_array_equal(pairs[:, :, :5], np.repeat(f[:, None, :5], 4, axis=1))
    np.testing.assert_array_equal(pairs[:, 0, 5:], np.tile([0, 0, 0, 0, 4.0, 0], (2, 1)))
    np.testing.assert_array_equal(pairs[:, 2, 5:10], f[:, 10:15])
    assert (pairs[:, 1:, 10] == 1).all()
    assert (pairs[:, :, 9] <= 4.0).all()
    alone = derrt.Problem(p.world, p.start, p.goal)               # no agents: only the local pair
    assert obs.pairs(obs.observe(alone, p.start, p.start[None] + 1.0, 6.0)).shape == (1, 1, 11)


# -- per-agent models -------------------------------------------------------------------------------------------
def _candidates(p: derrt.Problem, k: int = 12, seed: int = 0) -> np.ndarray:
    return p.start + np.random.default_rng(seed).uniform(-6, 6, (k, 2))


@pytest.mark.parametrize("which", [pytest.param("gru", marks=pytest.mark.slow), "hmm", "gated"])
def test_per_agent_models_are_invariant_to_the_order_of_the_agents(which, request):
    model = request.getfixturevalue(which)
    p = roundabout(5, "test", 4).snapshot(7)
    cands = _candidates(p)
    perm = np.array([3, 0, 4, 1, 2])
    q = _with_agents(p, p.agents[perm])
    scores = []
    for prob in (p, q):
        state = model.initial_state(prob, 6.0)
        # a two-step path, then score the candidates from its end
        for a, b in ((prob.start, prob.start + [2.0, 1.0]), (prob.start + [2.0, 1.0], prob.start + [5.0, 0.0])):
            state = model.advance(state, a, b, model.observer.observe(prob, a, b[None], 6.0)[0])
        x = prob.start + [5.0, 0.0]
        feats = (model.observe_candidates if which != "hmm" else model.observer.observe)(prob, x, cands, 6.0)
        log_p, _ = model.score(state, x, cands, None, feats)
        scores.append(log_p)
    np.testing.assert_allclose(scores[0], scores[1], rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("which", ["gru", "hmm", "gated"])
@pytest.mark.parametrize("n", [0, 1, 6, 8])
def test_per_agent_models_plan_with_any_number_of_agents(which, n, request):
    model = request.getfixturevalue(which)
    p = roundabout(n, "test", 1).snapshot(0)
    r = derrt.plan(p, model=model, max_samples=150, step_size=6.0, seed=0)
    assert_tree_consistent(p, r.tree)
    steer = derrt.steering.ModelSteer(model, k=8)
    derrt.plan(p, steer=steer, max_samples=100, step_size=6.0, seed=1)
    assert steer.states.shape[1] == (n + 1) * (model.n_states if which == "hmm" else model.slot_size)


def test_per_agent_hmm_scores_the_mixture_of_one_hmm_per_pair(hmm):
    p = roundabout(3, "test", 5).snapshot(2)
    single = HMMSteering(n_states=3)                                      # the same parameters, one pair at a time
    single._set_params(hmm.params_)
    cands = _candidates(p, seed=3)
    feats = hmm.observer.observe(p, p.start, cands, 6.0)
    log_p, nxt = hmm.score(hmm.initial_state(p), p.start, cands, None, feats)
    pairs = hmm._pair_features(feats)                            # (k, 4 pairs, 4)
    per_pair = [single.score(single.initial_state(p), p.start, cands, None, pairs[:, j]) for j in range(4)]
    ref = np.log(np.mean([np.exp(lp) for lp, _ in per_pair], axis=0))
    np.testing.assert_allclose(log_p, ref, rtol=1e-9)
    np.testing.assert_allclose(nxt.reshape(len(cands), 4, 3), np.stack([s for _, s in per_pair], axis=1))


def test_per_agent_gru_states_match_the_trained_net_on_every_pair(gru, traces):
    i = int(np.argmax([c for c in traces.columns["n_agents"]]))
    prob, path = traces.problem(i), traces.paths[i]
    assert np.array_equal(prob.start, path[0])
    state = gru.initial_state(prob, traces.step_size)
    for a, b in zip(path[:-1], path[1:]):
        state = gru.advance(state, a, b, gru.observer.observe(prob, a, b[None], traces.step_size)[0])
    seqs = gru.sequences(TraceSet(traces.env, traces.split, [path], [traces.seeds[i]], traces.step_size,
                                  columns={k: [v[i]] for k, v in traces.columns.items()}))
    assert len(seqs) == traces.columns["n_agents"][i] + 1
    with torch.no_grad():
        for j, seq in enumerate(seqs):
            g, h = gru.net_(torch.from_numpy(seq)[None])
            np.testing.assert_allclose(gru.state_of_pair(state, j)[-4:], g[0, -1].numpy(), atol=1e-5)
            np.testing.assert_allclose(gru.state_of_pair(state, j)[:-4], h[:, 0].reshape(-1).numpy(), atol=1e-5)


@pytest.mark.parametrize("which", ["gru", "hmm", "gated"])
def test_per_agent_models_save_and_load(which, request, tmp_path):
    model = request.getfixturevalue(which)
    model.save(tmp_path / "m.npz")
    back = derrt.models.load(tmp_path / "m.npz")
    assert type(back) is type(model) and back.observer.reach == model.observer.reach
    p = roundabout(4, "test", 0).snapshot(0)
    np.testing.assert_allclose(back.initial_state(p, 6.0), model.initial_state(p, 6.0))


def test_the_gated_gru_keeps_the_trained_nets_gate_and_gaussians_on_every_pair(gated, traces):
    i = int(np.argmax(traces.columns["n_agents"]))
    prob, path = traces.problem(i), traces.paths[i]
    state = gated.initial_state(prob, traces.step_size)
    for a, b in zip(path[:-1], path[1:]):
        state = gated.advance(state, a, b, gated.observer.observe(prob, a, b[None], traces.step_size)[0])
    one = TraceSet(traces.env, traces.split, [path], [traces.seeds[i]], traces.step_size,
                   columns={k: [v[i]] for k, v in traces.columns.items()})
    (item,), _ = gated.sequence_groups(one)
    assert item.shape[1] == traces.columns["n_agents"][i] + 1                     # (T + 1, pairs, F): one item
    with torch.no_grad():
        g, logits = gated.net_.gated(torch.from_numpy(item).permute(1, 0, 2))
    slots = state.reshape(-1, gated.slot_size)
    np.testing.assert_allclose(slots[:, -4:], g[:, -1].numpy(), atol=1e-5)
    np.testing.assert_allclose(slots[:, -5], logits[:, -1].numpy(), atol=1e-5)
    # the score: the softmax-weighted mixture of the pairs' Gaussians, computed here by hand
    x = path[-1]
    cands = _candidates(prob, seed=4) - prob.start + x
    feats = gated.observe_candidates(prob, x, cands, traces.step_size)
    log_p, _ = gated.score(state, x, cands, None, feats)
    w = np.exp(slots[:, -5]) / np.exp(slots[:, -5]).sum()
    sd = np.exp(slots[:, -2:])
    z = (feats[:, None, :2] - slots[None, :, -4:-2]) / sd[None]
    dens = np.exp(-0.5 * (z ** 2).sum(-1)) / (2 * np.pi * sd.prod(-1))[None]
    np.testing.assert_allclose(log_p, np.log((dens * w).sum(1)), rtol=1e-9)
    rows, _ = gated.score_rows(np.stack([state, state]), np.stack([x, x]), np.stack([cands, cands]), None,
                               np.stack([feats, feats]))
    np.testing.assert_array_equal(rows[0], log_p)
    with pytest.raises(derrt.InvalidInputError, match="cannot propose"):
        gated.proposal(state)
    with pytest.raises(derrt.InvalidInputError, match="cannot propose"):     # refused before any plan
        derrt.steering.ModelSteer(gated, mode="proposal")


def test_gated_training_weights_the_pairs_by_the_gate(traces):
    """The gated loss is the mixture's: a flat gate gives the equal mixture, a gate pushed all
    onto the local pair that pair's own loss."""
    from derrt.models.multiagent import _gated_nll

    model = AgentsGRUSteering(gate=True, hidden=8, embed=8, epochs=1, seed=0)
    net = model._new_net()
    items, _ = model.sequence_groups(traces)
    with torch.no_grad():
        net.gate.weight.zero_()
        net.gate.bias.fill_(0.0)
        equal = float(_gated_nll(net, items[:3]))
        pairs = [torch.from_numpy(x).permute(1, 0, 2) for x in items[:3]]
        ref = []
        for x in pairs:
            g, _ = net(x[:, :-1])
            log_p = derrt.models.gru.gaussian_log_density(g, x[:1, 1:, :2])
            ref.append(torch.logsumexp(log_p, 0) - np.log(len(x)))
        steps = sum(len(r) for r in ref)
        assert equal == pytest.approx(-float(sum(r.sum() for r in ref)) / steps, rel=1e-5)
        # the last feature is "agent present": one embedding unit made to read it, and a large
        # negative gate weight on that unit, leave the local pair alone
        net.embed.weight[0].zero_()
        net.embed.weight[0, -1] = 50.0
        net.embed.bias[0] = 0.0
        net.gate.weight[0, 0] = -1e4
        local = float(_gated_nll(net, items[:3]))
        own = [derrt.models.gru.gaussian_log_density(net(x[:1, :-1])[0], x[:1, 1:, :2])[0] for x in pairs]
        assert local == pytest.approx(-float(sum(o.sum() for o in own)) / steps, rel=1e-4)
        assert local != pytest.approx(equal, rel=1e-3)


def test_foresight_features_match_a_dense_search_for_the_closest_approach():
    rng = np.random.default_rng(3)
    world = derrt.World([(-100, 100), (-100, 100)])
    agents = np.hstack([rng.uniform(-30, 30, (4, 2)), rng.normal(0, 1.5, (4, 2))])
    agents[3, 2:] = 0.0                                                     # one standing still
    p = derrt.Problem(world, [0.0, 0.0], [40.0, 10.0], agents=agents)
    obs = Agents(reach=4.0, foresight=True, horizon=10.0)
    pts = rng.uniform(-30, 30, (6, 2))
    f = obs.observe(p, pts, pts, 6.0)
    assert f.shape == (6, 5 + 8 * 4) and obs.pairs(f).shape == (6, 5, 14)
    agent = f[:, 5:].reshape(6, 4, 8)
    frame = obs._frame
    taus = np.linspace(0.0, 10.0, 20_001)
    for i, x in enumerate(pts):
        for j in range(4):
            rel, vel = (agents[j, :2] - x) @ frame / 6.0, agents[j, 2:] @ frame / 6.0
            gaps = np.linalg.norm(rel[None] + taus[:, None] * vel[None], axis=1)
            best = int(gaps.argmin())
            assert agent[i, j, 7] == pytest.approx(min(gaps[best], 4.0), abs=1e-6)
            assert agent[i, j, 6] * 10.0 == pytest.approx(taus[best], abs=1e-3) or np.ptp(gaps) < 1e-9
            closing = -(gaps[1] - gaps[0]) / (taus[1] - taus[0])
            assert agent[i, j, 5] == pytest.approx(closing, abs=1e-3)
    assert (agent[:, 3, 5:7] == 0).all()                                   # standing: no closing, no approach
    local = obs.pairs(f)[:, 0, 5:]
    np.testing.assert_array_equal(local, np.tile([0, 0, 0, 0, 4.0, 0, 0, 4.0, 0], (6, 1)))
    assert Agents(foresight=True).config() == {"reach": 4.0, "foresight": True, "horizon": 10.0}
    assert Agents().config() == {"reach": 4.0}


def test_per_agent_models_need_the_agents_observer():
    with pytest.raises(derrt.InvalidTypeError, match="Agents observer"):
        AgentsHMMSteering(derrt.observers.Landmarks(), n_states=3)
    with pytest.raises(derrt.InvalidTypeError, match="Agents observer"):
        AgentsGRUSteering(derrt.observers.LocalPatch(21))


def test_shipped_roundabout_models_load_and_drive_an_episode():
    from derrt.models import pretrained

    for name, cls in (("roundabout_gru", AgentsGRUSteering), ("roundabout_hmm", AgentsHMMSteering)):
        model = pretrained(name)
        assert isinstance(model, cls) and model.step_size_ == 6.0
        sc = roundabout(8, "test", 0, time_limit=15)            # more agents than any training map
        a, b = derrt.simulate(sc, model, seed=2), derrt.simulate(sc, model, seed=2)
        assert np.array_equal(a.path, b.path)
        assert a.outcome == "timeout" and a.steps == 15 and len(a.path) == 16   # 15 steps among 8, no contact


# -- traces -----------------------------------------------------------------------------------------------------
def test_roundabout_traces_come_from_successful_episodes_and_round_trip(traces, tmp_path):
    assert traces.env == "roundabout" and traces.split == "train" and traces.meta["episodes"] == 6
    assert set(traces.columns["n_agents"]) <= {1, 3}
    for i, path in enumerate(traces.paths):
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert (steps <= traces.step_size + 1e-9).all() and len(path) <= 9
        p = traces.problem(i)
        assert len(p.agents) == traces.columns["n_agents"][i]
    traces.save(tmp_path / "t.npz")
    back = TraceSet.load(tmp_path / "t.npz")
    assert back.columns == traces.columns
    np.testing.assert_array_equal(back.problem(3).agents, traces.problem(3).agents)


# -- RRT*-joint -------------------------------------------------------------------------------------------------
def _dense_valid(checker: JointChecker, a: np.ndarray, b: np.ndarray, centre, radius, slack: float) -> bool:
    """Reference: sample the joint motion densely; every body off the disc, every pair apart."""
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    x = (a + s * (b - a)).reshape(len(s), checker.bodies, 2)
    r = checker.radii
    if (np.linalg.norm(x - centre, axis=2) < radius + r - slack).any():
        return False
    for i, j in checker._pairs:
        if (np.linalg.norm(x[:, i] - x[:, j], axis=1) < r[i] + r[j] - slack).any():
            return False
    return True


@given(st.integers(0, 10_000))
def test_joint_motions_are_valid_exactly_when_dense_sampling_finds_no_contact(seed):
    rng = np.random.default_rng(seed)
    sc = roundabout(3, "test", seed % 7)
    problem, checker = joint_problem(sc, 0, sc.problem.start)
    a = problem.start + rng.normal(0, 3, problem.dim)
    b = a + rng.normal(0, 8, problem.dim)
    if not (problem.world.in_bounds(a[None])[0] and problem.world.in_bounds(b[None])[0]):
        return
    ok = bool(checker.motions_valid(a[None], b[None])[0])
    if ok:
        assert _dense_valid(checker, a, b, sc.centre, sc.obstacle_radius, slack=1e-6)
    else:
        assert not _dense_valid(checker, a, b, sc.centre, sc.obstacle_radius, slack=-1e-3)


def test_rrt_joint_plans_valid_joint_paths_and_the_robot_drives_its_part():
    sc = roundabout(4, "test", 3)
    problem, checker = joint_problem(sc, 0, sc.problem.start)
    assert problem.dim == 10 and problem.goal_coordinates == 2
    r = derrt.plan(problem, max_samples=1500, step_size=6.0 * np.sqrt(5), seed=0, checker=checker)
    assert len(r.path) >= 2 and np.array_equal(r.path[0], problem.start)
    for a, b in zip(r.path[:-1], r.path[1:]):
        assert _dense_valid(checker, a, b, sc.centre, sc.obstacle_radius, slack=1e-6)
    assert r.goal_distance == pytest.approx(np.linalg.norm(r.path[-1, :2] - sc.problem.goal))
    robot = joint_planner(sc, 0, sc.problem.start, 1500, 0)
    np.testing.assert_array_equal(robot, r.path[:, :2])
    short = roundabout(4, "test", 3, time_limit=4)
    ep = derrt.simulate(short, samples_per_step=300, seed=1, planner=joint_planner)
    again = derrt.simulate(short, samples_per_step=300, seed=1, planner=joint_planner)
    assert ep.outcome == "timeout" and ep.steps == 4 and np.array_equal(ep.path, again.path)


def test_bodies_overlapping_at_the_start_of_a_replanning_are_exempt():
    sc = roundabout(2, "test", 0)
    tracks = sc.tracks.copy()
    tracks[0, 1] = tracks[0, 0] + [1.0, 0.0]                     # two agents overlap at t = 0
    import dataclasses

    problem, checker = joint_problem(dataclasses.replace(sc, tracks=tracks), 0, sc.problem.start)
    assert checker.state_valid(problem.start)
    assert [1, 2] not in checker._pairs.tolist() and [0, 1] in checker._pairs.tolist()


def test_simulate_takes_a_model_or_a_planner_not_both(gru):
    with pytest.raises(derrt.InvalidInputError, match="either model= or planner="):
        derrt.simulate(roundabout(2), gru, planner=joint_planner)


def test_the_foresight_teacher_keeps_out_of_where_the_agents_are_about_to_be():
    from shapely.geometry import LineString, Point

    from derrt.agents import ForesightPlanner

    sc = roundabout(4, "test", 2)
    path = ForesightPlanner(6)(sc, 0, sc.problem.start, 300, 0)
    assert len(path) >= 2 and np.array_equal(path[0], sc.problem.start)
    tracks = [LineString(sc.tracks[:7, a]) for a in range(4)]
    clear = sc.agent_radius + sc.problem.robot_radius - 0.05           # the capsules are polygons
    for a, b in zip(path[:-1], path[1:]):
        for s in np.linspace(0.0, 1.0, 25):
            q = Point(*(a + s * (b - a)))
            assert min(t.distance(q) for t in tracks) >= clear
    with pytest.raises(derrt.InvalidInputError, match="horizon must be >= 1"):
        ForesightPlanner(0)


def test_forecasts_repeat_the_last_displacement_on_a_line_or_along_the_orbit():
    import dataclasses

    from derrt.agents import Forecast

    sc = roundabout(3, "test", 6)
    seen = sc.observed_agents(9)
    straight = Forecast(5, "straight").ahead(sc, 9)
    assert straight.shape == (6, 3, 2)
    np.testing.assert_allclose(straight, seen[None, :, :2] + np.arange(6)[:, None, None] * seen[None, :, 2:])
    # agents on exact circles at constant angular speeds: the orbit forecast is their future
    angle0, omega, radius = np.array([0.3, 2.0, 4.0]), np.array([0.05, 0.08, 0.11]), np.array([15.0, 20.0, 25.0])
    t = np.arange(sc.time_limit + 1)[:, None]
    ang = angle0 + omega * t
    tracks = sc.centre + radius[..., None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    circles = dataclasses.replace(sc, tracks=tracks)
    np.testing.assert_allclose(Forecast(6, "orbit").ahead(circles, 9), tracks[9:16], atol=1e-9)
    with pytest.raises(derrt.InvalidInputError, match="motion must be one of"):
        Forecast(6, "spiral")


@pytest.mark.parametrize("which", [None, "gru"])
def test_replanning_with_a_forecast_keeps_out_of_the_forecast_capsules(which, request):
    from shapely.geometry import LineString, Point

    from derrt.agents import Forecast

    sc = roundabout(4, "test", 0, time_limit=1)
    forecast = Forecast(6, "straight")
    capsules = [LineString(forecast.ahead(sc, 0)[:, a]) for a in range(4)]
    # start and goal clear of the capsules: the plan is among them, not the snapshot's fallback
    assert min(c.distance(Point(*q)) for c in capsules for q in (sc.problem.start, sc.problem.goal)) > 6
    model = None if which is None else request.getfixturevalue(which)
    problem = forecast.problem(sc, 0, sc.problem.start)
    assert np.array_equal(problem.agents, sc.observed_agents(0))         # the model sees the agents as now
    result = derrt.plan(problem, model=model, max_samples=300, step_size=6.0, seed=0)
    # the checkers allow a contact tolerance and the capsules are polygons (0.05 inside the disc)
    clear = sc.agent_radius + sc.problem.robot_radius - 0.1
    for a, b in zip(result.path[:-1], result.path[1:]):
        for s in np.linspace(0.0, 1.0, 25):
            assert min(c.distance(Point(*(a + s * (b - a)))) for c in capsules) >= clear
    episode = derrt.simulate(sc, model, seed=0, forecast=forecast)
    if model is None:   # simulate's first move follows that plan (its seed stream: episode seed 0, t = 0)
        np.testing.assert_allclose(episode.path[1], derrt.agents.advance_along(result.path, sc.robot_speed))
    with pytest.raises(derrt.InvalidTypeError, match="derrt.agents.Forecast"):
        derrt.simulate(sc, forecast="orbit")
    with pytest.raises(derrt.InvalidInputError, match="one of them"):
        derrt.simulate(sc, forecast=forecast, planner=lambda *a: np.empty((0, 2)))


def test_where_the_forecast_covers_the_goal_the_replanning_falls_back_to_the_snapshot():
    from derrt.agents import Forecast

    sc = roundabout(4, "test", 2, time_limit=4)
    forecast = Forecast(6, "straight")
    covered = derrt.plan(forecast.problem(sc, 3, sc.problem.start), max_samples=50, step_size=6.0)
    assert covered.status == derrt.Status.INVALID_GOAL                       # a capsule covers the goal at t = 3
    with_forecast = derrt.simulate(sc, seed=1, start_time=3, forecast=forecast)
    plain = derrt.simulate(sc, seed=1, start_time=3)
    np.testing.assert_array_equal(with_forecast.path, plain.path)
    assert with_forecast.samples == plain.samples > 0


def test_simulate_rejects_a_model_that_is_not_a_sequence_model():
    with pytest.raises(derrt.InvalidTypeError, match="model must be a derrt sequence model"):
        derrt.simulate(roundabout(2), model="gru")


def test_derrt_train_retrains_a_roundabout_model_from_saved_traces(traces, tmp_path):
    from derrt.models.training import train

    traces.save(tmp_path / "traces.npz")
    model, used = train("roundabout_hmm", tmp_path / "hmm.npz", traces_in=tmp_path / "traces.npz", progress=False)
    assert isinstance(model, AgentsHMMSteering) and len(used) == len(traces)
    assert isinstance(derrt.models.load(tmp_path / "hmm.npz"), AgentsHMMSteering)


def test_a_time_outside_the_episode_is_refused():
    sc = roundabout(2, "test", 0)
    for bad in (-1, sc.time_limit + 1):     # -1 would silently index the last step
        with pytest.raises(derrt.InvalidInputError, match="t must be"):
            sc.snapshot(bad)
        with pytest.raises(derrt.InvalidInputError, match="t must be"):
            sc.observed_agents(bad)
    assert sc.snapshot(sc.time_limit).agents.shape == (2, 4)


def test_plain_models_refuse_the_agents_observer():
    with pytest.raises(derrt.InvalidTypeError, match="AgentsHMMSteering"):
        HMMSteering(Agents(), n_states=3)
    with pytest.raises(derrt.InvalidTypeError, match="AgentsGRUSteering"):
        derrt.models.GRUSteering(Agents())


def test_simulate_checks_what_a_planner_returns():
    sc = roundabout(2, "test", 0, time_limit=3)
    with pytest.raises(derrt.InvalidInputError, match="not at the robot's position"):
        derrt.simulate(sc, planner=lambda sc, t, x, n, s: np.array([x + 50.0, x + 51.0]))
    with pytest.raises(derrt.InvalidInputError, match=r"\(m, 2\) path"):
        derrt.simulate(sc, planner=lambda sc, t, x, n, s: np.zeros((3, 10)))
    waited = derrt.simulate(sc, planner=lambda sc, t, x, n, s: np.empty((0, 2)))
    assert np.array_equal(waited.path[-1], sc.problem.start)


def test_a_checker_of_another_dimension_is_refused():
    sc = roundabout(2, "test", 0)
    _, checker = joint_problem(sc, 0, sc.problem.start)
    with pytest.raises(derrt.InvalidInputError, match="states of dim 6, the problem.s have dim 2"):
        derrt.plan(sc.problem, checker=checker)


def test_roundabout_traces_without_their_columns_are_refused(traces):
    bare = TraceSet(traces.env, traces.split, traces.paths, traces.seeds, traces.step_size)
    with pytest.raises(derrt.InvalidInputError, match="columns"):
        bare.problem(0)


def test_the_gru_holds_out_whole_episodes_for_early_stopping(traces):
    model = AgentsGRUSteering(hidden=8, embed=8, epochs=1)
    seqs, groups = model.sequence_groups(traces)
    assert len(seqs) == sum(n + 1 for n in traces.columns["n_agents"]) and set(groups) == set(traces.seeds)
