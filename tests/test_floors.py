"""Office floors (derrt.envs.floors): the layout follows its stated rules, and the body can reach
the goal -- shown on a lattice of poses whose every step is a motion the footprint checker's own
argument proves clear -- only round the corridor's corner; a planner solves some."""

import math

import numpy as np
import pytest
import shapely
from scipy import ndimage, signal

import derrt
from derrt.envs import ENVS, floor
from derrt.envs.floors import DEFAULT_FOOTPRINT, DOOR_SLACK, RESOLUTION, body_size, door_range
from derrt.footprint_checker import FootprintChecker
from derrt.problem import HEADING_TOLERANCE

DEFAULT = derrt.Footprint(DEFAULT_FOOTPRINT)
SMALL = [[0.25, 0.15], [0.25, -0.15], [-0.25, -0.15], [-0.25, 0.15]]     # 0.5 m x 0.3 m
BIG = [[0.45, 0.25], [0.45, -0.25], [-0.45, -0.25], [-0.45, 0.25]]       # 0.9 m x 0.5 m
SQUAREISH = [[0.25, 0.24], [0.25, -0.24], [-0.25, -0.24], [-0.25, 0.24]]  # 0.5 m x 0.48 m

#: Headings of the lattice: a turn of 2 pi / 64 moves a point of the body at most 0.098 radius,
#: within 2 x margin (0.1 radius, the default margin); a step between half-cell centres is 2.5 cm.
HEADINGS = 64


def free_lattice(grid: np.ndarray, fp: derrt.Footprint) -> np.ndarray:
    """(HEADINGS, 2 ny, 2 nx): whether the body grown by its margin fits at each half-cell
    centre (2.5 cm apart) and heading. Neighbours on this lattice (one half cell along x or y,
    or one heading) are poses no point of the body moves more than 2 x margin between, so the
    motion between two free ones is clear: the argument of derrt.footprint_checker."""
    assert RESOLUTION / 2 <= 2 * fp.margin and 2 * math.pi / HEADINGS * fp.radius <= 2 * fp.margin
    sub = np.kron(grid, np.ones((2, 2), bool)).astype(np.float32)
    h = RESOLUTION / 2
    reach = math.ceil((fp.radius + fp.margin) / h) + 1
    ox, oy = np.meshgrid(np.arange(-reach, reach + 1) * h, np.arange(-reach, reach + 1) * h)
    cells = shapely.box(ox - h / 2, oy - h / 2, ox + h / 2, oy + h / 2)
    out = np.empty((HEADINGS,) + sub.shape, bool)
    for k in range(HEADINGS):
        body = shapely.polygons(fp.placed(np.array([[0.0, 0.0, 2 * math.pi * k / HEADINGS]]), grown=True)[0])
        kernel = shapely.intersects(body, cells).astype(np.float32)   # the cells the body meets
        out[k] = signal.fftconvolve(sub, kernel[::-1, ::-1], mode="same") < 0.5
    return out


def lattice_component(free: np.ndarray):
    """``component(x, y)``: the lattice component (heading 0, wrapping in heading) of the
    half cell holding (x, y), 0 where it is blocked."""
    structure = np.zeros((3, 3, 3), bool)
    structure[1, 1, :] = structure[1, :, 1] = structure[:, 1, 1] = True
    labels, n = ndimage.label(free, structure=structure)
    parent = list(range(n + 1))

    def find(i):
        while parent[i] != i:
            i = parent[i] = parent[parent[i]]
        return i

    both = (labels[0] > 0) & (labels[-1] > 0)                    # heading 0 beside heading -2 pi / 64
    for a, b in set(zip(labels[0][both].tolist(), labels[-1][both].tolist())):
        parent[find(a)] = find(b)
    return lambda x, y: find(int(labels[0, int(y / (RESOLUTION / 2)), int(x / (RESOLUTION / 2))]))


def room_centres(sc):
    return [((r[0] + r[2]) / 2, (r[1] + r[3]) / 2) for r in sc.metadata["room_rects"]]


def test_registered_and_deterministic_per_split_and_seed():
    assert ENVS["floor"] is floor and "floor" in derrt.envs.__all__
    a, b = floor("test", 3), floor("test", 3)
    np.testing.assert_array_equal(a.problem.world.grid, b.problem.world.grid)
    np.testing.assert_array_equal(a.problem.start, b.problem.start)
    np.testing.assert_array_equal(a.problem.goal, b.problem.goal)
    assert a.metadata == b.metadata and a.name == "floor/test/3"
    assert floor().name == "floor/test/0"


def test_splits_draw_different_floors():
    for seed in range(8):
        grids = [floor(split, seed).problem.world.grid for split in ("train", "test", "val")]
        for i in range(3):
            for j in range(i):
                assert grids[i].shape != grids[j].shape or not np.array_equal(grids[i], grids[j])
    starts = {tuple(floor("train", s).problem.start) for s in range(20)}
    assert len(starts) == 20 and not starts & {tuple(floor("test", s).problem.start) for s in range(20)}


@pytest.mark.parametrize("split", ["train", "test", "val"])
def test_default_floors_follow_their_rules(split):
    w, length = body_size(DEFAULT)
    assert (w, length) == pytest.approx((0.4, 0.6))
    for seed in range(12):
        sc = floor(split, seed)
        p, m, g = sc.problem, sc.metadata, sc.problem.world.grid
        assert m["split"] == split and m["seed"] == seed and m["corner_corridor"] is True
        assert 8.0 <= m["size_m"][0] <= 14.0 and 6.0 <= m["size_m"][1] <= 10.0
        assert g.shape == (round(m["size_m"][1] / RESOLUTION), round(m["size_m"][0] / RESOLUTION))
        assert p.world.cell_size == RESOLUTION
        assert p.world.bounds.ravel().tolist() == pytest.approx([0, m["size_m"][0], 0, m["size_m"][1]])
        # the outer wall: 0.2 m (4 cells) all round
        assert g[:4].all() and g[-4:].all() and g[:, :4].all() and g[:, -4:].all()
        assert m["wall_thickness"] in (0.1, 0.15, 0.2) and 0.7 <= m["corridor_width"] <= 1.0
        # doors: each wider than the grown body's width, narrower than its length
        widths = np.array(m["door_widths"])
        assert len(widths) == m["doors"] == m["rooms"] + m["extra_doors"]   # a tree over the rooms and 2 arms
        assert (widths > w + 2 * DEFAULT.margin + 0.05).all() and (widths < length).all()
        assert ((0.48 <= widths) & (widths <= 0.58)).all() and m["doors_below_length"]
        # start and goal: the body fits there, each in its room, the rooms on opposite sides of the corner
        checker = FootprintChecker(p.world, p.footprint)
        assert checker.state_valid(p.start) and checker.state_valid(p.goal)
        for pose, room in ((p.start, m["start_room"]), (p.goal, m["goal_room"])):
            x0, y0, x1, y1 = m["room_rects"][room]
            assert x0 < pose[0] < x1 and y0 < pose[1] < y1 and -math.pi <= pose[2] < math.pi
        assert m["start_room"] != m["goal_room"] and m["route_doors"] >= 2
        assert p.footprint == DEFAULT and p.goal_radius == 0.2 and p.heading_tolerance == HEADING_TOLERANCE
        assert sc.step_size == 0.5
        # the rooms and the corridor are free; the only other free cells are the doors through the walls
        free = 0
        for x0, y0, x1, y1 in (np.array(m["room_rects"] + m["corridor_arms"] + [m["corridor_corner"]]) / RESOLUTION
                               ).round().astype(int):
            assert not g[y0:y1, x0:x1].any()
            free += (x1 - x0) * (y1 - y0)
        free += round(widths.sum() * m["wall_thickness"] / RESOLUTION**2)
        assert (~g).sum() == free


def test_bad_split_seed_or_body():
    with pytest.raises(derrt.InvalidInputError, match="unknown split .holdout."):
        floor("holdout", 0)
    with pytest.raises(derrt.InvalidInputError, match="seed must be >= 0"):
        floor("train", -1)
    with pytest.raises(derrt.InvalidInputError, match="polygon body that turns"):
        floor("test", 0, footprint=0.3)
    with pytest.raises(derrt.InvalidInputError, match="bodies up to 1.2 m"):
        floor("test", 0, footprint=[[1.0, 0.5], [1.0, -0.5], [-1.0, -0.5], [-1.0, 0.5]])
    with pytest.raises(derrt.InvalidInputError, match="at least 3"):
        floor("test", 0, footprint=[[0.0, 0.0]])


def test_a_custom_footprint_gets_doors_scaled_to_it():
    for body, expected in ((SMALL, (0.45, 0.45)), (BIG, (0.70, 0.70))):
        fp = derrt.Footprint(body)
        w, length = body_size(fp)
        assert np.array(door_range(fp)) * RESOLUTION == pytest.approx(expected)
        for seed in range(5):
            sc = floor("train", seed, footprint=body)
            m, p = sc.metadata, sc.problem
            assert p.footprint == fp and m["door_range"] == pytest.approx(expected)
            widths = np.array(m["door_widths"])
            assert ((widths >= expected[0] - 1e-9) & (widths <= expected[1] + 1e-9)).all()
            assert (widths > w + 2 * fp.margin).all() and (widths < length).all()
            assert m["corridor_width"] >= max(0.7, length + 2 * fp.margin)
            checker = FootprintChecker(p.world, fp)
            assert checker.state_valid(p.start) and checker.state_valid(p.goal)
    # a nearly square body: no door can be narrower than its length; the doors are the least that passes
    fp = derrt.Footprint(SQUAREISH)
    sc = floor("test", 1, footprint=fp)
    w, length = body_size(fp)
    assert (w, length) == pytest.approx((0.48, 0.5)) and not sc.metadata["doors_below_length"]
    lo = math.ceil((w + 2 * fp.margin + DOOR_SLACK) / RESOLUTION - 1e-9) * RESOLUTION
    assert sc.metadata["door_widths"] == pytest.approx([lo] * sc.metadata["doors"])
    # a footprint given as nav2's string, or turned: the least width is found in any direction
    turned = [[0.2, 0.3], [0.2, -0.3], [-0.2, -0.3], [-0.2, 0.3]]
    assert body_size(derrt.Footprint(turned)) == pytest.approx((0.4, 0.6))
    assert floor("val", 2, footprint=str(turned)).metadata["door_range"] == pytest.approx([0.55, 0.55])


@pytest.mark.parametrize(("seed", "body"), [(0, None), (1, None), (2, None), (3, SMALL), (4, BIG)])
def test_the_body_reaches_the_goal_only_round_the_corner(seed, body):
    sc = floor("test", seed, footprint=body)
    m, fp = sc.metadata, sc.problem.footprint
    grid = sc.problem.world.grid
    component = lattice_component(free_lattice(grid, fp))
    rooms = {component(*c) for c in room_centres(sc)}
    assert len(rooms) == 1 and 0 not in rooms            # every room reaches every other
    # with the corner square walled up, the start's room no longer reaches the goal's
    x0, y0, x1, y1 = (round(v / RESOLUTION) for v in m["corridor_corner"])
    blocked = grid.copy()
    blocked[y0:y1, x0:x1] = True
    component = lattice_component(free_lattice(blocked, fp))
    centres = room_centres(sc)
    assert component(*centres[m["start_room"]]) != component(*centres[m["goal_room"]])


def test_a_body_wider_than_the_doors_is_shut_in():
    """The lattice is no formality: a body 0.5 m wide stays in its room on a floor for 0.4 m."""
    sc = floor("test", 0)
    fat = derrt.Footprint([[0.3, 0.25], [0.3, -0.25], [-0.3, -0.25], [-0.3, 0.25]])
    component = lattice_component(free_lattice(sc.problem.world.grid, fat))
    assert len({component(*c) for c in room_centres(sc)}) == sc.metadata["rooms"]


def test_the_cue_finds_a_way_on_a_floor():
    """The field-following steer finds a way through the doors of a (train) floor with a modest
    budget, and its path passes the checker."""
    sc = floor("train", 4)
    p = sc.problem
    result = derrt.plan(p, steer=derrt.CueSteer(), max_samples=4000, seed=4, step_size=0.5)
    assert result.solved
    path = result.path
    assert path.shape[1] == 3 and np.allclose(path[0], p.start) and p.in_goal(path[-1])
    assert FootprintChecker(p.world, p.footprint).motions_valid(path[:-1], path[1:]).all()
