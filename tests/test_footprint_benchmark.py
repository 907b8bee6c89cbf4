"""benchmarks/footprint.py on one or two floors with tiny budgets (a few seconds): the report's
sections, no invalid path, consistent counts, CSV rows that parse; its dense sweep agrees with
the tests' own, its check clock leaves the tree alone, and native rows (a stand-in runner) are
re-checked. The full benchmark is never run here."""

from __future__ import annotations

import csv
import importlib.util
import sys
import types
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import derrt
from derrt.envs import floor
from derrt.footprint_checker import FootprintChecker
from tests.helpers import sweep_clear

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SECTIONS = ("## Success against samples (equal samples)",
            "## Valid moves, collision checks and their share of the time",
            "## Equal wall time (setup included)")


@pytest.fixture(scope="module")
def bench():
    """benchmarks/footprint.py as a module (it imports benchmarks/common.py by name)."""
    sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location("footprint_benchmark", BENCHMARKS / "footprint.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["footprint_benchmark"] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("footprint_benchmark", None)
    sys.path.remove(str(BENCHMARKS))


def table(lines: list[str], heading: str, first: int = 0) -> list[list[str]]:
    """The cells of the ``first``-th table after ``heading``."""
    i = lines.index(heading)
    tables, current = [], []
    for line in lines[i + 1:]:
        if line.startswith("## "):
            break
        if line.startswith("|"):
            current.append([c.strip() for c in line.strip("|").split("|")])
        elif current:
            tables.append(current)
            current = []
    if current:
        tables.append(current)
    return tables[first][2:]


def fraction(cell: str) -> tuple[int, int]:
    k, n = cell.split()[0].split("/")
    return int(k), int(n)


def test_the_report_has_its_sections_no_invalid_path_and_consistent_counts(bench, tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "RESULTS", tmp_path)
    args = ["--instances", "2", "--samples", "40,80", "--times", "0.05", "--jobs", "1"]
    monkeypatch.setattr(sys, "argv", [str(BENCHMARKS / "footprint.py"), *args])   # the stamp's command line
    assert bench.main() == 0
    text = (tmp_path / "footprint.md").read_text()
    lines = text.split("\n")
    assert lines[0].startswith("# ")
    assert lines[2].startswith("Produced by `python benchmarks/footprint.py --instances 2 --samples 40,80 "
                               "--times 0.05 --jobs 1`")
    for heading in SECTIONS:
        assert heading in lines
    assert "2 runs per planner and budget." in text
    shipped = "footprint_gru" in derrt.models.pretrained()
    assert ("DeRRT* footprint_gru skipped" in text) is not shipped
    planners = ["RRT*", "CueSteer"] + (["DeRRT* footprint_gru"] if shipped else [])
    # every run's final path, of a samples run and a time run each
    assert f"**Invalid paths: 0** by the dense sweep — derrt 0 of {4 * len(planners)} paths" in text
    success = table(lines, SECTIONS[0])
    assert [r[0] for r in success] == planners
    for row in success:
        counts = [fraction(c) for c in row[1:]]
        assert all(n == 2 and 0 <= k <= n for k, n in counts)
        assert [k for k, _ in counts] == sorted(k for k, _ in counts)    # a run solved at 40 is solved at 80
    for row in table(lines, SECTIONS[2]):
        k, n = fraction(row[2])
        assert row[0] == "0.05 s" and n == 2 and 0 <= k <= n
    checks = table(lines, SECTIONS[1], first=1)
    assert [r[0] for r in checks] == planners
    for row in checks:
        assert float(row[1].split()[0]) >= 1.0                       # at least the motion of each iteration
        assert float(row[2].split()[0]) > float(row[1].split()[0])   # several placed poses per check
        assert row[6].endswith(" %") and 0.0 < float(row[6].split()[0]) <= 100.0   # the collision share

    with open(tmp_path / "footprint.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(planners) * 2 * (2 + 1)                 # per run: two checkpoints and a time run
    for field in ("planner", "instance", "budget", "amount", "solved", "cost", "time_s", "samples", "first_time_s",
                  "valid", "valid_move_fraction", "collision_checks"):
        assert field in rows[0]
    for r in rows:
        assert r["planner"] in planners and r["budget"] in ("samples", "time") and int(r["instance"]) in (0, 1)
        # (a time run may spend its 0.05 s on setup, the cue's field, on a busy machine: 0 samples)
        assert int(r["solved"]) in (0, 1) and float(r["time_s"]) > 0
        assert int(r["samples"]) >= (1 if r["budget"] == "samples" else 0)
        assert (r["cost"] != "") == bool(int(r["solved"]))
        if r["budget"] == "samples":
            assert int(r["samples"]) == int(float(r["amount"]))
            assert 0.0 <= float(r["valid_move_fraction"]) <= 1.0
        if r["valid"] != "":                                          # the rows whose path was checked
            assert int(r["valid"]) == 1 and int(r["collision_checks"]) >= int(r["samples"])
    checked = [r for r in rows if r["valid"] != ""]
    assert len(checked) == len(planners) * 2 * 2                     # every run's final path


def test_the_dense_sweep_agrees_with_the_tests_own(bench):
    sc = floor("test", 1)
    p = sc.problem
    r = derrt.plan(p, max_samples=300, seed=1, step_size=sc.step_size)
    assert len(r.path) >= 2 and bench.check_path(p, r.path, r.solved) == ""
    rng = np.random.default_rng(0)
    for _ in range(6):
        q = r.path.copy()
        q[1:, 2] += rng.uniform(-1.5, 1.5, len(q) - 1)                  # turned: some of these hit a wall
        assert bench.sweep_clear(p, q) == sweep_clear(p, q)
    through = np.array([p.start, p.goal])                               # straight through the walls
    assert not sweep_clear(p, through) and bench.check_path(p, through, True) == "sweep"
    far = r.path.copy()
    far[0, 0] += 0.01
    assert bench.check_path(p, far, False) == "start"
    assert bench.check_path(p, r.path, True) == "goal"                  # not solved: its end misses the goal


def test_the_check_clock_leaves_the_tree_as_it_was_and_undoes_itself(bench):
    sc = floor("test", 0)
    plain = derrt.plan(sc.problem, max_samples=200, seed=3, step_size=sc.step_size, steer=derrt.CueSteer())
    with bench.timed_checks() as clock:
        timed = derrt.plan(sc.problem, max_samples=200, seed=3, step_size=sc.step_size, steer=derrt.CueSteer())
    assert all(name not in vars(FootprintChecker) for name in bench.CHECKS)
    np.testing.assert_array_equal(plain.tree.nodes, timed.tree.nodes)
    np.testing.assert_array_equal(plain.path, timed.path)
    assert plain.stats.collision_checks == timed.stats.collision_checks
    assert 0 < clock.calls <= timed.stats.collision_checks < clock.poses and 0 < clock.seconds


@dataclass(frozen=True)
class FakeRun:
    instance: int
    planner: str
    budget: str
    amount: float
    seed: int


def test_native_rows_are_checked_by_the_sweep_and_a_missing_runner_is_a_note(bench, monkeypatch):
    def run_native(problems, steps, runs, jobs=1):
        out = []
        for i, r in enumerate(runs):
            p = problems[r.instance]
            if r.planner == "BITstar":     # claims a solution straight through the walls
                out.append({"run": i, "solved": 1, "cost": 1.0, "time_s": 0.01, "samples": None,
                            "first_time_s": 0.005, "path": np.array([p.start, p.goal]), "valid": 1})
            else:
                out.append({"run": i, "solved": 0, "cost": None, "time_s": float(r.amount) if r.budget == "time"
                            else 0.01, "samples": 100, "first_time_s": None, "path": None, "valid": 1,
                            "checks": 150})
        return out

    fake = types.SimpleNamespace(Run=FakeRun, build=lambda: None, run_native=run_native)
    monkeypatch.setitem(sys.modules, "ompl_footprint", fake)
    lines, rows, notes = bench.benchmark(1, 1, (30,), (0.05,), jobs=1, native=True)
    text = "\n".join(lines)
    assert not any("native" in n for n in notes)
    assert "derrt 0 of" in text and "native 1 (1 sweep) of 1 claimed solutions" in text
    native = [r for r in rows if r["planner"].startswith("OMPL ")]
    assert {r["planner"] for r in native} == {f"OMPL {n}" for n in bench.NATIVE}
    assert sum(r["solved"] for r in native) == 0                        # the invalid one counts unsolved
    assert [r for r in native if r["budget"] == "samples"][0]["planner"] == "OMPL RRTstar"
    assert "| 0.05 s | OMPL KPIECE1 | 0/1" in text and "| OMPL RRTstar | 0/1" in text

    monkeypatch.setitem(sys.modules, "ompl_footprint", None)           # the module missing: a note, no rows
    lines, rows, notes = bench.benchmark(1, 1, (30,), (0.05,), jobs=1, native=True)
    assert any(n.startswith("native OMPL rows skipped") for n in notes)
    assert not [r for r in rows if r["planner"].startswith("OMPL ")]
    assert "native OMPL rows skipped" in "\n".join(lines)


def test_held_out_map_files_are_pose_queries_for_the_default_body(bench, tmp_path, monkeypatch):
    """``--maps``: the same report on pose queries on map files (here the shipped office), its own file."""
    office = str(Path(derrt.__file__).parent / "sample_maps" / "office.yaml")
    sc = bench.scenario(2, office)
    p = sc.problem
    assert p.turns and p.footprint == floor("test", 0).problem.footprint and sc.step_size == 0.5
    assert FootprintChecker(p.world, p.footprint).states_valid(np.array([p.start, p.goal])).all()
    lo, hi = bench.MAP_DISTANCE
    assert lo <= np.hypot(*(p.goal[:2] - p.start[:2])) <= hi
    monkeypatch.setattr(bench, "RESULTS", tmp_path)
    args = ["--maps", office, "--instances", "1", "--samples", "40", "--times", "0.05", "--jobs", "1"]
    monkeypatch.setattr(sys, "argv", [str(BENCHMARKS / "footprint.py"), *args])
    assert bench.main() == 0
    text = (tmp_path / "footprint_maps.md").read_text()
    assert "Held-out map files" in text and "**Invalid paths: 0**" in text
