"""Planners on grid maps nobody here trained on: derrt's, and OMPL's at native speed.

Families, fixed seeds (planner seed = query number):
- ``dev maps`` (**validation**, never training or tuning): the 8 MovingAI mazes of
  ``common.DEV_MAPS`` (512 x 512, corridors 4-32 cells), 8 queries on each -- query i on
  map i % 8 in sorted order, start and goal free cell centres 30-100 units apart in one
  4-connected free region (``derrt.envs.map_files.MapQueries``, stream ``val``);
- ``procedural test``: test instances 0..n-1 of the procedural generator the map models
  were trained on (``derrt.envs.occupancy_map``; disjoint from its train and val streams);
- ``--sweep NAME``: val instances of the same generator, where the carried settings are
  chosen at equal wall-clock time (a model's k and classic weight, ``CueSteer``'s pull).

Planners (every budget counts from the call, setup included):
- RRT* at its default step (0.2 x the map's diagonal) and at the models' step (4);
- ``CueSteer``: RRT* with its steer pulled along the geodesic distance-to-goal field
  (the cue without learning), step 4;
- DeRRT* with ``occupancy_gru`` (a 21 x 21 patch and the straight way to the goal) and
  with ``occupancy_cue_gru`` (the same plus the field's way), each at its carried settings;
- with ``--native``, OMPL's RRT*, Informed RRT*, BIT* and RRT-Connect at native speed
  (``benchmarks/ompl_native.py``: C++, the same exact geometry, range 4; needs
  ``apt-get install libompl-dev cmake g++``), each solution path checked by derrt.

Each at equal wall-clock time (``FAMILIES``' seconds) and at equal samples (the planners
with a one-sample iteration). Costs are compared on the queries both planners solve,
paired, with 95% t-intervals; solved counts carry 95% Wilson intervals; time to the first
solution is the median and interquartile range over the solved runs.

    python benchmarks/maps.py --native        # both families (about 25 min on 2 cores)
    python benchmarks/maps.py --sweep occupancy_cue_gru   # the val sweep behind its settings
    python benchmarks/maps.py --sweep cue     # CueSteer's pull on val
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
#: planner -> how it plans (a shipped model's name, the cue steer, a step)
SPECS: dict[str, dict] = {
    "RRT* (default step)": {},
    f"RRT* (step {STEP_SIZE:g})": {"step_size": STEP_SIZE},
    "CueSteer": {"cue": True, "step_size": STEP_SIZE},
    "DeRRT* occupancy_gru": {"model": "occupancy_gru"},
    "DeRRT* occupancy_cue_gru": {"model": "occupancy_cue_gru"},
}
REFERENCE = "DeRRT* occupancy_cue_gru"     # the planner the others are compared with, paired
NATIVE = ("RRTstar", "InformedRRTstar", "BITstar", "RRTConnect")
#: family: (queries, seconds, samples)
FAMILIES = {"dev maps": (64, 1.5, 20_000), "procedural test": (60, 0.5, 4_000)}
SWEEP = {"instances": 60, "seconds": 0.5, "ks": (10, 20, 40), "weights": (0.0, 0.2, 0.5, 0.8),
         "pulls": (0.2, 0.5, 0.8, 0.95)}


def problem(family: str, i: int) -> derrt.Problem:
    if family == "dev maps":
        return MapQueries(MAPS, distance=DISTANCE, step_size=STEP_SIZE)("val", i).problem   # maps load once
    return occupancy_map("val" if family == "procedural val" else "test", i).problem


def fresh(p: derrt.Problem) -> derrt.Problem:
    """The query on a world loaded anew: what a plan computes and keeps on its world (the distance
    field, a model's map codes, GEOS's prepared outline) is inside every run's time, as on a first
    query, not left over from the run before it in this process."""
    w = p.world
    world = derrt.World.from_occupancy(w.grid, resolution=w.cell_size, origin=tuple(w.low.tolist()))
    return derrt.Problem(world, p.start, p.goal, goal_radius=p.goal_radius, robot_radius=p.robot_radius)


def run(family: str, i: int, planner: str, budget: str, amount: float, spec: dict) -> dict:
    p = fresh(problem(family, i))
    kwargs: dict = {"seed": i}
    settings = {k: v for k, v in spec.items() if k in ("k", "classic_weight")}
    if "model" in spec:
        kwargs["model"] = shipped(spec["model"])
        kwargs.update(settings)
    if "cue" in spec:
        kwargs["steer"] = derrt.CueSteer(**({"pull": spec["pull"]} if "pull" in spec else {}))
    if "step_size" in spec:
        kwargs["step_size"] = spec["step_size"]
    if budget == "samples":
        r = derrt.plan(p, max_samples=int(amount), **kwargs)
    else:
        r = derrt.plan(p, max_samples=10_000_000, time_limit=amount, **kwargs)
    s = r.stats
    return {"family": family, "instance": i, "planner": planner, "budget": budget, "amount": amount,
            "solved": int(r.solved), "cost": r.cost if r.solved else None, "time_s": s.time_s + s.setup_time_s,
            "samples": s.samples, "first_time_s": s.first_solution_time, "setup_s": s.setup_time_s,
            "field_s": s.field_time_s, "valid_moves": s.valid_moves,
            **{k: v for k, v in spec.items() if k in ("k", "classic_weight", "pull")}}


def run_native_family(family: str, n: int, seconds: float, samples: int, jobs: int) -> list[dict]:
    """OMPL's planners on the family's queries, natively, ``jobs`` processes at once."""
    import ompl_native

    problems = [problem(family, i) for i in range(n)]
    runs = [ompl_native.Run(i, name, "time", seconds, i) for i in range(n) for name in NATIVE]
    runs += [ompl_native.Run(i, name, "samples", samples, i) for i in range(n) for name in ompl_native.PER_SAMPLE]
    rows = ompl_native.run_native(problems, [STEP_SIZE] * n, runs, jobs)
    return [ompl_native.native_row(row, r, family, r.instance) for r, row in zip(runs, rows)]


def table(rows: list[dict], family: str, budget: str, amount: float) -> list[str]:
    """Per planner: solved (Wilson interval), cost on its solved queries, the reference's
    paired cost difference on the queries both solved, time to the first solution."""
    rs = [r for r in rows if r["family"] == family and r["budget"] == budget]
    planners = list(dict.fromkeys(r["planner"] for r in rs))
    by = {p: {r["instance"]: r for r in rs if r["planner"] == p} for p in planners}
    n = max(len(v) for v in by.values())
    cost = {p: np.array([by[p][i]["cost"] if i in by[p] and by[p][i]["solved"] else np.nan for i in range(n)],
                        float) for p in planners}
    unit = "s" if budget == "time" else "samples"
    ref = REFERENCE if REFERENCE in cost else planners[-1]
    lines = [f"**{family}, {amount:g} {unit}** ({n} queries; cost mean ± 95% t-interval; first solution: "
             "median [IQR] over the solved runs, from the call):\n",
             f"| planner | solved | cost (solved) | {ref} − this (both solved) | both | first solution | "
             "median samples |", "|---|---:|---:|---:|---:|---:|---:|"]
    for p in planners:
        k = int(np.isfinite(cost[p]).sum())
        lo, hi = wilson(k, n)
        both = np.isfinite(cost[p]) & np.isfinite(cost[ref])
        diff = "" if p == ref else fmt(*mean_ci(cost[ref][both] - cost[p][both]))
        firsts = [float(r["first_time_s"]) for r in by[p].values()
                  if r["solved"] and r["first_time_s"] is not None]
        first = "—" if not firsts else \
            f"{1000 * np.median(firsts):.0f} ms [{1000 * np.percentile(firsts, 25):.0f}–" \
            f"{1000 * np.percentile(firsts, 75):.0f}]"
        samples = [r["samples"] for r in by[p].values() if r["samples"] is not None]
        median_samples = f"{np.median(samples):.0f}" if samples else "—"
        lines.append(f"| {p} | {k}/{n} ({100 * lo:.0f}–{100 * hi:.0f}%) | {fmt(*mean_ci(cost[p]))} | {diff} | "
                     f"{'' if p == ref else int(both.sum())} | {first} | {median_samples} |")
    return lines + [""]


def per_iteration(rows: list[dict], family: str) -> str:
    """derrt's RRT* against native OMPL RRT* per iteration, at the samples budget (same run)."""
    def rate(planner: str) -> float | None:
        rs = [r for r in rows if r["family"] == family and r["budget"] == "samples" and r["planner"] == planner]
        return sum(r["time_s"] for r in rs) / sum(r["samples"] for r in rs) if rs else None

    ours, theirs = rate(f"RRT* (step {STEP_SIZE:g})"), rate("OMPL RRTstar")
    if ours is None or theirs is None:
        return ""
    return (f"Time per iteration at the samples budget, all {family} queries pooled, setup included: derrt's "
            f"RRT* {1e6 * ours:.1f} µs, native OMPL RRT* {1e6 * theirs:.1f} µs ({ours / theirs:.2f}×).\n")


def compare(n_jobs: int, quick: bool, native: bool) -> tuple[str, list[dict]]:
    calls = []
    for family, (n, seconds, samples) in FAMILIES.items():
        n = min(n, 8) if quick else n
        for i in range(n):
            for planner, spec in SPECS.items():
                calls.append((family, i, planner, "time", seconds, spec))
                calls.append((family, i, planner, "samples", samples, spec))
    rows = parallel(run, calls, n_jobs, "maps")
    if native:
        for family, (n, seconds, samples) in FAMILIES.items():
            jobs = 2 if n_jobs < 0 else n_jobs
            rows += run_native_family(family, min(n, 8) if quick else n, seconds, samples, jobs)
    lines = []
    for family, (_, seconds, samples) in FAMILIES.items():
        lines += table(rows, family, "time", seconds) + table(rows, family, "samples", samples)
        lines.append(per_iteration(rows, family))
    return "\n".join(lines), rows


def sweep(name: str, n_jobs: int, quick: bool) -> str:
    """Solved within SWEEP's seconds on procedural val per setting (a model's k and classic weight,
    or CueSteer's pull), beside RRT* at both steps."""
    n, seconds = (8 if quick else SWEEP["instances"]), SWEEP["seconds"]
    if name == "cue":
        configs = [("CueSteer", {"cue": True, "step_size": STEP_SIZE, "pull": u}) for u in SWEEP["pulls"]]
    else:
        configs = [("DeRRT*", {"model": name, "k": k, "classic_weight": w}) for k in SWEEP["ks"]
                   for w in SWEEP["weights"]]
    configs += [(p, SPECS[p]) for p in list(SPECS)[:2]]
    calls = [("procedural val", i, planner, "time", seconds, spec) for planner, spec in configs for i in range(n)]
    rows = parallel(run, calls, n_jobs, "sweep")

    def label(planner: str, spec: dict) -> str:
        extra = " ".join(f"{k}={spec[k]}" for k in ("k", "classic_weight", "pull") if k in spec)
        return f"{planner} {extra}".strip()

    def matches(r: dict, planner: str, spec: dict) -> bool:
        return r["planner"] == planner and all(r.get(k) == spec[k] for k in ("k", "classic_weight", "pull")
                                               if k in spec)

    groups = [(label(p, s), sorted((r for r in rows if matches(r, p, s)), key=lambda r: r["instance"]))
              for p, s in configs]
    solved_by_all = np.all([[r["solved"] for r in g] for _, g in groups], axis=0)
    lines = [f"Procedural **val** instances 0..{n - 1}, {seconds:g} s each (`python benchmarks/maps.py --sweep "
             f"{name}`); cost on the {int(solved_by_all.sum())} every row solved.\n",
             "| planner | solved | cost (all solved) | valid moves | median samples |",
             "|---|---:|---:|---:|---:|"]
    for lab, g in groups:
        k = sum(r["solved"] for r in g)
        lo, hi = wilson(k, n)
        common = np.array([r["cost"] for r, s in zip(g, solved_by_all) if s], float)
        moves = np.mean([r["valid_moves"] / r["samples"] for r in g])
        lines.append(f"| {lab} | {k}/{n} ({100 * lo:.0f}–{100 * hi:.0f}%) | {fmt(*mean_ci(common))} | "
                     f"{moves:.2f} | {np.median([r['samples'] for r in g]):.0f} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="8 queries per family")
    ap.add_argument("--sweep", metavar="NAME", help="choose a map model's settings (its name), or CueSteer's "
                                                    "pull ('cue'), on procedural val")
    ap.add_argument("--native", action="store_true", help="also run OMPL's planners natively (needs libompl-dev)")
    ap.add_argument("--jobs", type=int, default=-1)
    add_run_options(ap)
    args = ap.parse_args()
    use_scheduler(args.scheduler)
    RESULTS.mkdir(exist_ok=True)
    suffix = "_quick" if args.quick else ""
    t0 = time.perf_counter()
    if args.sweep:
        text = sweep(args.sweep, args.jobs, args.quick)
        out = RESULTS / f"maps_sweep_{args.sweep}{suffix}.md"
    else:
        text, rows = compare(args.jobs, args.quick, args.native)
        out = RESULTS / f"maps{suffix}.md"
        write_report(out, text)       # the tables first: nothing after them can lose the run
        save_rows(RESULTS / f"maps{suffix}.csv", rows, args.ompl_log, time.perf_counter() - t0)
        text = (f"# Planners on maps they were not trained on\n\n`python benchmarks/maps.py"
                f"{' --native' if args.native else ''}{' --quick' if args.quick else ''}` "
                f"({time.perf_counter() - t0:.0f} s). The dev maps are validation (the MovingAI mazes of "
                "common.DEV_MAPS), the procedural instances the generator's test split.\n\n" + text)
    write_report(out, text)
    print(text)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
