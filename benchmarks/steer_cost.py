"""What DeRRT*'s learned steer costs against RRT*'s whole iteration, and what setup costs.

For each shipped model at its carried settings, on instances it was not trained or
tuned on, DeRRT* and RRT* (at the model's step) plan the same instance with the same
seed one after the other in one process, and the paired ratios are taken per instance:

- DeRRT*'s time per iteration over RRT*'s, and per valid move;
- the steer's own time per iteration (``Stats.steer_time_s``) over RRT*'s iteration;
- the setup time (``Stats.setup_time_s``: the checker, a model's whole-map codes, its
  root state), which ``time_limit`` covers.

Families: the narrow passage (test split, 600 samples), the bug trap (test split, 4,000
samples), the development maps (``common.DEV_MAPS``, 512 x 512 MovingAI mazes; queries as
``benchmarks/maps.py`` draws them, 10,000 samples; validation only) and the roundabout
(test episodes, 100 samples per replanning step; planning time per step). A first call
of ``plan(..., time_limit=1.0)`` on a development map is timed in a fresh process.

``--busy`` runs the measurement beside a process that keeps the other core busy with
large multi-threaded matrix products, as on a user's machine with other programs
running. Ratios are what to compare; absolute times depend on the machine.

    python benchmarks/steer_cost.py            # about 10 minutes on 2 cores
    python benchmarks/steer_cost.py --busy
    python benchmarks/steer_cost.py --quick
    python benchmarks/steer_cost.py --checkout /tmp/derrt_before   # a git worktree of an earlier commit
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

if "--checkout" in sys.argv:   # time another checkout of derrt (e.g. the one before a change)
    sys.path.insert(0, str(Path(sys.argv[sys.argv.index("--checkout") + 1]).resolve()))

from common import DEV_MAPS, fmt, mean_ci, shipped, write_report  # noqa: E402

import derrt  # noqa: E402
from derrt.envs import bug_trap, narrow_passage, roundabout  # noqa: E402
from derrt.envs.map_files import MapQueries  # noqa: E402
from derrt.envs.occupancy import DISTANCE, STEP_SIZE  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
MAPS = DEV_MAPS


def dev_map(i: int) -> derrt.Problem:
    return MapQueries(MAPS, distance=DISTANCE, step_size=STEP_SIZE)("val", i).problem   # maps load once


#: label: (model, problem of instance i, samples, instances, quick instances)
CASES = {
    "narrow passage, HMM": ("narrow_passage_hmm", lambda i: narrow_passage("test", i).problem, 600, 30, 4),
    "narrow passage, GRU": ("narrow_passage_gru", lambda i: narrow_passage("test", i).problem, 600, 30, 4),
    "bug trap, GRU": ("bug_trap_gru", lambda i: bug_trap("test", i).problem, 4000, 20, 2),
    "dev maps, occupancy GRU": ("occupancy_gru", dev_map, 10_000, 16, 2),
}
ROUNDABOUT = (("roundabout, GRU", "roundabout_gru"), ("roundabout, HMM", "roundabout_hmm"))
FIRST_CALL = """
import time, sys
sys.path.insert(0, {root!r})
import derrt
from derrt.envs.map_files import MapQueries
from derrt.envs.occupancy import DISTANCE, STEP_SIZE
from derrt.models import pretrained
model = pretrained("occupancy_gru")
problem = MapQueries({maps!r}, distance=DISTANCE, step_size=STEP_SIZE)("val", {i}).problem
t0 = time.perf_counter()
r = derrt.plan(problem, model=model, max_samples=10_000_000, time_limit=1.0, seed=0)
print(time.perf_counter() - t0, r.stats.setup_time_s, r.stats.samples)
"""


def burn(stop) -> None:
    """Keep the machine busy: large matrix products on BLAS's default threads."""
    a = np.random.default_rng(0).random((600, 600))
    while not stop.is_set():
        a = np.tanh(a @ a)


def paired(name: str, problem_of, samples: int, n: int) -> dict:
    model = shipped(name)
    step = model.steering_.step_size
    rows = []
    for i in range(n):
        p = problem_of(i)
        rrt = derrt.plan(p, max_samples=samples, seed=i, step_size=step).stats
        de = derrt.plan(p, model=model, max_samples=samples, seed=i).stats
        rows.append({"rrt_us": 1e6 * rrt.time_s / rrt.samples, "de_us": 1e6 * de.time_s / de.samples,
                     "steer_us": 1e6 * de.steer_time_s / de.samples,
                     "rrt_valid_us": 1e6 * rrt.time_s / max(rrt.valid_moves, 1),
                     "de_valid_us": 1e6 * de.time_s / max(de.valid_moves, 1),
                     "setup_s": getattr(de, "setup_time_s", math.nan)})
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def roundabout_cost(name: str, episodes: int) -> dict:
    model = shipped(name)
    rrt, de, steer = [], [], []
    for n_agents in (2, 4, 6, 8):
        for i in range(episodes):
            sc = roundabout(n_agents, "test", i)
            a = derrt.simulate(sc, None, samples_per_step=100, seed=i)
            b = derrt.simulate(sc, model, samples_per_step=100, seed=i)
            rrt.append(a.planning_time_s / max(a.samples, 1))
            de.append(b.planning_time_s / max(b.samples, 1))
            steer.append(b.steer_time_s / max(b.samples, 1))
    rrt, de, steer = np.array(rrt), np.array(de), np.array(steer)
    return {"rrt_us": 1e6 * rrt, "de_us": 1e6 * de, "steer_us": 1e6 * steer}


def first_call(i: int) -> tuple[float, float, int]:
    code = FIRST_CALL.format(root=str(Path(__file__).resolve().parents[1]), maps=str(MAPS), i=i)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), float(out[1]), int(out[2])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a few instances per family")
    ap.add_argument("--busy", action="store_true", help="measure beside a process that keeps the cores busy")
    ap.add_argument("--checkout", metavar="DIR", help="time the derrt of another checkout (its report is named "
                    "after the checkout's commit); compare ratios from runs made one after the other")
    args = ap.parse_args()
    stop = multiprocessing.Event()
    burner = None
    if args.busy:
        burner = multiprocessing.Process(target=burn, args=(stop,), daemon=True)
        burner.start()
    t0 = time.perf_counter()
    lines = ["Per family: medians over the instances of µs per iteration, and the paired ratios per instance "
             "(mean ± 95% t-interval). RRT* plans at the model's step. "
             + ("Measured beside a process keeping the cores busy (`--busy`)." if args.busy
                else "Measured on a quiet machine."), "",
             "| family | runs | RRT* µs / it | DeRRT* µs / it | DeRRT* / RRT* per iteration | per valid move | "
             "steer µs / it | steer / RRT*'s iteration | setup (median) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for label, (name, problem_of, samples, n, quick) in CASES.items():
        if label.startswith("dev maps") and not MAPS.is_dir():
            lines.append(f"| {label} | — (no {MAPS}) | | | | | | | |")
            continue
        r = paired(name, problem_of, samples, quick if args.quick else n)
        ratio, steer = r["de_us"] / r["rrt_us"], r["steer_us"] / r["rrt_us"]
        valid = r["de_valid_us"] / r["rrt_valid_us"]
        lines.append(f"| {label} ({samples:,} samples) | {len(ratio)} | {np.median(r['rrt_us']):.1f} | "
                     f"{np.median(r['de_us']):.1f} | {fmt(*mean_ci(ratio))} | {fmt(*mean_ci(valid))} | "
                     f"{np.median(r['steer_us']):.1f} | {fmt(*mean_ci(steer))} | "
                     f"{1e3 * statistics.median(r['setup_s']):.1f} ms |")
        print(lines[-1], flush=True)
    for label, name in ROUNDABOUT:
        r = roundabout_cost(name, 1 if args.quick else 5)
        ratio, steer = r["de_us"] / r["rrt_us"], r["steer_us"] / r["rrt_us"]
        lines.append(f"| {label} (100 samples per step; planning time per sample) | {len(ratio)} episodes | "
                     f"{np.median(r['rrt_us']):.1f} | {np.median(r['de_us']):.1f} | {fmt(*mean_ci(ratio))} | | "
                     f"{np.median(r['steer_us']):.1f} | {fmt(*mean_ci(steer))} | |")
        print(lines[-1], flush=True)
    if MAPS.is_dir() and not args.checkout:
        calls = [first_call(i) for i in range(2 if args.quick else 4)]
        lines += ["", "**First call, fresh process** (`plan(problem, model=occupancy_gru, time_limit=1.0)` on a "
                  "development map, the model loaded and the map read beforehand): wall time of the call "
                  + ", ".join(f"{w:.2f} s (setup {s:.2f} s, {k:,} samples)" for w, s, k in calls) + "."]
    stop.set()
    if burner is not None:
        burner.join(timeout=10)
    lines += ["", f"{time.perf_counter() - t0:.0f} s in all."]
    name = "steer_cost" + ("_busy" if args.busy else "") + ("_quick" if args.quick else "")
    if args.checkout:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=args.checkout, capture_output=True,
                                text=True).stdout.strip()
        lines.insert(0, f"derrt from the checkout at commit {commit} ({Path(derrt.__file__).parent}).\n")
        name += f"_{commit}"
    write_report(RESULTS / f"{name}.md", lines, title="The learned steer's cost against RRT*'s iteration")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
