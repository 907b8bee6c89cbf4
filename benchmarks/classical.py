"""derrt's RRT*, Informed RRT* and DeRRT* beside the classical planners users compare with.

On the same instances, at equal samples and at equal wall-clock time:
- derrt: RRT*, Informed RRT* (``plan(informed=True)``), DeRRT* (the family's shipped
  model at its carried settings) and DeRRT* with informed sampling;
- OMPL at native speed (optional, ``--native``; never a dependency of derrt): RRT*,
  Informed RRT*, BIT* and RRT-Connect, run by ``benchmarks/ompl_native.py`` (C++ against
  the system's OMPL, ``apt-get install libompl-dev cmake g++``) with derrt's exact
  geometry, range and goal region, every solution path checked by derrt's checker. BIT*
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

derrt runs in this process's workers (joblib, ``--jobs``), then OMPL in ``--jobs``
processes, each side with the same cores to itself. Times are wall-clock from the
call, setup included, on both sides (derrt's ``time_limit`` covers its setup; the
native runner's clock starts before OMPL's setup).

    python benchmarks/classical.py                 # derrt's planners only
    python benchmarks/classical.py --native        # and OMPL's, natively
    python benchmarks/classical.py --quick         # a few instances each
"""

from __future__ import annotations

import argparse
import sys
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
            "cost": r.cost if r.solved else None, "time_s": r.stats.time_s + r.stats.setup_time_s,
            "samples": r.stats.samples, "first_time_s": r.stats.first_solution_time}


def run_native(families: dict, queries, jobs: int) -> list[dict]:
    """OMPL's planners on every family's instances, natively, ``jobs`` processes at once."""
    import ompl_native

    problems, steps, runs, where = [], [], [], []
    for family, n in families.items():
        _, step, samples, seconds, _ = FAMILIES[family]
        for i in range(n):
            problems.append(problem(family, i, queries))
            steps.append(step)
            k = len(problems) - 1
            for planner in OMPL:
                if planner in ompl_native.PER_SAMPLE:
                    runs.append(ompl_native.Run(k, planner, "samples", samples, i))
                    where.append((family, i))
                runs.append(ompl_native.Run(k, planner, "time", seconds, i))
                where.append((family, i))
    rows = ompl_native.run_native(problems, steps, runs, jobs)
    return [ompl_native.native_row(row, r, family, i) for row, r, (family, i) in zip(rows, runs, where)]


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
             "| planner | solved | cost (all solved by each) | cost (common) | first solution, median [IQR] | "
             "median time | median samples |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for p in planners:
        runs = [by[p][i] for i in range(n) if i in by[p]]
        k = sum(r["solved"] for r in runs)
        lo, hi = wilson(k, len(runs))
        solved_costs = [r["cost"] for r in runs if r["solved"]]
        common_costs = [by[p][i]["cost"] for i in common if by[p][i]["solved"]]
        samples = [r["samples"] for r in runs if r["samples"] is not None]
        firsts = [1000 * r["first_time_s"] for r in runs if r["solved"] and r.get("first_time_s") is not None]
        first = f"{np.median(firsts):.1f} ms [{np.percentile(firsts, 25):.1f}–{np.percentile(firsts, 75):.1f}]" \
            if firsts else "—"
        lines.append(f"| {p} | {k}/{len(runs)} ({100 * lo:.0f}–{100 * hi:.0f}%) | {fmt(*mean_ci(solved_costs))} "
                     f"| {fmt(*mean_ci(common_costs)) if p != 'OMPL RRTConnect' else '—'} | {first} "
                     f"| {1000 * float(np.median([r['time_s'] for r in runs])):.0f} ms "
                     f"| {int(np.median(samples)) if samples else '—'} |")
    return lines + [""]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--native", action="store_true", help="also run OMPL's planners natively (needs libompl-dev)")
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
    if args.native:
        rows += run_native(families, queries, args.jobs)
    elapsed = time.perf_counter() - t0
    suffix = "_quick" if args.quick else ""
    RESULTS.mkdir(exist_ok=True)
    cmd = "python benchmarks/classical.py" + (" --quick" if args.quick else "") + \
        (" --native" if args.native else "")
    lines = ["# derrt's planners beside the classical ones", "",
             f"`{cmd}` ({elapsed:.0f} s, {args.jobs} processes). Maps are the development set "
             "(validation), the other families test instances.", ""]
    for family in families:
        for budget in ("samples", "time"):
            lines += table(rows, family, budget)
    write_report(RESULTS / f"classical{suffix}.md", lines)
    save_rows(RESULTS / f"classical{suffix}.csv", rows, args.ompl_log, elapsed)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
