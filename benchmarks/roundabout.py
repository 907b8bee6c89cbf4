"""Table II (in progress): the multi-agent roundabout, success and path length per agent count.

So far only the plain RRT* baseline exists (issue #5 adds DeRRT*/HMM, DeRRT*/GRU and
RRT*-joint): at every time step it replans with 100 samples, seeing the other agents
as a static snapshot, and moves one bounded step (``derrt.simulate``).

Protocol: test instances ``roundabout(n, "test", i)`` for n in 2, 4, 6, 8 and i in
0..runs-1, episode seed i. Success rate with a 95% Wilson interval; path length as
mean ± standard error over the successful episodes (the paper's statistic).

    python benchmarks/roundabout.py            # 100 episodes per agent count
    python benchmarks/roundabout.py --quick    # 15 per agent count, well under a minute
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

import derrt
from derrt.envs import roundabout

RESULTS = Path(__file__).resolve().parent / "results"
AGENTS = (2, 4, 6, 8)
PAPER = {"success": {2: 0.82, 4: 0.68, 6: 0.22, 8: 0.26}}   # the paper's RRT* row


def run_one(n: int, i: int, samples: int) -> dict:
    sc = roundabout(n, "test", i)
    ep = derrt.simulate(sc, samples_per_step=samples, seed=i)
    return {"planner": "RRT*", "agents": n, "instance": i, "outcome": ep.outcome, "steps": ep.steps,
            "length": round(ep.length, 3), "planning_time_s": round(ep.planning_time_s, 4),
            "collided_with": ep.collided_with or ""}


def wilson(k: int, n: int) -> tuple[float, float]:
    z = 1.96
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def trajectory_figure(out: Path, n: int, instance: int, samples: int) -> None:
    """One episode at mid-time and at the end: the robot's path, the agents' tracks in grey."""
    from derrt.viz import draw_world, new_figure

    sc = roundabout(n, "test", instance)
    ep = derrt.simulate(sc, samples_per_step=samples, seed=instance)
    fig = new_figure(sc.problem, width=12)
    fig.set_size_inches(12, 6.3)
    for j, t in enumerate((ep.steps // 2, ep.steps)):
        ax = fig.add_subplot(1, 2, j + 1)
        draw_world(ax, sc.problem)
        for a in range(sc.n_agents):
            ax.plot(sc.tracks[:t + 1, a, 0], sc.tracks[:t + 1, a, 1], color="0.6", lw=1)
            ax.add_patch(_disc(sc.tracks[t, a], sc.agent_radius, "0.35"))
        ax.plot(ep.path[:t + 1, 0], ep.path[:t + 1, 1], color="tab:red", lw=2, label="robot")
        ax.add_patch(_disc(ep.path[t], sc.problem.robot_radius, "tab:red"))
        ax.set_title(f"RRT*, {n} agents, test {instance}: t = {t} ({'end: ' + ep.outcome if j else 'mid-time'})",
                     fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=100)


def _disc(c, r, color):
    from matplotlib.patches import Circle

    return Circle(tuple(c), r, color=color, zorder=5)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="15 episodes per agent count")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--samples", type=int, default=100, help="samples per replanning step")
    ap.add_argument("--jobs", type=int, default=-1)
    args = ap.parse_args()
    from joblib import Parallel, delayed

    RESULTS.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    runs = 15 if args.quick else args.runs
    rows = Parallel(n_jobs=args.jobs)(delayed(run_one)(n, i, args.samples) for n in AGENTS for i in range(runs))
    suffix = "_quick" if args.quick else ""
    with open(RESULTS / f"roundabout{suffix}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    cmd = "python benchmarks/roundabout.py" + (" --quick" if args.quick else "")
    md = [f"## Table II (RRT* row only, so far): roundabout, {runs} test episodes per agent count\n",
          f"Command: `{cmd}` ({args.samples} samples per replanning step). Success with a 95% Wilson "
          "interval; length: mean ± standard error over successful episodes.\n",
          "| agents | success | 95% CI | paper | path length | collisions | timeouts |",
          "|---:|---:|---:|---:|---:|---:|---:|"]
    for n in AGENTS:
        rs = [r for r in rows if r["agents"] == n]
        ok = [r for r in rs if r["outcome"] == "success"]
        lo, hi = wilson(len(ok), len(rs))
        lengths = np.array([r["length"] for r in ok])
        length = (f"{lengths.mean():.2f} ± {lengths.std(ddof=1) / math.sqrt(len(lengths)):.2f}"
                  if len(lengths) > 1 else "—")
        crashes = sum(r["outcome"] == "collision" for r in rs)
        timeouts = sum(r["outcome"] == "timeout" for r in rs)
        md.append(f"| {n} | {len(ok) / len(rs):.2f} | {lo:.2f}–{hi:.2f} | {PAPER['success'][n]:.2f} | {length} | "
                  f"{crashes} | {timeouts} |")
    fig = RESULTS / f"roundabout_episode{suffix}.png"
    trajectory_figure(fig, 6, 0, args.samples)
    md.append("\nOne 6-agent episode (test 0) at mid-time and at the end: "
              f"`{fig.relative_to(RESULTS.parent.parent)}`.")
    md.append(f"\n(wall time {time.perf_counter() - t0:.0f} s)")
    text = "\n".join(md) + "\n"
    (RESULTS / f"roundabout{suffix}.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
