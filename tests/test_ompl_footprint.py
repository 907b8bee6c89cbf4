"""benchmarks/ompl_footprint.py: what it writes for the C++ SE(2) footprint runner, what it reads back,
the check every native solution passes, and -- where OMPL's development files are installed -- that the
runner's validity checks are derrt's FootprintChecker's, pose for pose and motion for motion."""

from __future__ import annotations

import importlib.util
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon, box

import derrt
from derrt.footprint_checker import FootprintChecker
from derrt.spaces import wrap_angle

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("ompl_footprint", ROOT / "benchmarks" / "ompl_footprint.py")
native = importlib.util.module_from_spec(SPEC)
sys.modules["ompl_footprint"] = native          # its dataclass looks its module up by name
SPEC.loader.exec_module(native)

HAVE_OMPL = Path("/usr/share/ompl/cmake").exists() and shutil.which("cmake") is not None
needs_ompl = pytest.mark.skipif(not HAVE_OMPL, reason="OMPL's development files are not installed "
                                                      "(apt-get install libompl-dev cmake g++)")
#: A long thin body: it passes the door below only turned nearly square to the wall.
BODY = [[0.3, 0.1], [-0.3, 0.1], [-0.3, -0.1], [0.3, -0.1]]


def door_problem() -> derrt.Problem:
    """A 4 m x 3 m room at 5 cm cells, split by a wall 0.1 m thick at x = 2 with a 0.4 m door at y = 1.3-1.7;
    start and goal face along the wall (the body must turn to pass the door)."""
    grid = np.zeros((60, 80), bool)        # row 0 is the lowest y
    grid[:, 40:42] = True
    grid[26:34, 40:42] = False
    world = derrt.World.from_occupancy(grid, resolution=0.05)
    return derrt.Problem(world, (1.0, 0.8, math.pi / 2), (3.0, 2.2, math.pi / 2), goal_radius=0.2,
                         footprint=BODY)


def polygon_problem() -> derrt.Problem:
    ring = Polygon([(2, 2), (8, 2), (8, 8), (2, 8)], holes=[[(4, 4), (6, 4), (6, 6), (4, 6)]])
    tri = Polygon([(0.5, 8.5), (1.5, 8.5), (1.0, 9.5)])
    world = derrt.World([(0, 10), (0, 10)], [ring, tri, box(8.6, 0.5, 9.4, 1.2)])
    return derrt.Problem(world, (1.0, 1.0, 0.0), (9.0, 9.0, 0.0), goal_radius=0.5, footprint=BODY)


def random_queries(problem: derrt.Problem, n: int, reach: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` uniform poses, and ``n`` motions from uniform poses to poses up to ``reach`` away (clipped to
    the bounds)."""
    rng = np.random.default_rng(seed)
    lo, hi = problem.space.low, problem.space.high
    poses = rng.uniform(lo, hi, (n, 3))
    a = rng.uniform(lo, hi, (n, 3))
    step = rng.normal(size=(n, 3))
    step *= rng.uniform(0.0, reach, (n, 1)) / np.linalg.norm(step, axis=1, keepdims=True)
    b = a + step
    b[:, :2] = np.clip(b[:, :2], lo[:2], hi[:2])
    b[:, 2] = wrap_angle(b[:, 2])
    return poses, np.stack([a, b], axis=1)


# -- the Python side alone --------------------------------------------------------------------------------
def test_an_instance_sends_poses_the_goal_region_and_the_grown_footprint(tmp_path):
    p = door_problem()
    path = tmp_path / "in.txt"
    native.write_input(path, [p], [0.7], [native.Run(0, "RRTstar", "samples", 100, 3)])
    lines = path.read_text().splitlines()
    assert lines[:2] == ["derrt-ompl-footprint 1", "instances 1"]
    head = lines[2].split()
    assert head[:5] == ["bounds", "0.0", "4.0", "0.0", "3.0"]
    at = head.index("start")
    assert [float(v) for v in head[at + 1:at + 4]] == p.start.tolist()
    at = head.index("goal")
    assert [float(v) for v in head[at + 1:at + 5]] == [*p.goal.tolist(), 0.2]
    assert float(head[head.index("heading") + 1]) == p.heading_tolerance
    assert head[head.index("goal_samples") + 1] == str(native.GOAL_SAMPLES)
    assert head[head.index("range") + 1] == "0.7"
    body = lines[3].split()
    assert body[:2] == ["footprint", "4"]
    assert np.array(body[2:10], float).reshape(4, 2).tolist() == p.footprint.grown.tolist()   # grown, exact
    assert float(body[body.index("radius") + 1]) == p.footprint.radius
    assert float(body[body.index("margin") + 1]) == p.footprint.margin
    assert lines[4].split() == ["grid", "60", "80", "0.05", "0.0", "0.0"]
    assert [[c == "1" for c in r] for r in lines[5:65]] == p.world.grid.tolist()
    assert lines[65:] == ["runs 1", "0 RRTstar samples 100.0 3"]


def test_runs_and_problems_the_runner_cannot_do_are_refused(tmp_path):
    p = door_problem()
    for bad in (native.Run(0, "PRM", "time", 1, 0), native.Run(0, "BITstar", "samples", 10, 0),
                native.Run(0, "KPIECE1", "samples", 10, 0), native.Run(1, "RRTstar", "time", 1, 0)):
        with pytest.raises(ValueError):
            native.write_input(tmp_path / "in.txt", [p], [1.0], [bad])
    disc = derrt.Problem(p.world, (1.0, 1.0), (3.0, 2.0), robot_radius=0.1)
    with pytest.raises(ValueError, match="footprint"):
        native.write_input(tmp_path / "in.txt", [disc], [1.0], [])


def test_rows_are_read_with_their_poses_and_checks(tmp_path):
    out = tmp_path / "out.txt"
    out.write_text("0 1 2.5 0.125 -1 0.01 2 0 0 0.5 1 1 -3 40 12 99\n1 0 -1 0.5 400 -1 0 7 8 9\n")
    solved, unsolved = native.read_output(out)
    assert solved["solved"] == 1 and solved["cost"] == 2.5 and solved["samples"] is None
    assert solved["first_time_s"] == 0.01 and solved["path"].tolist() == [[0, 0, 0.5], [1, 1, -3]]
    assert (solved["state_checks"], solved["motion_checks"], solved["collision_checks"],
            solved["poses_checked"]) == (40, 12, 52, 99)
    assert unsolved["solved"] == 0 and unsolved["cost"] is None and unsolved["samples"] == 400
    assert unsolved["first_time_s"] is None and unsolved["path"].shape == (0, 3)
    assert unsolved["collision_checks"] == 15
    out.write_text("0 1 2.5 0.125 -1 0.01 2 0 0 0.5 1 1 -3 40 12\n")
    with pytest.raises(ValueError, match="tokens"):
        native.read_output(out)


def test_a_path_counts_only_if_derrts_checker_and_goal_test_pass_it():
    p = door_problem()
    s, g = p.start, p.goal
    through = np.array([s, [1.7, 1.5, 0.0], [2.3, 1.5, 0.0], g])      # turned square to the wall in the door
    assert native.path_valid(p, through)
    assert not native.path_valid(p, np.array([s, [1.7, 1.5, math.pi / 2], [2.3, 1.5, math.pi / 2], g]))  # sideways
    assert not native.path_valid(p, np.array([s, g]))                           # through the wall
    assert not native.path_valid(p, through[1:])                                # starts elsewhere
    assert not native.path_valid(p, through[:-1])                               # ends short of the goal
    off = through.copy()
    off[-1, 2] += 1.2 * p.heading_tolerance                                     # at the goal, turned too far
    assert not native.path_valid(p, off)
    off[-1, 2] = g[2] + 0.9 * p.heading_tolerance
    assert native.path_valid(p, off)


# -- with the runner --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def exe(tmp_path_factory):
    return native.build(tmp_path_factory.mktemp("build"))


@pytest.mark.slow
@needs_ompl
def test_the_planners_pass_a_door_and_every_path_passes_derrts_checker(exe):
    p = door_problem()
    runs = [native.Run(0, name, "time", 0.5, 1) for name in native.PLANNERS]
    runs += [native.Run(0, "RRTConnect", "time", 2.0, seed) for seed in (2, 3)]
    runs.append(native.Run(0, "RRTstar", "samples", 300, 4))
    rows = native.run_native([p], [0.5], runs, jobs=2, exe=exe)
    assert [r["run"] for r in rows] == list(range(len(runs)))
    checker = FootprintChecker(p.world, p.footprint)
    for run, row in zip(runs, rows):
        assert row["valid"] == 1, run                     # every path the runner returned passed derrt
        assert row["collision_checks"] == row["state_checks"] + row["motion_checks"] > 0
        if run.planner == "RRTConnect":
            assert row["solved"] == 1, run
        if row["solved"]:
            path = row["path"]
            assert checker.motions_valid(path[:-1], path[1:]).all() and p.in_goal(path[-1])
            assert row["cost"] == pytest.approx(float(p.space.distances(path[:-1], path[1:]).sum()), rel=1e-9)
            assert row["cost"] >= np.linalg.norm(p.goal[:2] - p.start[:2]) - p.goal_radius
            assert 0 < row["first_time_s"] <= row["time_s"]
    assert rows[-1]["samples"] >= 300


@pytest.mark.slow
@needs_ompl
@pytest.mark.parametrize("which", ["floor", "polygons", "door"])
def test_the_runners_checks_are_derrts_pose_for_pose_and_motion_for_motion(exe, which):
    p = {"floor": lambda: derrt.envs.floor("val", 0).problem, "polygons": polygon_problem,
         "door": door_problem}[which]()
    poses, motions = random_queries(p, 400, reach=1.0, seed=7)
    checker = FootprintChecker(p.world, p.footprint)
    want_poses = checker.states_valid(poses)
    want_motions = np.array([checker.motion_valid(a, b) for a, b in motions])
    assert 0.1 < want_poses.mean() < 0.95 and 0.1 < want_motions.mean() < 0.95    # both answers are tested
    got = native.check_native(p, poses, motions, exe=exe)
    assert np.array_equal(got["pose_valid"], want_poses)
    assert np.array_equal(got["motion_valid"], want_motions)
    assert (got["state_checks"], got["motion_checks"]) == (len(poses), len(motions))
    assert len(poses) <= got["poses_checked"]


@pytest.mark.slow
@needs_ompl
def test_ompls_se2_interpolation_turns_the_shorter_way_as_derrts(exe):
    p = derrt.envs.floor("val", 0).problem
    _, motions = random_queries(p, 300, reach=6.0, seed=3)
    t = np.random.default_rng(4).uniform(0.0, 1.0, len(motions))
    got = native.check_native(p, interps=(motions, t), exe=exe)["interp"]
    want = np.array([p.space.interpolate(a, b, np.array([f]))[0] for (a, b), f in zip(motions, t)])
    gap = got - want
    gap[:, 2] = wrap_angle(gap[:, 2])
    assert np.abs(gap).max() < 1e-12
    assert (np.abs(wrap_angle(motions[:, 1, 2] - motions[:, 0, 2])) > 2.0).sum() > 30   # long turns included


@pytest.mark.slow
@needs_ompl
def test_touching_a_wall_is_a_collision_for_both(exe):
    p = door_problem()
    reach = p.footprint.grown[:, 0].max()
    x = 2.0 - reach                              # heading 0: the grown body's front edge at x + reach
    while x + reach > 2.0:
        x = np.nextafter(x, 0.0)
    while x + reach < 2.0:
        x = np.nextafter(x, 4.0)
    assert x + reach == 2.0                      # exactly on the wall's face
    poses = np.array([[x, 0.5, 0.0], [x - 1e-9, 0.5, 0.0], [x, 1.5, 0.0]])   # touching, just clear, in the door
    want = FootprintChecker(p.world, p.footprint).states_valid(poses)
    assert want.tolist() == [False, True, True]
    assert native.check_native(p, poses, exe=exe)["pose_valid"].tolist() == want.tolist()
