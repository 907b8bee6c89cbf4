"""Speed of derrt's RRT* on the problem OMPL's reference timing uses, and where time goes.

Problem (as benchmarks/ompl_speed.py times OMPL's RRT* on): an empty 100x100 square, start (5, 5),
goal (95, 95) radius 5, range 28.28 (0.2 x diagonal), goal bias 0.05, k-nearest
rewiring. Reports the median over seeds of microseconds per iteration at 2k, 10k and
50k iterations, collision checks per iteration, a profile of one 10k run, the
collision backends' per-motion cost on the demo worlds and a MovingAI maze, and (with
the development maps checked out) RRT*'s time per iteration on 16 of benchmarks/maps.py's
maze queries, beside native OMPL's with ``--native``.

    python benchmarks/speed.py                    # full: 2k/10k/50k, 3 seeds
    python benchmarks/speed.py --quick            # 2k/10k, 1 seed (about 10 s)
    python benchmarks/speed.py --ompl-python /path/to/venv-with-ompl/bin/python
                                                  # also times OMPL in the same run
"""

from __future__ import annotations

import argparse
import cProfile
import csv
import io
import platform
import pstats
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from common import DEV_MAPS, write_report

import derrt
from derrt.collision import make_checker
from derrt.envs import demo

RESULTS = Path(__file__).resolve().parent / "results"
MAZE = DEV_MAPS / "maze512-8-0.map"
OMPL_SCRIPT = Path(__file__).resolve().parent / "ompl_speed.py"


def time_rrtstar(n: int, seed: int) -> dict:
    scenario = demo("empty")
    r = derrt.plan(scenario.problem, max_samples=n, seed=seed, step_size=scenario.step_size)
    s = r.stats
    return {"iterations": n, "seed": seed, "time_s": s.time_s, "us_per_iteration": s.time_s / n * 1e6,
            "collision_checks": s.collision_checks, "checks_per_iteration": s.collision_checks / n,
            "nodes": s.nodes, "cost": r.cost}


def profile_run(n: int = 10_000, top: int = 14) -> str:
    scenario = demo("empty")
    prof = cProfile.Profile()
    prof.enable()
    derrt.plan(scenario.problem, max_samples=n, seed=0, step_size=scenario.step_size)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    root = str(Path(__file__).resolve().parents[1]) + "/"   # paths relative to the checkout
    lines = [ln.replace(root, "") for ln in out.getvalue().splitlines() if ln.strip()]
    start = next(i for i, ln in enumerate(lines) if ln.strip().startswith("ncalls"))
    return "\n".join(lines[start:])


def collision_costs(repeats: int = 300) -> list[dict]:
    """Per-motion cost of each backend, single calls and batches of 64, on the demo worlds
    and, where the development maps are checked out, a 512 x 512 MovingAI maze."""
    rows = []
    rng = np.random.default_rng(0)
    worlds = [(name, demo(name).problem.world, demo(name).problem.robot_radius)
              for name in ("channel", "maze", "forest")]
    if MAZE.is_file():
        worlds.append((MAZE.stem, derrt.World.load(MAZE), 0.0))
    for name, w, radius in worlds:
        a = rng.uniform(w.low, w.high, (64, 2))
        b = np.clip(a + rng.normal(0, 4, (64, 2)), w.low, w.high)
        for backend in ("geos", "vector", "fcl") + (("grid",) if w.grid is not None and radius == 0 else ()):
            c = make_checker(w, radius, backend)
            t = time.perf_counter()
            for i in range(repeats):
                c.motion_valid(a[i % 64], b[i % 64])
            single = (time.perf_counter() - t) / repeats * 1e6
            t = time.perf_counter()
            for _ in range(max(repeats // 20, 3)):
                c.motions_valid(a, b)
            batch = (time.perf_counter() - t) / (max(repeats // 20, 3) * 64) * 1e6
            rows.append({"world": name, "edges": make_checker(w, 0, "vector").n_edges,
                         "backend": backend, "single_us": single, "batch64_us_per_motion": batch})
    return rows


def ompl_times(python: str, sizes: list[int]) -> dict[int, float]:
    out = subprocess.run([python, str(OMPL_SCRIPT), *map(str, sizes)], capture_output=True, text=True,
                         check=True).stdout
    times = {}
    for line in out.splitlines():  # "OMPL RRT*   2000 iterations:   45.4 us/iteration"
        parts = line.split()
        times[int(parts[2])] = float(parts[4])
    return times


def native_times(sizes: list[int], seeds: list[int]) -> dict[int, float]:
    """Native OMPL RRT* (benchmarks/ompl_native.py: C++, an all-free world) on the same problem:
    median over ``seeds`` of microseconds per iteration, its setup included."""
    import ompl_native

    p = demo("empty").problem
    step = demo("empty").step_size
    runs = [ompl_native.Run(0, "RRTstar", "samples", n, s) for n in sizes for s in seeds]
    rows = ompl_native.run_native([p], [step], runs, jobs=1)
    return {n: statistics.median(row["time_s"] / row["samples"] * 1e6 for r, row in zip(runs, rows)
                                 if r.amount == n) for n in sizes}


#: the maze comparison: every 4th development-map query of benchmarks/maps.py, RRT* at step 4
MAZE_QUERIES, MAZE_STEP, MAZE_SAMPLES = range(0, 64, 4), 4.0, 20_000


def maze_times(native: bool) -> dict[str, float]:
    """Microseconds per iteration of derrt's RRT* and (``native``) OMPL's on 512 x 512 mazes, the
    same queries one after the other in this process, setup included on both sides."""
    from maps import fresh, problem

    problems = [problem("dev maps", i) for i in MAZE_QUERIES]
    time_s = samples = 0
    for i, p in zip(MAZE_QUERIES, problems):
        r = derrt.plan(fresh(p), max_samples=MAZE_SAMPLES, seed=i, step_size=MAZE_STEP)
        time_s += r.stats.time_s + r.stats.setup_time_s
        samples += r.stats.samples
    out = {"derrt": time_s / samples * 1e6}
    if native:
        import ompl_native

        runs = [ompl_native.Run(j, "RRTstar", "samples", MAZE_SAMPLES, i) for j, i in enumerate(MAZE_QUERIES)]
        rows = ompl_native.run_native(problems, [MAZE_STEP] * len(problems), runs, jobs=1)
        out["ompl"] = sum(row["time_s"] for row in rows) / sum(row["samples"] for row in rows) * 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2k and 10k iterations, one seed")
    ap.add_argument("--ompl-python", help="a Python with OMPL's bindings, to time OMPL alongside")
    ap.add_argument("--native", action="store_true",
                    help="time OMPL natively instead (benchmarks/ompl_native.py; needs libompl-dev)")
    args = ap.parse_args()
    sizes = [2000, 10_000] if args.quick else [2000, 10_000, 50_000]
    seeds = [0] if args.quick else [0, 1, 2, 3, 4]

    rows = [time_rrtstar(n, s) for n in sizes for s in seeds]
    ompl = native_times(sizes, seeds) if args.native else ompl_times(args.ompl_python, sizes) \
        if args.ompl_python else {}
    profile = profile_run(2000 if args.quick else 10_000)
    coll = collision_costs(100 if args.quick else 300)
    maze = maze_times(args.native) if MAZE.is_file() and not args.quick else {}

    RESULTS.mkdir(exist_ok=True)
    suffix = "_quick" if args.quick else ""
    with open(RESULTS / f"speed{suffix}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)

    cmd = "python benchmarks/speed.py" + (" --quick" if args.quick else "") + \
        (" --native" if args.native else " --ompl-python PY" if args.ompl_python else "")
    md = ["## RRT* speed: empty 100x100 square, range 28.28, goal bias 0.05\n",
          f"Command: `{cmd}` · {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}, numpy {np.__version__} · median of {len(seeds)} seed(s)\n",
          "| iterations | derrt µs/iteration (min–max) | OMPL µs/iteration | ratio "
          "| collision checks/iteration | nodes |",
          "|---:|---:|---:|---:|---:|---:|"]
    for n in sizes:
        rs = [r for r in rows if r["iterations"] == n]
        us = [r["us_per_iteration"] for r in rs]
        med = statistics.median(us)
        o = ompl.get(n)
        md.append(f"| {n:,} | {med:.1f} ({min(us):.1f}–{max(us):.1f}) | {o:.1f} | "
                  f"{med / o:.2f}× |" if o else
                  f"| {n:,} | {med:.1f} ({min(us):.1f}–{max(us):.1f}) | — | — |")
        md[-1] += f" {statistics.median(r['checks_per_iteration'] for r in rs):.2f} | " \
                  f"{statistics.median(r['nodes'] for r in rs):,.0f} |"
    if maze:
        md += [f"\n**512 × 512 mazes** ({len(MAZE_QUERIES)} development-map queries, step {MAZE_STEP:g}, "
               f"{MAZE_SAMPLES:,} iterations each, one after the other, setup included): derrt "
               f"{maze['derrt']:.2f} µs/iteration"
               + (f", OMPL {maze['ompl']:.2f} µs ({maze['derrt'] / maze['ompl']:.2f}×)" if "ompl" in maze else "")
               + "."]
    md += ["\n### Where the time goes (cProfile, one run, sorted by own time)\n", "```", profile, "```",
           "\n### Collision backends: µs per motion\n",
           "| world | edges | backend | single call | batch of 64, per motion |", "|---|---:|---|---:|---:|"]
    md += [f"| {c['world']} | {c['edges']} | {c['backend']} | {c['single_us']:.1f} | "
           f"{c['batch64_us_per_motion']:.1f} |" for c in coll]
    text = "\n".join(md) + "\n"
    write_report(RESULTS / f"speed{suffix}.md", text)
    print(text)


if __name__ == "__main__":
    sys.exit(main())
