"""Time per iteration of DeRRT* against RRT*, for a checkout of derrt given on the command line.

Run it once with the checkout before a change and once after, on the same machine one
after the other; compare the ratios (DeRRT* / RRT*), not absolute times:

    git worktree add /tmp/derrt_before <commit>
    python benchmarks/before_after.py /tmp/derrt_before
    python benchmarks/before_after.py .

Each benchmark's settings are the val-chosen ones of its Table (narrow passage HMM k 80,
weight 0.2, GRU k 80, weight 0; bug trap k 40, weight 0.2; roundabout GRU k 10,
weight 0.2, HMM k 40, weight 0.2), passed explicitly so that both checkouts plan the
same planner; val instances, planner seed = instance, one process. Where a checkout
ships a model's paper-faithful version (``NAME_paper``) that one is
timed, so that checkouts before and after the improved models time the same models.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(sys.argv[1]).resolve()
sys.path.insert(0, str(ROOT))

import derrt  # noqa: E402
from derrt.envs import bug_trap, narrow_passage, roundabout  # noqa: E402
from derrt.models import pretrained  # noqa: E402
from derrt.steering import ModelSteer  # noqa: E402

assert Path(derrt.__file__).resolve().is_relative_to(ROOT), derrt.__file__

CASES = [("narrow passage, HMM", "narrow_passage_hmm", 80, 0.2, narrow_passage, 600, 30),
         ("narrow passage, GRU", "narrow_passage_gru", 80, 0.0, narrow_passage, 600, 30),
         ("bug trap, GRU", "bug_trap_gru", 40, 0.2, bug_trap, 4000, 8)]


def per_iteration(make_steer, gen, samples, runs):
    total = steer = 0.0
    its = valid = 0
    for i in range(runs):
        sc = gen("val", i)
        r = derrt.plan(sc.problem, steer=make_steer(), max_samples=samples, seed=i, step_size=sc.step_size)
        total += r.stats.time_s
        steer += getattr(r.stats, "steer_time_s", float("nan"))
        its += r.stats.samples
        valid += r.stats.valid_moves
    return 1e6 * total / its, 1e6 * total / valid, 1e6 * steer / its


def main() -> int:
    print(f"checkout {ROOT}")
    print("| benchmark | RRT* µs/it | DeRRT* µs/it | ratio | RRT* µs/valid | DeRRT* µs/valid | ratio | "
          "steer µs/it | steer / RRT* it |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    shipped = set(pretrained())
    for label, name, k, w, gen, samples, runs in CASES:
        model = pretrained(f"{name}_paper" if f"{name}_paper" in shipped else name)
        rrt = per_iteration(lambda: None, gen, samples, runs)
        de = per_iteration(lambda m=model, k=k, w=w: ModelSteer(m, k=k, classic_weight=w), gen, samples, runs)
        print(f"| {label} | {rrt[0]:.0f} | {de[0]:.0f} | {de[0] / rrt[0]:.2f} | {rrt[1]:.0f} | {de[1]:.0f} | "
              f"{de[1] / rrt[1]:.2f} | {de[2]:.0f} | {de[2] / rrt[0]:.2f} |", flush=True)
    for name, k in (("roundabout_gru", 10), ("roundabout_hmm", 40)):
        model = pretrained(name)
        t = {}
        for label, m in (("RRT*", None), ("DeRRT*", model)):
            t0 = time.perf_counter()
            eps = [derrt.simulate(roundabout(n, "val", 1000 + i), m, samples_per_step=100, seed=i,
                                  **({} if m is None else {"k": k, "classic_weight": 0.2}))
                   for n in (2, 4, 6, 8) for i in range(3)]
            t[label] = (sum(e.planning_time_s for e in eps) / sum(e.steps for e in eps), time.perf_counter() - t0)
        rrt, de = t["RRT*"][0], t["DeRRT*"][0]
        print(f"| roundabout, {name[11:].upper()} (planning per replanning step) | {1e3 * rrt:.1f} ms | "
              f"{1e3 * de:.1f} ms | {de / rrt:.2f} | | | | | |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
