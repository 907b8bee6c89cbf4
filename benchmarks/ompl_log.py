"""Benchmark runs in OMPL's benchmark log format, for ``ompl_benchmark_statistics.py`` and Planner Arena.

One log file holds one *experiment* (OMPL's word for a problem run many times). Our
benchmarks draw a fresh instance per run from a family (the same instances for every
planner), so an experiment here is one family at one budget, and run ``i`` of every
planner is instance ``i``. The format is the one OMPL's ``Benchmark::saveResultsToStream``
writes and its ``readBenchmarkLog`` reads:

    derrt version 0.1.0
    Experiment bug_trap_4000_samples
    Running on HOST
    Starting at DATE
    <<<|
    (free text: the protocol)
    |>>>
    0 is the random seed
    0.5 seconds per run
    0 MB per run
    100 runs per planner
    439.2 seconds spent to collect the data
    0 enum types
    2 planners
    derrt_RRTstar
    0 common properties
    4 properties for each run
    time REAL
    ...
    100 runs
    0.52; 1; 95.3; ...;
    .

Values are separated by ``"; "`` with one after the last; a missing value (an
unsolved run's length) is written ``inf``, which the reader stores as NULL. A row with
``progress`` (a list of ``(time, best cost, iterations)`` as the run went on) adds
OMPL's planner progress data, from which Planner Arena draws cost against time:
after the runs, ``3 progress properties for each run``, their names, ``N runs`` and
one line per run of ``t,c,i,;t,c,i,;...``.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import math
import platform
import sys
from pathlib import Path

#: The run properties written, in order: (OMPL's name, SQL type, our row key).
PROPERTIES = (("time", "REAL", "time_s"),
              ("solved", "BOOLEAN", "solved"),
              ("approximate solution", "BOOLEAN", None),
              ("solution length", "REAL", "cost"),
              ("iterations", "INTEGER", "samples"))
#: The progress properties written for rows with ``progress``.
PROGRESS = (("time", "REAL"), ("best cost", "REAL"), ("iterations", "INTEGER"))


def planner_name(name: str) -> str:
    """A planner's label as an OMPL-style identifier: ``DeRRT*/GRU`` -> ``derrt_DeRRTstar_GRU``."""
    if name.startswith("OMPL "):
        base, prefix = name[len("OMPL "):], "geometric_"
    else:
        base, prefix = name, "derrt_"
    clean = base.replace("*", "star").replace("+", "plus")
    return prefix + "_".join("".join(c if c.isalnum() else " " for c in clean).split())


def _value(row: dict, key: str | None, sql: str) -> str:
    if key is None:                       # DeRRT* and RRT* report an exact path or none
        return "0"
    return _format(row.get(key), sql)


def _format(v, sql: str) -> str:
    """A value (a number, or its text from a CSV) as the log writes it; missing: ``inf``."""
    if v is None or v == "" or not math.isfinite(float(v)):
        return "inf"
    if sql == "BOOLEAN":
        return "1" if float(v) else "0"
    if sql == "INTEGER":
        return str(int(float(v)))
    return repr(float(v))


def write_log(path: str | Path, experiment: str, runs: dict[str, list[dict]], *, seconds_per_run: float,
              total_seconds: float, setup: str, version: str = "0.1.0") -> Path:
    """Write ``runs`` (planner label -> rows with ``time_s``, ``solved``, ``cost``, ``samples``)
    as one OMPL benchmark experiment; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    counts = {len(rows) for rows in runs.values()}
    lines = [f"derrt version {version}",
             f"Experiment {'_'.join(experiment.split())}",
             f"Running on {'_'.join(platform.node().split()) or 'localhost'}",
             f"Starting at {datetime.datetime.now().strftime('%Y-%m-%d %H:%M:%S')}",
             "<<<|", *setup.strip().splitlines(), "|>>>",
             "0 is the random seed",
             f"{seconds_per_run:g} seconds per run",
             "0 MB per run",
             *([f"{counts.pop()} runs per planner"] if len(counts) == 1 else []),
             f"{total_seconds:.3f} seconds spent to collect the data",
             "0 enum types",
             f"{len(runs)} planners"]
    for name, rows in runs.items():
        lines += [planner_name(name), "0 common properties", f"{len(PROPERTIES)} properties for each run"]
        lines += [f"{prop} {sql}" for prop, sql, _ in PROPERTIES]
        lines.append(f"{len(rows)} runs")
        lines += ["".join(_value(r, key, sql) + "; " for _, sql, key in PROPERTIES) for r in rows]
        if any(r.get("progress") for r in rows):
            lines.append(f"{len(PROGRESS)} progress properties for each run")
            lines += [f"{prop} {sql}" for prop, sql in PROGRESS]
            lines.append(f"{len(rows)} runs")
            lines += ["".join(",".join(_format(v, sql) for v, (_, sql) in zip(point, PROGRESS)) + ",;"
                              for point in r.get("progress", ())) for r in rows]
        lines.append(".")
    path.write_text("\n".join(lines) + "\n")
    return path


def by_planner(rows: list[dict]) -> dict[str, list[dict]]:
    """Rows grouped by planner, in order of first appearance, each sorted by instance."""
    return {p: sorted((r for r in rows if r["planner"] == p), key=lambda r: int(r["instance"]))
            for p in dict.fromkeys(r["planner"] for r in rows)}


def convert(csv_path: str | Path, out: str | Path, total_seconds: float = 0.0) -> list[Path]:
    """Write the OMPL logs of one of our results CSVs, told apart by their columns:

    - ``classical.csv`` (``family``, ``budget``): one log per family and budget, named
      ``out``'s stem + ``_FAMILY_BUDGET.log``;
    - ``bug_trap.csv`` (``cost@B`` checkpoints): one log; every run's progress data are its
      checkpoints (time, best cost, samples), its result the last checkpoint's;
    - ``roundabout*.csv`` (``agents``, ``outcome``): one log per agent count, an episode a
      run (solved: reached the goal without a collision);
    - ``narrow_passage.csv``: one log, each planner's runs at its own sample budget.
    """
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{csv_path} holds no runs")
    out, name = Path(out), Path(csv_path).stem
    if "family" in rows[0] and "budget" in rows[0]:
        paths = []
        for family in dict.fromkeys(r["family"] for r in rows):
            for budget in ("samples", "time"):
                rs = [r for r in rows if r["family"] == family and r["budget"] == budget]
                if not rs:
                    continue
                amount = float(rs[0]["amount"])
                what = f"{amount:g}_samples" if budget == "samples" else f"{amount:g}_s"
                label = f"{'_'.join(family.split())}_{what}"
                setup = (f"derrt {csv_path}: family {family!r}, budget {what.replace('_', ' ')}; run i of every "
                         "planner is instance i (planner seed i).")
                paths.append(write_log(out.with_name(f"{out.stem}_{label}.log"), f"derrt_{label}", by_planner(rs),
                                       seconds_per_run=amount if budget == "time" else 0.0,
                                       total_seconds=total_seconds, setup=setup))
        return paths
    if "agents" in rows[0] and "outcome" in rows[0]:   # roundabout episodes: one log per agent count
        paths = []
        for n in dict.fromkeys(r["agents"] for r in rows):
            rs = [dict(r, solved=int(r["outcome"] == "success"), time_s=r["planning_time_s"],
                       cost=r["length"] if r["outcome"] == "success" else None) for r in rows if r["agents"] == n]
            setup = (f"derrt {csv_path}: roundabout episodes with {n} agents; run i of every planner is "
                     "episode i; solved: reached the goal without a collision; time: planning time over the "
                     "episode; solution length: the path driven; iterations: samples over the episode.")
            paths.append(write_log(out.with_name(f"{out.stem}_{n}_agents.log"), f"derrt_{name}_{n}_agents",
                                   by_planner(rs), seconds_per_run=0.0, total_seconds=total_seconds, setup=setup))
        return paths
    budgets = sorted(int(k[5:]) for k in rows[0] if k.startswith("cost@"))
    if budgets:
        last = budgets[-1]
        for r in rows:
            r["progress"] = [(r[f"time@{b}"], r[f"cost@{b}"], b) for b in budgets]
            r.update(cost=r[f"cost@{last}"], samples=last, time_s=r[f"time@{last}"])
        setup = (f"derrt {csv_path}: run i of every planner is instance i (planner seed i), "
                 f"{last} samples, progress at {', '.join(map(str, budgets))} samples.")
    else:
        setup = (f"derrt {csv_path}: run i of every planner is instance i (planner seed i), "
                 "at its own sample budget.")
    return [write_log(out, f"derrt_{name}", by_planner(rows), seconds_per_run=0.0, total_seconds=total_seconds,
                      setup=setup)]


def main() -> int:
    ap = argparse.ArgumentParser(description="Convert a derrt benchmark CSV to OMPL benchmark logs.")
    ap.add_argument("csv", help="benchmarks/results/{narrow_passage,bug_trap,roundabout,classical}.csv")
    ap.add_argument("out", help="the log file (classical.csv: the stem of one log per family and budget)")
    args = ap.parse_args()
    for path in convert(args.csv, args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
