"""The procedural occupancy maps the general map model (occupancy_gru) trains on."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

import derrt
from derrt.envs import ENVS, occupancy_map
from derrt.envs.occupancy import DISTANCE, KINDS, SCALES, SIZE
from derrt.exceptions import InvalidInputError


@settings(max_examples=20, deadline=None)
@given(st.sampled_from(["train", "val", "test"]), st.integers(0, 10_000), st.sampled_from([None, *KINDS]))
def test_an_instance_is_a_solvable_query_on_a_grid(split, seed, kind):
    sc = occupancy_map(split, seed, kind=kind)
    p = sc.problem
    assert p.world.bounds.tolist() == [[0.0, SIZE], [0.0, SIZE]]
    grid = p.world.occupancy(1.0)                          # row 0 at y = 0, from the world itself
    assert 0.0 < grid.mean() < 0.9
    checker = derrt.collision.make_checker(p.world)
    assert checker.state_valid(p.start) and checker.state_valid(p.goal)
    assert DISTANCE[0] <= np.linalg.norm(p.goal - p.start) <= DISTANCE[1]
    labels, _ = ndimage.label(~grid)                       # 4-connected free cells
    cell = lambda x: (int(x[1]), int(x[0]))  # noqa: E731 -- (x, y) -> (row, col)
    assert labels[cell(p.start)] == labels[cell(p.goal)] != 0
    assert kind is None or sc.metadata["kind"] == kind


def test_instances_are_reproducible_and_splits_differ():
    a, b = occupancy_map("train", 5), occupancy_map("train", 5)
    assert np.array_equal(a.problem.world.occupancy(1.0), b.problem.world.occupancy(1.0))
    assert a.problem.start.tolist() == b.problem.start.tolist()
    grids = {s: occupancy_map(s, 5).problem.world.occupancy(1.0) for s in ("train", "val", "test")}
    assert not np.array_equal(grids["train"], grids["val"]) and not np.array_equal(grids["val"], grids["test"])


def test_every_kind_is_drawn_and_plannable():
    kinds = {occupancy_map("val", i).metadata["kind"] for i in range(30)}
    assert kinds == set(KINDS)
    sc = occupancy_map("val", 0, kind="rooms")
    r = derrt.plan(sc.problem, max_samples=3000, seed=0, step_size=sc.step_size)
    assert r.stats.valid_moves > 0 and r.solved   # a rooms map at 3,000 samples (solved with this seed)
    assert derrt.collision.make_checker(sc.problem.world).motions_valid(r.path[:-1], r.path[1:]).all()


def test_registered_and_bad_kind():
    assert ENVS["occupancy"] is occupancy_map
    with pytest.raises(InvalidInputError, match="unknown map kind 'cave'"):
        occupancy_map("val", 0, kind="cave")
    with pytest.raises(InvalidInputError, match="unknown split"):
        occupancy_map("dev", 0)


def test_scaled_maps_are_made_of_two_by_two_blocks():
    scales = {}
    for i in range(12):
        sc = occupancy_map("train", i)
        scales.setdefault(sc.metadata["scale"], sc)
    assert set(scales) == set(SCALES)
    grid = scales[2].problem.world.grid
    assert np.array_equal(grid, np.kron(grid[::2, ::2], np.ones((2, 2), bool)))
    fine = scales[1].problem.world.grid
    assert not np.array_equal(fine, np.kron(fine[::2, ::2], np.ones((2, 2), bool)))
