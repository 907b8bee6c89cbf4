"""DeRRT* in SE(2): the body's observer, the pose GRU (NumPy planning = PyTorch training), and the
steer's candidates and cached states."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from shapely.affinity import rotate, translate
from shapely.geometry import box

import derrt
from derrt.exceptions import InvalidInputError, NotFittedError
from derrt.models.pose_gru import PoseGRUSteering, _pad
from derrt.pose_observers import BodyView
from derrt.pose_steering import PoseModelSteer

from .helpers import sweep_clear

ROBOT = derrt.Footprint([[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]])


def door_problem(door=0.7, shift=(0.0, 0.0), turn=0.0):
    """Two rooms and a door; the whole scene turned by ``turn`` about the origin and shifted."""
    walls = [box(2.9, 0.0, 3.1, 2.0 - door / 2), box(2.9, 2.0 + door / 2, 3.1, 4.0)]

    def move(g):
        return translate(rotate(g, turn, origin=(0, 0), use_radians=True), *shift)

    def pose(x, y, h):
        c, s = math.cos(turn), math.sin(turn)
        return (c * x - s * y + shift[0], s * x + c * y + shift[1], h + turn)

    world = derrt.World([(-10.0, 16.0), (-10.0, 16.0)], [move(g) for g in walls])
    return derrt.Problem(world, pose(1.0, 1.0, math.pi / 2), pose(5.0, 3.0, 0.0), goal_radius=0.2,
                         footprint=ROBOT)


@pytest.fixture(scope="module")
def model():
    """A small pose GRU fitted on the cue's paths through the door (a few epochs: mechanics, not skill)."""
    problem = door_problem()
    m = PoseGRUSteering(hidden=8, embed=8, components=2, epochs=4, seed=0)
    seqs = []
    for seed in range(4):
        r = derrt.plan(problem, steer=derrt.CueSteer(), max_samples=600, seed=seed, step_size=1.0)
        if r.solved:
            seqs.append(m.observations(problem, r.path, 1.0))
    assert seqs
    return m.fit_sequences(seqs, 1.0)


@given(seed=st.integers(0, 10_000))
def test_what_the_body_sees_turns_and_moves_with_it(seed):
    """Moving and turning the whole scene leaves the step, the goal and the heading error as they were."""
    rng = np.random.default_rng(seed)
    turn, shift = float(rng.uniform(-math.pi, math.pi)), rng.uniform(-2, 2, 2)
    a, b = door_problem(), door_problem(shift=shift, turn=turn)
    x_from = np.array([1.0, 1.0, float(rng.uniform(-3, 3))])
    pts = np.column_stack([rng.uniform(0.5, 2.5, (6, 2)), rng.uniform(-3, 3, 6)])
    c, s = math.cos(turn), math.sin(turn)

    def moved(p):
        p = np.atleast_2d(p)
        return np.column_stack([c * p[:, 0] - s * p[:, 1] + shift[0], s * p[:, 0] + c * p[:, 1] + shift[1],
                                p[:, 2] + turn])

    fa = BodyView().observe(a, x_from, pts, 1.0)
    fb = BodyView().observe(b, moved(x_from)[0], moved(pts), 1.0)
    np.testing.assert_allclose(fa[:, :8], fb[:, :8], atol=1e-9)
    assert fa.shape == (6, len(BodyView.feature_names))


def test_steps_undo_to_the_poses():
    problem, view = door_problem(), BodyView()
    x = np.array([1.0, 1.0, 0.4])
    pts = np.array([[1.5, 1.2, 0.9], [0.7, 0.6, -2.9]])
    back = view.unstep(problem, x, view.steps(problem, x, pts, 1.0), 1.0)
    np.testing.assert_allclose(back, pts, atol=1e-12)
    with pytest.raises(InvalidInputError, match="SE\\(2\\)"):
        view.observe(derrt.Problem(problem.world, (1, 1), (5, 3)), x[:2], pts[:, :2], 1.0)


def test_the_numpy_model_is_the_trained_net(model):
    """Scores and states in NumPy equal the PyTorch net's on a training-like sequence."""
    from derrt.models.pose_gru import _Net

    problem = door_problem()
    path = np.array([[1.0, 1.0, 1.5], [1.6, 1.5, 1.0], [2.3, 1.9, 0.2], [3.3, 2.0, 0.0]])
    seq = model.observations(problem, path, 1.0)
    net = _Net(seq.shape[1], model.embed, model.hidden, model.components)
    def torch_name(k):   # PyTorch's one-layer GRU names its weights "..._l0"
        return k + "_l0" if k.startswith("gru.") else k

    net.load_state_dict({torch_name(k): torch.as_tensor(v, dtype=torch.float32)
                         for k, v in model.weights_.items()})
    x, y, mask = _pad([seq.astype(np.float32)])
    with torch.no_grad():
        torch_nll = float(net.nll(x, y, mask))
    state, lls = np.zeros(model.hidden), []
    for t in range(len(seq) - 1):
        state = model.advance(state, None, None, seq[t])
        lls.append(model.log_density(state, seq[t + 1:t + 2, :3])[0])
    assert -np.mean(lls) == pytest.approx(torch_nll, rel=1e-4, abs=1e-4)


def test_a_saved_model_scores_as_before(model, tmp_path):
    model.save(tmp_path / "m.npz")
    again = derrt.models.load(tmp_path / "m.npz")
    problem = door_problem()
    s0, s1 = model.initial_state(problem, 1.0), again.initial_state(problem, 1.0)
    np.testing.assert_array_equal(s0, s1)
    steps = np.array([[0.5, 0.1, 0.2], [-0.3, 0.0, 0.4]])
    np.testing.assert_array_equal(model.log_density(s0, steps), again.log_density(s1, steps))
    assert again.steering_.step_size == 1.0
    with pytest.raises(NotFittedError):
        PoseGRUSteering().initial_state(problem, 1.0)


def test_derrt_in_se2_plans_and_its_cached_states_are_the_root_paths(model):
    problem = door_problem()
    steer = PoseModelSteer(model, k=6, classic_weight=0.3)
    result = derrt.plan(problem, steer=steer, max_samples=800, seed=1, step_size=1.0)
    assert result.solved and sweep_clear(problem, result.path)
    assert steer.scored > 0 and steer.recomputed > 0
    tree, view = result.tree, model.observer
    for i in np.random.default_rng(0).choice(len(tree), 25, replace=False):
        if not steer.fresh[i]:
            continue
        chain = [int(i)]
        while tree.parents[chain[-1]] >= 0:
            chain.append(int(tree.parents[chain[-1]]))
        state = model.initial_state(problem, 1.0)
        for p, c in zip(chain[::-1][:-1], chain[::-1][1:]):
            f = view.observe(problem, tree.nodes[p], tree.nodes[c][None], 1.0)[0]
            state = model.advance(state, tree.nodes[p], tree.nodes[c], f)
        np.testing.assert_allclose(steer.states[i], state, atol=1e-12)


def test_candidates_lie_in_the_steering_ball_and_the_classic_part_asks_no_model(model):
    problem = door_problem()
    steer = PoseModelSteer(model, k=12, classic_weight=1.0)
    result = derrt.plan(problem, steer=steer, max_samples=300, seed=2, step_size=0.8)
    assert steer.scored == 0
    offsets = steer._offsets.reshape(-1, 3)
    assert (problem.space.distances(np.zeros(3), offsets) <= 0.8 + 1e-12).all()
    edges = problem.space.distances(result.tree.nodes[result.tree.parents[1:]], result.tree.nodes[1:])
    assert edges.max() <= 0.8 * (1 + 1e-9)


def test_plan_takes_a_pose_model_and_refuses_a_planar_one(model):
    problem = door_problem()
    result = derrt.plan(problem, model=model, max_samples=200, seed=0, k=5)
    assert result.path.shape[1] == 3
    with pytest.raises(InvalidInputError, match="steers a point in the plane"):
        derrt.plan(problem, model=derrt.models.pretrained("narrow_passage_gru"), max_samples=10)
    with pytest.raises(InvalidInputError, match="no mode"):
        derrt.plan(problem, model=model, mode="proposal", max_samples=10)
