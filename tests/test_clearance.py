"""The clearance map: never overstates clearance, certifies only free motions, and certifies most of them.

The reference is GEOS (shapely's exact distance from a point or a segment to the obstacles).
"""

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import derrt
from derrt.clearance import ClearanceMap, clearance_map
from derrt.collision import make_checker
from derrt.envs import bug_trap
from derrt.models import pretrained
from derrt.steering import ModelSteer

from .helpers import assert_tree_consistent, random_problem, segments_clear_exact


def _grid_problem(seed: int, robot_radius: float) -> derrt.Problem:
    rng = np.random.default_rng(seed)
    grid = rng.random((int(rng.integers(8, 40)), int(rng.integers(8, 40)))) < rng.uniform(0.05, 0.4)
    world = derrt.World.from_occupancy(grid, resolution=float(rng.choice([1.0, 0.5, 0.05])),
                                       origin=(float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5))))
    return derrt.Problem(world, world.low + 1e-3, world.high - 1e-3, robot_radius=robot_radius, goal_radius=0.1)


def _free_motions(problem: derrt.Problem, rng, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Motions up to a fifth of the world's diagonal long, from points whose disc is free."""
    w = problem.world
    a = rng.uniform(w.low, w.high, (n, 2))
    b = np.clip(a + rng.normal(0, 0.1 * w.diagonal, (n, 2)), w.low, w.high)
    free = segments_clear_exact(problem, a, a)
    return a[free], b[free]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), radius=st.sampled_from([0.0, 0.3, 1.5]), grid=st.booleans())
def test_a_certified_motion_is_free_and_clearance_is_never_overstated(seed, radius, grid):
    problem = _grid_problem(seed, radius) if grid else random_problem(seed, robot_radius=radius)
    cmap = clearance_map(problem.world, radius)
    rng = np.random.default_rng(seed)
    a, b = _free_motions(problem, rng)
    if not len(a):
        return
    union = problem.world.obstacle_union
    exact = shapely.distance(shapely.points(a), union) - radius if not union.is_empty else np.inf
    assert (cmap.at(a) <= exact + 1e-9).all()
    certified = cmap.certified(a, b)
    assert not (certified & ~segments_clear_exact(problem, a, b)).any()
    # rows broadcast: one start against many ends gives the same answers
    assert np.array_equal(cmap.certified(a[0], b), cmap.certified(np.repeat(a[:1], len(b), axis=0), b))


def test_it_certifies_most_free_motions_on_the_bug_trap_and_is_kept_on_the_world():
    problem = bug_trap("val", 0).problem
    cmap = clearance_map(problem.world)
    assert clearance_map(problem.world) is cmap and clearance_map(problem.world, 0.5) is not cmap
    rng = np.random.default_rng(0)
    a = rng.uniform(problem.world.low, problem.world.high, (4000, 2))
    b = np.clip(a + rng.uniform(-4, 4, (4000, 2)), problem.world.low, problem.world.high)
    free_start = segments_clear_exact(problem, a, a)
    a, b = a[free_start], b[free_start]
    free = segments_clear_exact(problem, a, b)
    certified = cmap.certified(a, b)
    assert not (certified & ~free).any()
    assert certified[free].mean() > 0.9          # measured 0.94: walls closer than a cell are not
    assert 0 < cmap.time_s < 1.0


def test_bad_input_is_refused_by_name():
    with pytest.raises(derrt.InvalidTypeError, match="derrt.World"):
        clearance_map("a map")
    world3 = derrt.World([(0, 1), (0, 1), (0, 1)])
    with pytest.raises(derrt.InvalidInputError, match="2-D"):
        clearance_map(world3)
    with pytest.raises(derrt.InvalidInputError, match="robot_radius"):
        clearance_map(bug_trap("val", 0).problem.world, -1.0)
    with pytest.raises(derrt.InvalidInputError, match="mode='candidates'"):
        ModelSteer(pretrained("bug_trap_gru"), clearance=True, mode="proposal")
    # carried by the model, the mask gives way to proposal mode (which has no candidates)
    assert not ModelSteer(pretrained("bug_trap_gru"), mode="proposal").settings.clearance
    with pytest.raises(derrt.InvalidInputError, match="pieces"):
        clearance_map(bug_trap("val", 0).problem.world).certified(np.zeros(2), np.ones(2), pieces=0)
    with pytest.raises(derrt.InvalidTypeError, match="clearance"):
        ModelSteer(pretrained("bug_trap_gru"), clearance=1)


def test_an_empty_world_certifies_everything():
    world = derrt.World([(0, 10), (0, 10)])
    cmap = clearance_map(world)
    assert isinstance(cmap, ClearanceMap) and cmap.certified(np.zeros(2), np.full((3, 2), 9.0)).all()


@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 10_000), k=st.sampled_from([None, 7]))
def test_the_masked_steer_grows_the_same_tree_batched_and_one_by_one_with_mostly_valid_moves(seed, k):
    # the paper's model (no cue: it steers into the trap's walls half the time), its model part alone
    model = pretrained("bug_trap_gru_paper")
    problem = bug_trap("val", seed % 50).problem
    masked = {"k": k, "classic_weight": 0.0, "clearance": True}
    a = derrt.plan(problem, steer=ModelSteer(model, **masked), max_samples=600, seed=seed)
    b = derrt.plan(problem, steer=ModelSteer(model, **masked, batch=False), max_samples=600, seed=seed)
    assert np.array_equal(a.tree.nodes, b.tree.nodes) and np.array_equal(a.tree.parents, b.tree.parents)
    assert (a.stats.valid_moves, a.stats.rejected_moves) == (b.stats.valid_moves, b.stats.rejected_moves)
    assert_tree_consistent(problem, a.tree)
    plain = derrt.plan(problem, steer=ModelSteer(model, k=k, classic_weight=0.0), max_samples=600, seed=seed)
    # the mask keeps the model's choice to certified motions: far fewer rejected moves
    assert a.stats.rejected_moves < 0.6 * plain.stats.rejected_moves
    assert a.stats.valid_moves / a.stats.samples > 0.6   # measured 0.66-0.9 (fewer candidates: fewer certified)


def test_contact_within_the_checkers_tolerance_is_not_certified():
    grid = np.zeros((10, 10), dtype=bool)
    grid[9, 9] = True                                  # the cell [9, 10] x [9, 10]
    problem = derrt.Problem(derrt.World.from_occupancy(grid), (0.5, 0.5), (5.0, 5.0))
    d = 3e-9                                           # inside the contact tolerance (1e-9 x diagonal)
    start, end = np.array([1.0, 1.0]), np.full(2, 9.0 - d)
    for backend in ("grid", "geos", "vector"):
        assert not make_checker(problem.world, 0.0, backend).motion_valid(start, end)
    assert not clearance_map(problem.world).certified(start, end)


def test_a_gap_one_cell_wide_between_edges_on_cell_lines_stays_open():
    """Obstacles whose edges lie on the polygon raster's cell lines mark their own cells, not the
    free ones beside them: the distance field still finds the way through a one-cell gap."""
    from derrt.clearance import obstacle_cells
    from derrt.distance_field import distance_field

    world = derrt.World([(0, 256), (0, 256)], [shapely.box(0, 120, 100, 136), shapely.box(101, 120, 256, 136)])
    edge, inside = obstacle_cells(world, 1.0)
    assert not (edge | inside)[120:136, 100].any() and (edge | inside)[120:136, 99].all()
    assert np.array_equal(edge | inside, world.occupancy(1.0))
    problem = derrt.Problem(world, (100.5, 60.5), (100.5, 200.5), goal_radius=1.0)
    assert distance_field(problem, 4.0).reaches(problem.start)
