"""benchmarks/ompl_native.py: what it writes for the C++ runner, what it reads back, and the
check every native solution passes. The runner itself needs OMPL (never a dependency), so
the one test that plans with it runs only where OMPL's development files are installed."""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon, box

import derrt

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("ompl_native", ROOT / "benchmarks" / "ompl_native.py")
native = importlib.util.module_from_spec(SPEC)
sys.modules["ompl_native"] = native          # its dataclass looks its module up by name
SPEC.loader.exec_module(native)


def grid_problem() -> derrt.Problem:
    grid = np.zeros((6, 8), bool)
    grid[0, 2] = True            # row 0 is the lowest y
    grid[2:5, 4] = True
    world = derrt.World.from_occupancy(grid, resolution=0.5, origin=(1.0, -2.0))
    return derrt.Problem(world, (1.25, -1.75), (4.75, 0.75), goal_radius=0.3, robot_radius=0.1)


def polygon_problem() -> derrt.Problem:
    ring = Polygon([(2, 2), (8, 2), (8, 8), (2, 8)], holes=[[(4, 4), (6, 4), (6, 6), (4, 6)]])
    world = derrt.World([(0, 10), (0, 10)], [ring, box(0.5, 8.5, 1.5, 9.5)])
    return derrt.Problem(world, (1.0, 1.0), (9.0, 9.0), goal_radius=0.5)


def test_a_grid_is_written_cell_for_cell_with_row_zero_lowest(tmp_path):
    p = grid_problem()
    path = tmp_path / "in.txt"
    native.write_input(path, [p], [0.7], [native.Run(0, "RRTstar", "samples", 100, 3)])
    lines = path.read_text().splitlines()
    assert lines[:2] == ["derrt-ompl-native 1", "instances 1"]
    head = lines[2].split()
    assert head[:5] == ["bounds", "1.0", "5.0", "-2.0", "1.0"]
    assert head[head.index("start") + 1:head.index("start") + 3] == ["1.25", "-1.75"]
    assert head[head.index("goal") + 1:head.index("goal") + 4] == ["4.75", "0.75", "0.3"]
    assert head[head.index("robot") + 1] == "0.1" and head[head.index("range") + 1] == "0.7"
    assert float(head[head.index("tol") + 1]) == pytest.approx(1e-9 * p.world.diagonal)
    assert lines[3].split() == ["grid", "6", "8", "0.5", "1.0", "-2.0"]
    rows = lines[4:10]
    assert [[c == "1" for c in r] for r in rows] == p.world.grid.tolist()
    assert rows[0] == "00100000"
    assert lines[10:] == ["runs 1", "0 RRTstar samples 100.0 3"]


def test_polygons_are_written_ring_by_ring_and_read_back_exactly(tmp_path):
    p = polygon_problem()
    text = native.instance_tokens(p, 1.0).splitlines()
    assert text[1] == "polygons 2"
    tokens = " ".join(text[2:]).split()
    polygons, at = [], 0
    for _ in range(2):
        assert tokens[at] == "rings"
        n_rings, at = int(tokens[at + 1]), at + 2
        rings = []
        for _ in range(n_rings):
            m = int(tokens[at])
            rings.append(np.array(tokens[at + 1:at + 1 + 2 * m], float).reshape(m, 2))
            at += 1 + 2 * m
        polygons.append(rings)
    assert at == len(tokens)
    rebuilt = [Polygon(rings[0], holes=rings[1:]) for rings in polygons]
    assert sorted(len(r) for r in polygons) == [1, 2]              # the square with its hole, the box
    for original, again in zip(sorted(p.world.obstacles, key=lambda g: g.area),
                               sorted(rebuilt, key=lambda g: g.area)):
        assert original.symmetric_difference(again).area == 0.0


def test_runs_the_runner_cannot_do_are_refused(tmp_path):
    p = grid_problem()
    for bad in (native.Run(0, "PRM", "time", 1, 0), native.Run(0, "BITstar", "samples", 10, 0),
                native.Run(1, "RRTstar", "time", 1, 0)):
        with pytest.raises(ValueError):
            native.write_input(tmp_path / "in.txt", [p], [1.0], [bad])


def test_rows_are_read_with_their_paths(tmp_path):
    out = tmp_path / "out.txt"
    out.write_text("0 1 2.5 0.125 -1 0.01 3 0 0 1 0 1 1.5\n1 0 -1 0.5 400 -1 0\n")
    solved, unsolved = native.read_output(out)
    assert solved["solved"] == 1 and solved["cost"] == 2.5 and solved["samples"] is None
    assert solved["first_time_s"] == 0.01 and solved["path"].tolist() == [[0, 0], [1, 0], [1, 1.5]]
    assert unsolved["solved"] == 0 and unsolved["cost"] is None and unsolved["samples"] == 400
    assert unsolved["first_time_s"] is None and unsolved["path"].shape == (0, 2)
    out.write_text("0 1 2.5 0.125 -1 0.01 3 0 0 1 0\n")
    with pytest.raises(ValueError, match="tokens"):
        native.read_output(out)


def test_a_path_counts_only_if_derrts_checker_passes_it():
    p = polygon_problem()
    around = np.array([[1.0, 1.0], [9.5, 1.0], [9.5, 9.0], [9.0, 9.0]])
    assert native.path_valid(p, around)
    assert not native.path_valid(p, np.array([[1.0, 1.0], [9.0, 9.0]]))          # through the square
    assert not native.path_valid(p, around[:2])                                  # ends short of the goal
    assert not native.path_valid(p, around[1:])                                  # starts elsewhere
    assert not native.path_valid(p, np.array([[1.0, 1.0], [1.0, 9.0], [9.0, 9.0]]))   # through the box


@pytest.mark.slow
@pytest.mark.skipif(not Path("/usr/share/ompl/cmake").exists() or shutil.which("cmake") is None,
                    reason="OMPL's development files are not installed (apt-get install libompl-dev)")
def test_the_native_planners_solve_a_small_grid_and_their_paths_are_valid(tmp_path):
    p = grid_problem()
    exe = native.build(tmp_path / "build")
    runs = [native.Run(0, name, "time", 0.2, 1) for name in native.PLANNERS]
    runs.append(native.Run(0, "RRTstar", "samples", 500, 1))
    rows = native.run_native([p], [0.7], runs, jobs=2, exe=exe)
    assert [r["run"] for r in rows] == list(range(len(runs)))
    for row in rows:
        assert row["solved"] == 1 and row["valid"] == 1
        assert row["cost"] >= np.linalg.norm(p.goal - p.start) - p.goal_radius
    assert rows[-1]["samples"] >= 500
