"""benchmarks/ompl_log.py writes what OMPL's benchmark-log reader expects.

The reader below checks each line where OMPL's ``readBenchmarkLog``
(ompl_benchmark_statistics.py) looks: the token it reads and the tokens it requires.
(The real reader, run on a log from ``benchmarks/classical.py --ompl-log``, is in
docs/benchmarks.md; OMPL is not a dependency, so CI cannot run it.)
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

SPEC = importlib.util.spec_from_file_location(
    "ompl_log", Path(__file__).resolve().parents[1] / "benchmarks" / "ompl_log.py")
ompl_log = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(ompl_log)


def token(line: str, index: int, required: dict[int, str]) -> str:
    tokens = line.split()
    for i, expected in required.items():
        assert tokens[i] == expected, f"{line!r}: token {i} is not {expected!r}"
    return tokens[index]


def read(path: Path) -> dict:
    lines = iter(path.read_text().split("\n"))
    nxt = lambda: next(lines)  # noqa: E731
    out = {"version": token(nxt(), -1, {1: "version"}), "experiment": token(nxt(), -1, {0: "Experiment"})}
    token(nxt(), -1, {0: "Running"})
    assert nxt().startswith("Starting")
    assert nxt().startswith("<<<|")
    while not nxt().startswith("|>>>"):
        pass
    token(nxt(), 0, {-2: "random", -1: "seed"})
    out["time limit"] = float(token(nxt(), 0, {-3: "seconds", -2: "per", -1: "run"}))
    token(nxt(), 0, {-3: "MB", -2: "per", -1: "run"})
    out["runs per planner"] = int(token(nxt(), 0, {-3: "runs", -2: "per", -1: "planner"}))
    float(token(nxt(), 0, {-3: "collect", -2: "the", -1: "data"}))
    assert int(token(nxt(), 0, {-2: "enum"})) == 0
    planners = {}
    for _ in range(int(token(nxt(), 0, {-1: "planners"}))):
        name = nxt()
        for _ in range(int(nxt().split()[0])):
            nxt()
        props = ["_".join(nxt().split()[:-1]) for _ in range(int(nxt().split()[0]))]
        runs = []
        for _ in range(int(nxt().split()[0])):
            values = nxt().split("; ")[:-1]
            assert len(values) == len(props)
            runs.append({p: (None if v in ("", "nan", "inf") else float(v)) for p, v in zip(props, values)})
        line = nxt().strip()
        if line != ".":    # planner progress data, then a closing line
            progress_props = ["_".join(nxt().split()[:-1]) for _ in range(int(line.split()[0]))]
            assert int(nxt().split()[0]) == len(runs)
            for run in runs:
                series = nxt().split(";")[:-1]
                run["progress"] = [[None if v in ("", "nan", "inf") else float(v)
                                    for v in point.split(",")[:-1]] for point in series]
                assert all(len(point) == len(progress_props) for point in run["progress"])
            nxt()
        planners[name] = runs
    out["planners"] = planners
    return out


def test_a_log_reads_back_as_ompl_reads_it(tmp_path):
    rows = {"RRT*": [{"time_s": 0.5, "solved": 1, "cost": 95.25, "samples": 4000},
                     {"time_s": 0.25, "solved": 0, "cost": None, "samples": 2000}],
            "DeRRT*/GRU + informed": [{"time_s": 0.75, "solved": 1, "cost": math.inf, "samples": 3000},
                                      {"time_s": 0.5, "solved": 1, "cost": 80.0, "samples": ""}],
            "OMPL BITstar": [{"time_s": 0.5, "solved": 1, "cost": 90.0, "samples": None}] * 2}
    path = ompl_log.write_log(tmp_path / "x.log", "bug trap 0.5 s", rows, seconds_per_run=0.5, total_seconds=12.0,
                              setup="two lines\nof protocol")
    log = read(path)
    assert log["experiment"] == "bug_trap_0.5_s" and log["time limit"] == 0.5 and log["runs per planner"] == 2
    assert list(log["planners"]) == ["derrt_RRTstar", "derrt_DeRRTstar_GRU_plus_informed", "geometric_BITstar"]
    rrt = log["planners"]["derrt_RRTstar"]
    assert rrt[0] == {"time": 0.5, "solved": 1.0, "approximate_solution": 0.0, "solution_length": 95.25,
                      "iterations": 4000.0}
    assert rrt[1]["solution_length"] is None and rrt[1]["solved"] == 0.0
    derrt_runs = log["planners"]["derrt_DeRRTstar_GRU_plus_informed"]
    assert derrt_runs[0]["solution_length"] is None and derrt_runs[1]["iterations"] is None


def test_progress_data_reads_back(tmp_path):
    rows = {"RRT*": [{"time_s": 0.9, "solved": 1, "cost": 83.0, "samples": 10000,
                      "progress": [(0.1, math.inf, 1000), (0.45, 99.5, 5000), (0.9, 83.0, 10000)]},
                     {"time_s": 0.8, "solved": 0, "cost": None, "samples": 10000,
                      "progress": [(0.1, math.inf, 1000), (0.8, math.inf, 10000)]}]}
    log = read(ompl_log.write_log(tmp_path / "p.log", "bug trap", rows, seconds_per_run=0, total_seconds=1,
                                  setup="x"))
    runs = log["planners"]["derrt_RRTstar"]
    assert runs[0]["progress"] == [[0.1, None, 1000.0], [0.45, 99.5, 5000.0], [0.9, 83.0, 10000.0]]
    assert runs[1]["progress"] == [[0.1, None, 1000.0], [0.8, None, 10000.0]]


def test_results_csvs_convert(tmp_path):
    import csv

    def write(name, rows):
        path = tmp_path / name
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        return path

    trap = write("bug_trap.csv", [
        {"planner": p, "instance": i, "solved": int(i == 0), "time_s": 0.9, "cost@1000": "",
         "time@1000": 0.1, "cost@2000": 95.5 if i == 0 else "", "time@2000": 0.2}
        for p in ("RRT*", "DeRRT*/GRU") for i in (1, 0)])
    (path,) = ompl_log.convert(trap, tmp_path / "logs" / "trap.log")
    log = read(path)
    first = log["planners"]["derrt_DeRRTstar_GRU"][0]                 # sorted by instance: instance 0
    assert first["solution_length"] == 95.5 and first["iterations"] == 2000 and first["time"] == 0.2
    assert first["progress"] == [[0.1, None, 1000.0], [0.2, 95.5, 2000.0]]
    classical = write("classical.csv", [
        {"family": f, "instance": i, "planner": "RRT*", "budget": b, "amount": a, "solved": 1, "cost": 50.0,
         "time_s": 0.1, "samples": 600}
        for f in ("narrow passage", "maps") for b, a in (("samples", 600), ("time", 0.1)) for i in range(3)])
    paths = ompl_log.convert(classical, tmp_path / "c.log")
    assert [p.name for p in paths] == ["c_narrow_passage_600_samples.log", "c_narrow_passage_0.1_s.log",
                                       "c_maps_600_samples.log", "c_maps_0.1_s.log"]
    assert read(paths[1])["time limit"] == 0.1 and read(paths[1])["runs per planner"] == 3


@pytest.mark.parametrize("label, name", [("RRT*", "derrt_RRTstar"),
                                         ("DeRRT*/HMM (paper)", "derrt_DeRRTstar_HMM_paper"),
                                         ("OMPL InformedRRTstar", "geometric_InformedRRTstar")])
def test_planner_names_are_identifiers(label, name):
    assert ompl_log.planner_name(label) == name
