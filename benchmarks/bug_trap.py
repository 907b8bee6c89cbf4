"""The bug trap: length, valid moves and success against samples and time: RRT*, CueSteer, two DeRRT*/GRU.

Protocol (docs/benchmarks.md has the figures):
- test instances ``bug_trap("test", i)`` for i in 0..runs-1: the trap rotated and moved at
  random, start in the chamber, goal outside; step size 4, goal radius 2, goal bias
  0.05, point robot; planner seed i. The models are the shipped ``bug_trap_gru_paper`` (the
  paper's CNN-GRU over 21x21 raster patches) and ``bug_trap_gru`` (the same, also seeing the
  way to the goal and the way out of the trap, learning from the shortcut paths, and drawing
  among the candidates the clearance map certifies free), both trained on the same 1,000
  RRT* traces of the *train* split only,
  each with the steering settings it carries, chosen on the val split (``--sweep``,
  ``--sweep --model bug_trap_gru_paper``), never on test.
- equal wall-clock time, paired, per model: on each instance RRT* (same seed) plans for the
  time that DeRRT* took to reach 4,000 samples on it (its checkpoint's time), in the same run.
- each run plans 10,000 iterations and records its best cost at the checkpoints
  (``plan(..., checkpoints=...)``): a run is a prefix of any longer run with the same
  seed, so that is exactly the cost a run stopped there would return.
- length at a budget is the mean over the runs solved by then, with a 95% t-interval.
  Those means cover different runs for the two planners (the easy instances are
  solved first), so the planners are compared *paired*: on the instances both have
  solved by then, the mean of DeRRT*'s length minus RRT*'s, with a paired t-interval.
- "DeRRT* reaches RRT*@8000" is decided on the same instances: the first budget b at
  which, over the instances RRT* solved by 8,000 samples, DeRRT* has solved all of
  them by b and its mean length there is at most RRT*'s mean at 8,000.

    python benchmarks/bug_trap.py            # 100 runs per planner (several minutes)
    python benchmarks/bug_trap.py --quick    # 8 runs of 3,000 samples, about a minute
    python benchmarks/bug_trap.py --sweep    # k and classic weight on the val split
    python benchmarks/bug_trap.py --sweep --model FILE.npz --ks 10,40 --weights 0,0.2 --no-rrt
    python benchmarks/bug_trap.py --sweep --ks 10,20,40 --weights 0,0.2 --clearance on   # with the mask
    python benchmarks/bug_trap.py --replot   # redraw the figure from the CSV
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from common import (
    add_run_options,
    fmt,
    mean_ci,
    parallel,
    save_rows,
    shipped,
    stopped_early,
    success_by_time,
    time_row,
    time_split,
    use_scheduler,
    write_report,
)

import derrt
from derrt.collision import make_checker
from derrt.envs import bug_trap
from derrt.steering import ModelSteer

RESULTS = Path(__file__).resolve().parent / "results"
BUDGETS = [500, 1000, 1500, 2000, 2700, 3000, 4000, 5000, 6000, 8000, 10000]
#: "(paper)": the paper-faithful model (one 21x21 patch, no goal), which reproduces the earlier
#: figures; "DeRRT*/GRU" the shipped improvement (the same patch plus the way to the goal)
MODELS = {"DeRRT*/GRU (paper)": "bug_trap_gru_paper", "DeRRT*/GRU": "bug_trap_gru"}
#: RRT* pulled along the way out of the trap (the geodesic field), no learning: what the goal-aware
#: model's cue gives without a model, and a planner a user could pick instead
PLANNERS = ("RRT*", "CueSteer", *MODELS)
#: first-solution times the summary reports success within (setup included)
WITHIN_SECONDS = (0.1, 0.25, 0.5, 1.0)
#: DeRRT*'s budget whose wall-clock time RRT* gets in the equal-time comparison
EQUAL_TIME_BUDGET = 4000


def steer_for(planner: str, overrides: dict | None = None, model: str | None = None):
    """None for RRT*; else the shipped model's steer with its carried settings (``overrides``
    replace some, for the val sweep); ``model`` names another shipped model or a model file."""
    if planner == "RRT*":
        return None
    if planner == "CueSteer":
        return derrt.CueSteer()
    return ModelSteer(shipped(model or MODELS[planner]), **(overrides or {}))


def run_one(i: int, planner: str, budgets: list[int], split: str, overrides: dict | None = None,
            scale: float = 1.0, model: str | None = None) -> dict:
    sc = bug_trap(split, i, scale=scale)
    r = derrt.plan(sc.problem, steer=steer_for(planner, overrides, model), max_samples=budgets[-1], seed=i,
                   step_size=sc.step_size, checkpoints=budgets)
    s = r.stats
    row = {"planner": planner, "instance": i, "split": split, "scale": scale, "solved": int(r.solved),
           "first_solution_sample": "" if s.first_solution_sample is None else s.first_solution_sample,
           "first_solution_time": "" if s.first_solution_time is None else round(s.first_solution_time, 5),
           "time_s": round(s.time_s, 4), **time_row(s), "nodes": s.nodes, "collision_checks": s.collision_checks}
    for c in s.checkpoints:
        row[f"cost@{c.samples}"] = round(c.cost, 4) if math.isfinite(c.cost) else ""
        moves = c.valid_moves + c.rejected_moves
        row[f"valid@{c.samples}"] = round(c.valid_moves / moves, 4) if moves else ""
        row[f"time@{c.samples}"] = round(c.time_s, 4)
    return row


def run_timed(i: int, split: str, seconds: float) -> dict:
    """RRT* on instance i for ``seconds`` of wall-clock time (no sample limit in practice)."""
    sc = bug_trap(split, i)
    r = derrt.plan(sc.problem, max_samples=10_000_000, time_limit=seconds, seed=i, step_size=sc.step_size)
    return {"instance": i, "seconds": seconds, "samples": r.stats.samples, "solved": int(r.solved),
            "cost": r.cost}


def run_all(planners, runs: int, budgets: list[int], split: str, n_jobs: int, overrides: dict | None = None,
            scale: float = 1.0, model: str | None = None) -> list[dict]:
    return parallel(run_one, [(i, p, budgets, split, overrides, scale, model) for p in planners
                              for i in range(runs)], n_jobs, f"bug trap {split}")


def costs_at(rows: list[dict], b: int) -> np.ndarray:
    """Per run: the best cost after ``b`` samples (inf if unsolved)."""
    return np.array([float(r[f"cost@{b}"]) if r[f"cost@{b}"] != "" else math.inf for r in rows])


def leaked_traces(test_runs: int) -> tuple[int, int]:
    """How many (training trace, test map) pairs where the trace solves the map: it starts
    within a step of the test start, ends in its goal region and is collision-free there."""
    path = RESULTS / "bug_trap_train_traces.npz"
    if not path.exists():
        return -1, 0
    traces = derrt.TraceSet.load(path)
    leaks = 0
    for i in range(test_runs):
        p = bug_trap("test", i).problem
        checker = make_checker(p.world, 0.0)
        for t in traces.paths:
            if np.linalg.norm(t[0] - p.start) <= 4.0 and p.in_goal(t[-1][None])[0] \
                    and checker.motions_valid(t[:-1], t[1:]).all():
                leaks += 1
    return leaks, len(traces) * test_runs


def figures(by: dict, budgets: list[int], out: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 8))
    FigureCanvasAgg(fig)
    (ax1, ax2), (ax3, ax4) = fig.subplots(2, 2)
    longest = max(float(r["time_s"]) for rows in by.values() for r in rows)
    seconds = np.linspace(0.0, longest, 200)
    for p, rows in by.items():
        ax3.plot(budgets, [100 * np.isfinite(costs_at(rows, b)).mean() for b in budgets], marker="o", ms=3,
                 label=p)
        # a run that stopped unsolved before t counts as a failure at t (every run here has 10,000 samples)
        ax4.plot(seconds, [100 * success_by_time(rows, t).mean() for t in seconds], label=p)
        m, h = zip(*(mean_ci(costs_at(rows, b)) for b in budgets))
        m, h = np.array(m), np.array(h)
        ax1.plot(budgets, m, marker="o", ms=3, label=p)
        ax1.fill_between(budgets, m - h, m + h, alpha=0.25)
        v = [mean_ci(np.array([float(r[f"valid@{b}"]) for r in rows])) for b in budgets]
        vm, vh = np.array([a for a, _ in v]), np.array([c for _, c in v])
        ax2.plot(budgets, vm, marker="o", ms=3, label=p)
        ax2.fill_between(budgets, vm - vh, vm + vh, alpha=0.25)
    ax1.set(xlabel="samples", ylabel="solution length (solved runs)", title="Bug trap: length, 95% CI")
    ax2.set(xlabel="samples", ylabel="valid moves / moves", title="Proportion of valid moves, 95% CI", ylim=(0, 1))
    ax3.set(xlabel="samples", ylabel="solved (%)", title="Success against samples", ylim=(0, 100))
    ax4.set(xlabel="wall-clock time (s)", ylabel="solved (%)", title="Success against wall-clock time",
            ylim=(0, 100))
    for ax in (ax1, ax2, ax3, ax4):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def heat_map(out: Path, instance: int, runs: int, samples: int) -> None:
    from derrt.viz import draw_world, new_figure

    sc = bug_trap("test", instance)
    fig = new_figure(sc.problem, width=6 * len(PLANNERS))
    fig.set_size_inches(6 * len(PLANNERS), 6.4)
    for j, planner in enumerate(PLANNERS):
        ax = fig.add_subplot(1, len(PLANNERS), j + 1)
        pts = np.concatenate([derrt.plan(sc.problem, steer=steer_for(planner), max_samples=samples,
                                         seed=seed, step_size=sc.step_size).tree.nodes for seed in range(runs)])
        (x0, x1), (y0, y1) = sc.problem.world.bounds
        h, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=[110, 110], range=[[x0, x1], [y0, y1]])
        ax.imshow(np.log1p(h.T), origin="lower", extent=(x0, x1, y0, y1), cmap="magma", aspect="equal")
        draw_world(ax, sc.problem)
        ax.set_title(f"{planner}: tree density, {runs} runs x {samples} samples (log)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=100)


def time_split_table(runs: int, samples: int) -> str:
    """Where DeRRT*/GRU's time per iteration goes, over val runs in this process, one
    planner after the other on each instance."""
    rows = {p: [run_one(i, p, [samples], "val") for i in range(runs)] for p in PLANNERS}
    nodes = {p: statistics.mean(r["nodes"] for r in rs) for p, rs in rows.items()}
    return "\n".join([f"{runs} val runs x {samples} samples per planner, one process; medians.\n",
                      *time_split(rows),
                      "\nTree nodes at the end (mean): "
                      + ", ".join(f"{p} {n:.0f}" for p, n in nodes.items()) + "."])


#: The sweep's equal wall-clock budget: success within this time, beside success at 2,000 samples.
SWEEP_SECONDS = 0.5


def sweep(runs: int, n_jobs: int, modes=("candidates",), model: str = "bug_trap_gru", ks=(10, 20, 40, 80),
          weights=(0.0, 0.2, 0.5), rrt: bool = True, clearances=(False,)) -> str:
    """Per (mode, k, classic weight, clearance) of ``model`` on val: success at 1,000, 2,000 and
    4,000 samples and within SWEEP_SECONDS (runs go on to 6,000 samples, RRT*'s to 10,000),
    length and valid moves at 4,000 samples."""
    budgets = [1000, 2000, 4000]
    lines = ["| mode | k | classic weight | clearance | val success @1000 / @2000 / @4000 | "
             f"val success within {SWEEP_SECONDS} s | val length @4000 (solved) | valid moves @4000 |",
             "|---|---:|---:|---|---:|---:|---:|---:|"]
    configs = [("candidates", k, w, c) for c in clearances for k in ks for w in weights if "candidates" in modes] \
        + [("proposal", None, w, False) for w in weights if "proposal" in modes]
    for (mode, k, w, c), planner in [(x, "DeRRT*/GRU") for x in configs] + [(("—", "—", "—", "—"), "RRT*")] * rrt:
        overrides = None if planner == "RRT*" else {"k": k, "classic_weight": w, "mode": mode, "clearance": c}
        longer = [10_000] if planner == "RRT*" else [6000]   # past SWEEP_SECONDS for every setting
        rows = run_all([planner], runs, budgets + longer, "val", n_jobs, overrides, model=model)
        succ = " / ".join(f"{100 * float(np.isfinite(costs_at(rows, b)).mean()):.0f}%" for b in budgets)
        in_time = success_by_time(rows, SWEEP_SECONDS).mean()
        vf = statistics.mean(float(r["valid@4000"]) for r in rows)
        label = "RRT*" if planner == "RRT*" else mode
        clear = c if planner == "RRT*" else ("on" if c else "off")
        lines.append(f"| {label} | {k or '—'} | {w} | {clear} | {succ} | "
                     f"{100 * in_time:.0f}%{stopped_early(rows, SWEEP_SECONDS)} | "
                     f"{fmt(*mean_ci(costs_at(rows, 4000)))} | {vf:.3f} |")
        print(lines[-1], flush=True)
    return "\n".join(lines)


def equal_time(by: dict, budget: int, n_jobs: int, planner: str) -> list[str]:
    """RRT* given, on each instance, the time ``planner`` took for ``budget`` samples there."""
    de = by[planner]
    timed = parallel(run_timed, [(int(r["instance"]), r["split"], float(r[f"time@{budget}"])) for r in de],
                     n_jobs, "RRT* at equal time")
    d_cost = costs_at(de, budget)
    r_cost = np.array([t["cost"] for t in timed])
    both = np.isfinite(d_cost) & np.isfinite(r_cost)
    samples = statistics.median(t["samples"] for t in timed)
    return [f"\n### Equal wall-clock time: RRT* given {planner}'s time for {budget} samples, per instance\n",
            f"Median time {1e3 * statistics.median(float(r[f'time@{budget}']) for r in de):.0f} ms; RRT* ran "
            f"{samples:.0f} samples in it (median).\n",
            "| planner | solved | length (solved) | both solved | DeRRT* − RRT* length (paired) |",
            "|---|---:|---:|---:|---:|",
            f"| RRT* (equal time) | {int(np.isfinite(r_cost).sum())} of {len(de)} | {fmt(*mean_ci(r_cost))} | "
            f"{int(both.sum())} | {fmt(*mean_ci(d_cost[both] - r_cost[both]))} |",
            f"| {planner} @{budget} | {int(np.isfinite(d_cost).sum())} of {len(de)} | {fmt(*mean_ci(d_cost))} | "
            "| |"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="8 runs of 3,000 samples")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=-1)
    ap.add_argument("--sweep", action="store_true", help="sweep k and the classic weight on the val split")
    ap.add_argument("--modes", default="candidates",
                    help="steer modes the sweep covers (comma-separated: candidates,proposal)")
    ap.add_argument("--model", default="bug_trap_gru",
                    help="--sweep: the shipped model or model file (.npz) to sweep (default bug_trap_gru)")
    ap.add_argument("--ks", default="10,20,40,80", help="--sweep: the candidate counts (comma-separated)")
    ap.add_argument("--weights", default="0,0.2,0.5", help="--sweep: the classic weights (comma-separated)")
    ap.add_argument("--no-rrt", action="store_true", help="--sweep: leave out the RRT* row")
    ap.add_argument("--clearance", default="off",
                    help="--sweep: with the clearance mask off, on, or both ('off,on')")
    ap.add_argument("--time-split", action="store_true", help="where DeRRT*/GRU's time per iteration goes")
    ap.add_argument("--replot", action="store_true", help="redraw bug_trap_length.png from bug_trap.csv")
    add_run_options(ap)
    args = ap.parse_args()
    use_scheduler(args.scheduler)
    RESULTS.mkdir(exist_ok=True)
    suffix = "_quick" if args.quick else ""
    if args.time_split:
        runs, samples = (3, 2000) if args.quick else (10, 10000)
        text = "## Bug trap: where the time per iteration goes\n\nCommand: `python benchmarks/bug_trap.py " \
            f"--time-split{' --quick' if args.quick else ''}`\n\n" + time_split_table(runs, samples)
        write_report((RESULTS / f"bug_trap_time{suffix}.md"), text)
        print(text)
        return 0
    if args.replot:
        with open(RESULTS / f"bug_trap{suffix}.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        by = {p: sorted((r for r in rows if r["planner"] == p), key=lambda r: int(r["instance"]))
              for p in PLANNERS}
        budgets = sorted(int(k[5:]) for k in rows[0] if k.startswith("cost@"))
        figures(by, budgets, RESULTS / f"bug_trap_length{suffix}.png")
        return 0
    if args.sweep:
        table = sweep(10 if args.quick else 60, args.jobs, tuple(args.modes.split(",")), args.model,
                      tuple(int(k) for k in args.ks.split(",")), tuple(float(w) for w in args.weights.split(",")),
                      not args.no_rrt, tuple(c == "on" for c in args.clearance.split(",")))
        text = f"## DeRRT*/GRU ({args.model}) settings on the bug trap's val split\n\n" + table
        name = ("" if args.model == "bug_trap_gru" else "_" + Path(args.model).stem) \
            + ("_clearance" if "on" in args.clearance.split(",") else "")
        text = text.replace("settings on the bug trap's val split\n\n",
                            f"settings on the bug trap's val split\n\nCommand: `python benchmarks/bug_trap.py "
                            f"{' '.join(sys.argv[1:])}`\n\n")
        write_report((RESULTS / f"bug_trap_sweep{name}{suffix}.md"), text)
        print(text)
        return 0
    t0 = time.perf_counter()
    runs = 8 if args.quick else args.runs
    budgets = [b for b in BUDGETS if b <= 3000] if args.quick else BUDGETS
    rows = run_all(PLANNERS, runs, budgets, "test", args.jobs)
    # keyed and sorted by instance, so the planners' lists pair up run for run
    by = {p: sorted((r for r in rows if r["planner"] == p), key=lambda r: r["instance"]) for p in PLANNERS}
    assert all([r["instance"] for r in by["RRT*"]] == [r["instance"] for r in by[p]] for p in MODELS)
    save_rows(RESULTS / f"bug_trap{suffix}.csv", rows, args.ompl_log, time.perf_counter() - t0)
    cmd = "python benchmarks/bug_trap.py" + (" --quick" if args.quick else "")
    settings = "; ".join(f"{p}: k = {s.k}, classic weight = {s.classic_weight}, mode {s.mode}"
                         for p, s in ((p, shipped(MODELS[p]).steering_) for p in MODELS))
    md = [f"## Bug trap: {runs} test instances per planner, {budgets[-1]} samples each\n",
          f"Command: `{cmd}` (carried settings: {settings}). Length: mean over the runs "
          "solved by then ± the 95% t-interval's half-width; paired: over the instances both "
          "planners have solved, DeRRT*'s length minus RRT*'s.\n",
          "| samples | " + " | ".join(f"{p} solved | {p} length" for p in PLANNERS)
          + " | " + " | ".join(f"{p} − RRT* (paired; both solved)" for p in MODELS) + " | "
          + " | ".join(f"{p} valid moves" for p in PLANNERS) + " |",
          "|---:|" + "---:|" * (3 * len(PLANNERS) + len(MODELS))]
    for b in budgets:
        c = {p: costs_at(by[p], b) for p in PLANNERS}
        cells = []
        for p in PLANNERS:
            cells += [f"{100 * np.isfinite(c[p]).mean():.0f}%", fmt(*mean_ci(c[p]))]
        for p in MODELS:
            both = np.isfinite(c["RRT*"]) & np.isfinite(c[p])
            cells.append(f"{fmt(*mean_ci(c[p][both] - c['RRT*'][both]))} ({int(both.sum())})")
        cells += [fmt(*mean_ci(np.array([float(r[f"valid@{b}"]) for r in by[p]]))) for p in PLANNERS]
        md.append(f"| {b} | " + " | ".join(cells) + " |")
    if not args.quick:
        rrt8000 = costs_at(by["RRT*"], 8000)
        solved = np.isfinite(rrt8000)
        target = float(rrt8000[solved].mean())
        md.append(f"\nRRT* at 8,000 samples solved {int(solved.sum())} of {runs} instances, mean length "
                  f"{target:.2f}.")
        for p in MODELS:
            hit = [b for b in budgets if np.isfinite(costs_at(by[p], b)[solved]).all()
                   and costs_at(by[p], b)[solved].mean() <= target]
            md.append(f"\nOn those instances {p} has solved all of them with a mean length at most that from "
                      f"{hit[0] if hit else 'none of the budgets up to ' + str(budgets[-1])} samples on.")
            for b in (2700, 4000, 8000):
                d = costs_at(by[p], b)[solved]
                r8 = rrt8000[solved][np.isfinite(d)]
                md.append(f"- {p} at {b} on those instances: {np.isfinite(d).sum()} solved, mean length "
                          f"{fmt(*mean_ci(d))} (solved ones; RRT*@8000 on the same ones {fmt(*mean_ci(r8))}; "
                          f"paired difference {fmt(*mean_ci(d[np.isfinite(d)] - r8))}).")
    md += ["\n**Success within a wall-clock time** (first solution, setup included; every run goes on to "
           f"{budgets[-1]:,} samples):\n",
           "| planner | " + " | ".join(f"within {t:g} s" for t in WITHIN_SECONDS) + " |",
           "|---|" + "---:|" * len(WITHIN_SECONDS)]
    md += [f"| {p} | " + " | ".join(f"{100 * success_by_time(by[p], t).mean():.0f}%{stopped_early(by[p], t)}"
                                    for t in WITHIN_SECONDS) + " |" for p in PLANNERS]
    md += [f"\nTime per iteration, per valid move and in the steer over the {budgets[-1]}-sample runs "
           "(medians, this run):\n", *time_split(by)]
    for p in MODELS:
        md += equal_time(by, min(EQUAL_TIME_BUDGET, budgets[-1]), args.jobs, p)
    leaks, pairs = leaked_traces(runs)
    md.append("\nTraining traces that solve a test map (start within a step, end in the goal, collision-free): "
              + (f"{leaks} of {pairs} pairs." if leaks >= 0 else "not checked (no saved traces)."))
    fig = RESULTS / f"bug_trap_length{suffix}.png"
    figures(by, budgets, fig)
    md.append(f"\nLength and valid moves against samples: `{fig.relative_to(RESULTS.parent.parent)}`.")
    heat = RESULTS / f"bug_trap_heat{suffix}.png"
    heat_map(heat, 0, 3 if args.quick else 20, 2000 if args.quick else 4000)
    md.append(f"Tree density on test instance 0: `{heat.relative_to(RESULTS.parent.parent)}`.")
    md.append(f"\n(wall time {time.perf_counter() - t0:.0f} s)")
    text = "\n".join(md) + "\n"
    write_report((RESULTS / f"bug_trap{suffix}.md"), text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
