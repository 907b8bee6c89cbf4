"""derrt's RRT*, Informed RRT* and DeRRT* beside the classical planners users compare with.

On the same instances, at equal samples and at equal wall-clock time:
- derrt: RRT*, Informed RRT* (``plan(informed=True)``), DeRRT* (the family's shipped
  model at its carried settings) and DeRRT* with informed sampling;
- OMPL (optional, ``--ompl-python PY``: a Python with OMPL's bindings and shapely, never
  a dependency of derrt): RRT*, Informed RRT*, BIT* and RRT-Connect, run by
  ``benchmarks/ompl_runner.py`` with the same geometry, range and goal region. BIT*
  and RRT-Connect have no one-sample iteration, so they run at equal time only;
  RRT-Connect stops at its first path.

Families (fixed seeds; planner seed = instance number):
- ``narrow passage``: test instances 0..n-1 of Table I, step 6, 600 samples / 0.1 s,
  model ``narrow_passage_gru``;
- ``bug trap``: test instances 0..n-1, step 4, 4,000 samples / 0.5 s, model ``bug_trap_gru``;
- ``maps`` (**validation**, not test): 4 queries on each of the 8 MovingAI mazes of
  ``common.DEV_MAPS`` (start and goal uniform among free cell centres, 64 to 128 units
  apart, seed 0), step 4, 20,000 samples / 1.5 s, model ``occupancy_gru`` (trained on
  procedural maps only; ``benchmarks/maps.py`` has the fuller comparison on these maps).

Every derrt run plans in this process's workers (joblib, ``--jobs``); OMPL runs in
``--jobs`` subprocesses at the same time as nothing else, so each side has the same
cores. Times are wall-clock times of the planning loop (derrt's ``Stats.time_s``,
OMPL's ``solve``), setup excluded on both sides.

    python benchmarks/classical.py                                   # derrt's planners only
    python benchmarks/classical.py --ompl-python /tmp/ompl/bin/python
    python benchmarks/classical.py --quick                           # a few instances each
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from common import (
    DEV_MAPS,
    add_run_options,
    fmt,
    mean_ci,
    parallel,
    save_rows,
    shipped,
    use_scheduler,
    wilson,
    write_report,
)

import derrt
from derrt.envs import bug_trap, narrow_passage

RESULTS = Path(__file__).resolve().parent / "results"
MAPS = DEV_MAPS
RUNNER = Path(__file__).resolve().parent / "ompl_runner.py"
#: family: (instances, step, samples, seconds, model)
FAMILIES = {"narrow passage": (50, 6.0, 600, 0.1, "narrow_passage_gru"),
            "bug trap": (30, 4.0, 4000, 0.5, "bug_trap_gru"),
            "maps": (32, 4.0, 20000, 1.5, "occupancy_gru")}
DERRT = ("RRT*", "Informed RRT*", "DeRRT*", "DeRRT* + informed")
OMPL = ("RRTstar", "InformedRRTstar", "BITstar", "RRTConnect")
QUERIES_PER_MAP = 4


def map_queries(n: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``n`` queries on the development maps: (map file, start, goal), fixed seed."""
    files = sorted(MAPS.glob("*.map"))
    if not files:
        raise SystemExit(f"no development maps in {MAPS}")
    rng = np.random.default_rng(0)
    out = []
    for path in files:
        free = np.argwhere(~derrt.World.load(path).occupancy(1.0))[:, ::-1] + 0.5   # (x, y) cell centres
        for _ in range(QUERIES_PER_MAP):
            while True:
                s, g = free[rng.integers(len(free))], free[rng.integers(len(free))]
                if 64.0 <= np.linalg.norm(g - s) <= 128.0:
                    break
            out.append((str(path), s, g))
    return out[:n]


_worlds: dict[str, derrt.World] = {}


def problem(family: str, i: int, queries) -> derrt.Problem:
    if family == "narrow passage":
        return narrow_passage("test", i).problem
    if family == "bug trap":
        return bug_trap("test", i).problem
    path, s, g = queries[i]
    if path not in _worlds:   # one world per map and process: FCL's scene is built once
        _worlds[path] = derrt.World.load(path)
    return derrt.Problem(_worlds[path], s, g, goal_radius=2.0)


def run_derrt(family: str, i: int, planner: str, budget: str, queries) -> dict:
    _, step, samples, seconds, model = FAMILIES[family]
    p = problem(family, i, queries)
    kwargs = {"seed": i, "step_size": step, "informed": "informed" in planner.lower()}
    if planner.startswith("DeRRT*"):
        kwargs["model"] = shipped(model)
        kwargs.pop("step_size")            # the model's own step
    if budget == "samples":
        r = derrt.plan(p, max_samples=samples, **kwargs)
    else:
        r = derrt.plan(p, max_samples=10_000_000, time_limit=seconds, **kwargs)
    return {"family": family, "instance": i, "planner": planner, "budget": budget,
            "amount": samples if budget == "samples" else seconds, "solved": int(r.solved),
            "cost": r.cost if r.solved else None, "time_s": r.stats.time_s, "samples": r.stats.samples}


def run_ompl(python: str, families: dict, queries, jobs: int) -> list[dict]:
    instances, runs = [], []
    for family, n in families.items():
        _, step, samples, seconds, _ = FAMILIES[family]
        for i in range(n):
            p = problem(family, i, queries)
            instances.append({"family": family, "id": i, "bounds": p.world.bounds.tolist(),
                              "obstacles": p.world.to_dict()["obstacles"], "start": p.start.tolist(),
                              "goal": p.goal.tolist(), "goal_radius": p.goal_radius,
                              "robot_radius": p.robot_radius, "step": step, "seed": i})
            for planner in OMPL:
                if planner in ("RRTstar", "InformedRRTstar"):
                    runs.append({"instance": len(instances) - 1, "planner": planner, "budget": "samples",
                                 "amount": samples})
                runs.append({"instance": len(instances) - 1, "planner": planner, "budget": "time",
                             "amount": seconds})
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        procs = []
        for w in range(jobs):
            job, out = Path(tmp) / f"jobs{w}.json", Path(tmp) / f"rows{w}.json"
            job.write_text(json.dumps({"instances": instances, "runs": runs[w::jobs]}))
            procs.append((subprocess.Popen([python, str(RUNNER), str(job), str(out)]), out))
        for proc, out in procs:
            if proc.wait() != 0:
                raise SystemExit(f"the OMPL runner failed (exit {proc.returncode})")
            rows.extend(json.loads(out.read_text()))
    return rows


def table(rows: list[dict], family: str, budget: str) -> list[str]:
    """Per planner: solved (95% Wilson), mean cost on the instances every planner solved."""
    rs = [r for r in rows if r["family"] == family and r["budget"] == budget]
    planners = list(dict.fromkeys(r["planner"] for r in rs))
    by = {p: {r["instance"]: r for r in rs if r["planner"] == p} for p in planners}
    n = len(next(iter(by.values())))
    common = [i for i in range(n) if all(by[p].get(i, {}).get("solved") for p in planners
                                         if p != "OMPL RRTConnect")]
    amount = rs[0]["amount"]
    what = f"{amount:,} samples" if budget == "samples" else f"{amount:g} s"
    lines = [f"**{family}, {what}** ({n} instances; cost on the {len(common)} that every optimising "
             "planner solved, mean ± 95% t-interval):", "",
             "| planner | solved | cost (all solved by each) | cost (common) | median time | median samples |",
             "|---|---:|---:|---:|---:|---:|"]
    for p in planners:
        runs = [by[p][i] for i in range(n) if i in by[p]]
        k = sum(r["solved"] for r in runs)
        lo, hi = wilson(k, len(runs))
        solved_costs = [r["cost"] for r in runs if r["solved"]]
        common_costs = [by[p][i]["cost"] for i in common if by[p][i]["solved"]]
        samples = [r["samples"] for r in runs if r["samples"] is not None]
        lines.append(f"| {p} | {k}/{len(runs)} ({100 * lo:.0f}–{100 * hi:.0f}%) | {fmt(*mean_ci(solved_costs))} "
                     f"| {fmt(*mean_ci(common_costs)) if p != 'OMPL RRTConnect' else '—'} "
                     f"| {1000 * float(np.median([r['time_s'] for r in runs])):.0f} ms "
                     f"| {int(np.median(samples)) if samples else '—'} |")
    return lines + [""]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ompl-python", help="a Python with OMPL's bindings and shapely, to run OMPL's planners too")
    ap.add_argument("--quick", action="store_true", help="4 instances per family")
    ap.add_argument("--families", default=",".join(FAMILIES), help="comma-separated subset of the families")
    ap.add_argument("--jobs", type=int, default=2)
    add_run_options(ap)
    args = ap.parse_args()
    use_scheduler(args.scheduler)
    families = {f: (4 if args.quick else FAMILIES[f][0]) for f in args.families.split(",")}
    unknown = [f for f in families if f not in FAMILIES]
    if unknown:
        raise SystemExit(f"unknown families {unknown}; known: {', '.join(FAMILIES)}")
    queries = map_queries(families["maps"]) if "maps" in families else []
    t0 = time.perf_counter()
    calls = [(f, i, p, b, queries) for f, n in families.items() for b in ("samples", "time") for p in DERRT
             for i in range(n)]
    rows = parallel(run_derrt, calls, args.jobs, "classical (derrt)")
    if args.ompl_python:
        rows += run_ompl(args.ompl_python, families, queries, args.jobs)
    elapsed = time.perf_counter() - t0
    suffix = "_quick" if args.quick else ""
    RESULTS.mkdir(exist_ok=True)
    save_rows(RESULTS / f"classical{suffix}.csv", rows, args.ompl_log, elapsed)
    cmd = "python benchmarks/classical.py" + (" --quick" if args.quick else "") + \
        (" --ompl-python PY" if args.ompl_python else "")
    lines = ["# derrt's planners beside the classical ones", "",
             f"`{cmd}` ({elapsed:.0f} s, {args.jobs} processes). Maps are the development set "
             "(validation), the other families test instances.", ""]
    for family in families:
        for budget in ("samples", "time"):
            lines += table(rows, family, budget)
    write_report(RESULTS / f"classical{suffix}.md", lines)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
