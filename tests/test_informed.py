"""Informed RRT*: the spheroid sampler against independent references, and the planner with it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import derrt
from derrt.exceptions import InvalidInputError, InvalidTypeError
from derrt.informed import InformedSampler, rotation_to_world
from tests.helpers import random_problem, segments_clear_exact

coordinate = st.floats(-50, 50, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 4).flatmap(lambda d: st.tuples(st.lists(coordinate, min_size=d, max_size=d),
                                                      st.lists(coordinate, min_size=d, max_size=d))),
       st.floats(1.0, 3.0), st.integers(0, 2**31))
def test_samples_lie_in_the_spheroid_and_the_bounds(foci, stretch, seed):
    a, b = np.array(foci[0]), np.array(foci[1])
    low, high = np.minimum(a, b) - 5.0, np.maximum(a, b) + 5.0
    sampler = InformedSampler(a, b, low, high)
    diameter = stretch * sampler.c_min + 1e-3
    x = sampler.draw(np.random.default_rng(seed), 200, diameter)
    focal = np.linalg.norm(x - a, axis=1) + np.linalg.norm(x - b, axis=1)   # the definition, directly
    assert x.shape == (200, len(a))
    assert np.all(focal <= diameter * (1 + 1e-9))
    assert np.all((x >= low) & (x <= high))


@pytest.mark.parametrize("diameter", [52.0, 60.0, 90.0])
def test_samples_are_uniform_over_the_clipped_spheroid(diameter):
    """Against rejection sampling from the bounds with the focal test (no spheroid transform)."""
    a, b = np.array([5.0, 5.0]), np.array([45.0, 35.0])
    low, high = np.array([0.0, 0.0]), np.array([50.0, 40.0])
    sampler = InformedSampler(a, b, low, high)
    x = sampler.draw(np.random.default_rng(1), 20_000, diameter)
    rng = np.random.default_rng(2)
    ref = rng.uniform(low, high, (400_000, 2))
    ref = ref[np.linalg.norm(ref - a, axis=1) + np.linalg.norm(ref - b, axis=1) <= diameter][:20_000]
    se = np.sqrt(x.var(axis=0) / len(x) + ref.var(axis=0) / len(ref))
    assert np.all(np.abs(x.mean(axis=0) - ref.mean(axis=0)) < 4 * se)
    assert np.allclose(np.cov(x.T), np.cov(ref.T), rtol=0.05, atol=1.0)
    # the same share in each quadrant around the centre
    def shares(sample):
        right, up = sample[:, 0] > sampler.centre[0], sample[:, 1] > sampler.centre[1]
        return [np.mean((right == sx) & (up == sy)) for sx in (False, True) for sy in (False, True)]

    assert np.allclose(shares(x), shares(ref), atol=0.015)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-10, 10, allow_nan=False), min_size=2, max_size=5))
def test_rotation_takes_the_first_axis_onto_the_foci(direction):
    d = np.array(direction)
    r = rotation_to_world(d)
    assert np.allclose(r @ r.T, np.eye(len(d)), atol=1e-9)
    assert np.isclose(np.linalg.det(r), 1.0)
    if np.linalg.norm(d) > 1e-6:
        assert np.allclose(r[:, 0], d / np.linalg.norm(d), atol=1e-9)


def test_informed_runs_the_same_until_the_first_solution():
    problem = derrt.envs.demo("forest").problem
    # the first solution comes at sample 91: 1000 samples leave the informed run 800 to diverge in
    checkpoints = tuple(range(64, 1000, 64))
    plain = derrt.plan(problem, max_samples=1000, seed=3, checkpoints=checkpoints)
    informed = derrt.plan(problem, max_samples=1000, seed=3, checkpoints=checkpoints, informed=True)
    first = plain.stats.first_solution_sample
    assert first is not None and first < 1000 - 4 * 64 and informed.stats.first_solution_sample == first
    # the chunk that finds the first solution still draws uniformly: the runs agree through it
    same = (first // 64 + 1) * 64
    def through(result):
        return [(c.samples, c.cost, c.valid_moves, c.rejected_moves, c.nodes)
                for c in result.stats.checkpoints if c.samples <= same]

    assert through(plain) == through(informed)
    nodes = [c.nodes for c in plain.stats.checkpoints if c.samples == same][0]
    assert informed.tree.nodes[:nodes].tolist() == plain.tree.nodes[:nodes].tolist()
    assert informed.tree.nodes[nodes:].tolist() != plain.tree.nodes[nodes:].tolist()


@pytest.mark.slow   # 24 plans of 1500 samples: ~5 s
def test_informed_paths_are_no_longer_on_average_and_valid():
    """Informed sampling's promise: on the same seeds and budget, never worse on average over instances."""
    plain, informed = [], []
    for seed in range(12):
        problem = random_problem(seed)
        if not (derrt.collision.make_checker(problem.world).state_valid(problem.start)
                and derrt.collision.make_checker(problem.world).state_valid(problem.goal)):
            continue
        a = derrt.plan(problem, max_samples=1500, seed=seed)
        b = derrt.plan(problem, max_samples=1500, seed=seed, informed=True)
        if a.solved and b.solved:
            plain.append(a.cost)
            informed.append(b.cost)
            assert segments_clear_exact(problem, b.path[:-1], b.path[1:]).all()
    assert len(plain) >= 6
    assert np.mean(informed) <= np.mean(plain)


def test_informed_composes_with_a_model():
    from derrt.envs import narrow_passage
    from derrt.models import pretrained

    # an instance the GRU solves early (sample 141), so informed sampling steers most of the run
    sc = narrow_passage("val", 2)
    model = pretrained("narrow_passage_gru")
    r = derrt.plan(sc.problem, model=model, max_samples=600, seed=2, informed=True)
    plain = derrt.plan(sc.problem, model=model, max_samples=600, seed=2)
    assert r.stats.samples == 600 and r.solved
    assert r.stats.first_solution_sample == plain.stats.first_solution_sample < 600 - 4 * 64
    assert len(r.tree) != len(plain.tree) or not np.array_equal(r.tree.nodes, plain.tree.nodes)
    assert segments_clear_exact(sc.problem, r.path[:-1], r.path[1:]).all()


def test_informed_refuses_bad_input():
    from derrt.agents.joint import joint_problem
    from derrt.envs import roundabout

    problem = derrt.envs.demo("forest").problem
    with pytest.raises(InvalidTypeError, match="informed must be True or False"):
        derrt.plan(problem, informed=1)
    sc = roundabout(2, "val", 0)
    joint, checker = joint_problem(sc, 0, sc.problem.start)
    with pytest.raises(InvalidInputError, match="needs a goal state in every coordinate"):
        derrt.plan(joint, checker=checker, informed=True, max_samples=10)
