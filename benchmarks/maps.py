"""DeRRT* with the general occupancy model (``occupancy_gru``) on maps it was not trained on.

Three families, fixed seeds (planner seed = query number):
- ``dev maps`` (**validation**, never training or tuning): the 8 MovingAI mazes of
  ``common.DEV_MAPS`` (512 x 512, corridors 4-32 cells), 8 queries on each -- query i on
  map i % 8 in sorted order, start and goal free cell centres 30-100 units apart in one
  4-connected free region (``derrt.envs.map_files.MapQueries``, the procedural maps'
  range, stream ``val``);
- ``procedural test``: test instances 0..n-1 of the procedural generator the model was
  trained on (``derrt.envs.occupancy_map``; disjoint from its train and val streams);
- ``--sweep``: val instances of the same generator, where the model's carried settings
  (k, classic weight) are chosen at equal wall-clock time.

Planners: RRT* at its default step (0.2 x the map's diagonal) and at the model's step
(4 units) -- the target compares DeRRT* with the better of the two -- and DeRRT* with the
model at its carried settings (its own step), each at equal wall-clock time (``--seconds``)
and at equal samples (``--samples``). Costs are compared on the queries both planners
solve, paired, with 95% t-intervals; solved counts carry 95% Wilson intervals.

    python benchmarks/maps.py                 # dev maps and procedural test (about 10 min on 2 cores)
    python benchmarks/maps.py --sweep         # the val sweep behind occupancy_gru's settings
    python benchmarks/maps.py --quick         # a few queries each
"""

from __future__ import annotations

import argparse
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
from derrt.envs import occupancy_map
from derrt.envs.map_files import MapQueries
from derrt.envs.occupancy import DISTANCE, STEP_SIZE

RESULTS = Path(__file__).resolve().parent / "results"
MAPS = DEV_MAPS
PLANNERS = ("RRT* (default step)", f"RRT* (step {STEP_SIZE:g})", "DeRRT*")
#: family: (queries, seconds, samples)
FAMILIES = {"dev maps": (64, 1.5, 20_000), "procedural test": (60, 0.5, 4_000)}
SWEEP = {"instances": 60, "seconds": 0.5, "ks": (10, 20, 40, 80), "weights": (0.0, 0.2, 0.5, 0.8)}

def problem(family: str, i: int) -> derrt.Problem:
    if family == "dev maps":
        return MapQueries(MAPS, distance=DISTANCE, step_size=STEP_SIZE)("val", i).problem   # maps load once
    return occupancy_map("val" if family == "procedural val" else "test", i).problem


def run(family: str, i: int, planner: str, budget: str, amount: float, model: str,
        overrides: dict | None = None) -> dict:
    p = problem(family, i)
    kwargs: dict = {"seed": i}
    if planner.startswith("DeRRT*"):
        kwargs["model"] = shipped(model)
        kwargs.update(overrides or {})
    elif "default" not in planner:
        kwargs["step_size"] = STEP_SIZE
    if budget == "samples":
        r = derrt.plan(p, max_samples=int(amount), **kwargs)
    else:
        r = derrt.plan(p, max_samples=10_000_000, time_limit=amount, **kwargs)
    return {"family": family, "instance": i, "planner": planner, "budget": budget, "amount": amount,
            "solved": int(r.solved), "cost": r.cost if r.solved else None, "time_s": r.stats.time_s,
            "samples": r.stats.samples, "valid_moves": r.stats.valid_moves, **(overrides or {})}


def table(rows: list[dict], family: str, budget: str, amount: float) -> list[str]:
    """Per planner: solved (Wilson interval), cost on the queries it solved, and DeRRT*'s
    paired cost difference against each RRT* on the queries both solved."""
    by = {p: sorted((r for r in rows if r["family"] == family and r["budget"] == budget and r["planner"] == p),
                    key=lambda r: r["instance"]) for p in PLANNERS}
    n = len(by[PLANNERS[0]])
    cost = {p: np.array([r["cost"] if r["solved"] else np.nan for r in rs], float) for p, rs in by.items()}
    unit = "s" if budget == "time" else "samples"
    lines = [f"**{family}, {amount:g} {unit}** ({n} queries; cost mean ± 95% t-interval):\n",
             "| planner | solved | cost (solved) | DeRRT* − this (both solved) | both | median samples |",
             "|---|---:|---:|---:|---:|---:|"]
    for p in PLANNERS:
        k = int(np.isfinite(cost[p]).sum())
        lo, hi = wilson(k, n)
        both = np.isfinite(cost[p]) & np.isfinite(cost["DeRRT*"])
        diff = "" if p == "DeRRT*" else fmt(*mean_ci(cost["DeRRT*"][both] - cost[p][both]))
        samples = np.median([r["samples"] for r in by[p]])
        lines.append(f"| {p} | {k}/{n} ({100 * lo:.0f}–{100 * hi:.0f}%) | {fmt(*mean_ci(cost[p]))} | {diff} | "
                     f"{'' if p == 'DeRRT*' else int(both.sum())} | {samples:.0f} |")
    return lines + [""]


def compare(n_jobs: int, quick: bool, model: str) -> tuple[str, list[dict]]:
    calls = []
    for family, (n, seconds, samples) in FAMILIES.items():
        n = min(n, 8) if quick else n
        for i in range(n):
            for planner in PLANNERS:
                calls.append((family, i, planner, "time", seconds, model))
                calls.append((family, i, planner, "samples", samples, model))
    rows = parallel(run, calls, n_jobs, "maps")
    lines = []
    for family, (_, seconds, samples) in FAMILIES.items():
        lines += table(rows, family, "time", seconds) + table(rows, family, "samples", samples)
    return "\n".join(lines), rows


def sweep(n_jobs: int, quick: bool, model: str) -> str:
    """Solved within SWEEP's seconds per (k, classic weight) on procedural val, beside RRT* at both steps."""
    n, seconds = (8 if quick else SWEEP["instances"]), SWEEP["seconds"]
    configs = [{"k": k, "classic_weight": w} for k in SWEEP["ks"] for w in SWEEP["weights"]]
    calls = [("procedural val", i, "DeRRT*", "time", seconds, model, c) for c in configs for i in range(n)]
    calls += [("procedural val", i, p, "time", seconds, model) for p in PLANNERS[:2] for i in range(n)]
    rows = parallel(run, calls, n_jobs, "sweep")
    groups = [(f"DeRRT* k={c['k']} w={c['classic_weight']}",
               [r for r in rows if r["planner"] == "DeRRT*" and r["k"] == c["k"]
                and r["classic_weight"] == c["classic_weight"]]) for c in configs]
    groups += [(p, [r for r in rows if r["planner"] == p]) for p in PLANNERS[:2]]
    solved_by_all = np.all([[r["solved"] for r in sorted(g, key=lambda r: r["instance"])] for _, g in groups],
                           axis=0)
    lines = [f"Procedural **val** instances 0..{n - 1}, {seconds:g} s each (`python benchmarks/maps.py --sweep`); "
             f"cost on the {int(solved_by_all.sum())} every row solved.\n",
             "| planner | solved | cost (all solved) | valid moves | median samples |",
             "|---|---:|---:|---:|---:|"]
    for label, g in groups:
        g = sorted(g, key=lambda r: r["instance"])
        k = sum(r["solved"] for r in g)
        lo, hi = wilson(k, n)
        common = np.array([r["cost"] for r, s in zip(g, solved_by_all) if s], float)
        moves = np.mean([r["valid_moves"] / r["samples"] for r in g])
        lines.append(f"| {label} | {k}/{n} ({100 * lo:.0f}–{100 * hi:.0f}%) | {fmt(*mean_ci(common))} | "
                     f"{moves:.2f} | {np.median([r['samples'] for r in g]):.0f} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="8 queries per family")
    ap.add_argument("--sweep", action="store_true", help="choose k and the classic weight on procedural val")
    ap.add_argument("--model", default="occupancy_gru", help="a shipped model's name or a model file (.npz)")
    ap.add_argument("--jobs", type=int, default=-1)
    add_run_options(ap)
    args = ap.parse_args()
    use_scheduler(args.scheduler)
    RESULTS.mkdir(exist_ok=True)
    suffix = "_quick" if args.quick else ""
    t0 = time.perf_counter()
    if args.sweep:
        text = sweep(args.jobs, args.quick, args.model)
        out = RESULTS / f"maps_sweep{suffix}.md"
    else:
        text, rows = compare(args.jobs, args.quick, args.model)
        save_rows(RESULTS / f"maps{suffix}.csv", rows, args.ompl_log, time.perf_counter() - t0)
        out = RESULTS / f"maps{suffix}.md"
        text = (f"# {args.model} on maps it was not trained on\n\n`python benchmarks/maps.py"
                f"{' --quick' if args.quick else ''}` ({time.perf_counter() - t0:.0f} s). The dev maps are "
                "validation (the MovingAI mazes of common.DEV_MAPS), the procedural instances the "
                "generator's test split.\n\n" + text)
    write_report(out, text)
    print(text)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
