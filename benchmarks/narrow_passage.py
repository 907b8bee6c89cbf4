"""Table I: the long narrow passage, RRT* against DeRRT*/HMM (paper-faithful and improved) and DeRRT*/GRU.

Protocol (docs/benchmarks.md has the figures):
- test instances ``narrow_passage("test", i)`` for i in 0..runs-1: 60x30 maps, channel
  width ~U(0.2, 0.35), length ~U(26, 40), point robot, goal radius 1.5, step size 6,
  goal bias 0.05; planner seed i. Fixed on RRT* alone before DeRRT* was evaluated.
- the models are the shipped ``narrow_passage_hmm_paper`` (the paper-faithful 3-state HMM),
  ``narrow_passage_hmm`` (4 states, the best of 10 EM starts) and ``narrow_passage_gru``,
  all trained on the same traces of the train split only, with the steering settings they
  carry (``model.steering_``), chosen on the val split (``--sweep hmm-states``, ``--sweep
  hmm``, ``--sweep hmm-paper``, ``--sweep gru``), never on test.
- time per iteration, per valid move and in the steer (``Stats.steer_time_s``) are
  medians over runs of exactly 600 samples, every planner in the same run; equal
  wall-clock time gives RRT* the median time DeRRT* takes for 600 samples.
- each run plans up to ``--max-samples`` iterations; because a run is a prefix of any
  longer run with the same seed, success at a budget b is ``first_solution_sample <= b``
  and success at a time t is ``first_solution_time <= t``.

    python benchmarks/narrow_passage.py            # 500 runs (several minutes)
    python benchmarks/narrow_passage.py --quick    # 60 runs, about a minute
    python benchmarks/narrow_passage.py --sweep gru   # k and classic-weight sweep on the val split
    python benchmarks/narrow_passage.py --sweep hmm-states --traces traces.npz   # the HMM's size, on val
    python benchmarks/narrow_passage.py --generalise  # passage families no model was tuned on
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from common import (
    add_run_options,
    parallel,
    save_rows,
    shipped,
    stopped_early,
    success_by_time,
    summary,
    time_row,
    time_split,
    use_scheduler,
    write_report,
)

import derrt
from derrt.envs import narrow_passage
from derrt.envs.narrow_passage import PassageSpec
from derrt.problem import Problem
from derrt.steering import ModelSteer

RESULTS = Path(__file__).resolve().parent / "results"
BUDGETS = [100, 200, 400, 600, 1000, 2000]
RRT_SAMPLES = 8000   # RRT* iterations per run: enough to outlast DeRRT*'s time for 600 samples
PAPER = {"RRT*": "3.83% (±1.68)", "DeRRT*/HMM (paper)": "24.02% (±3.74)", "DeRRT*/HMM": "24.02% (±3.74)",
         "DeRRT*/GRU": "47.67% (±4.38)"}
#: "(paper)": the paper-faithful configuration (3 states, one EM start), which reproduces the
#: earlier Table I exactly; "DeRRT*/HMM" is the shipped improvement (docs/benchmarks.md)
MODELS = {"DeRRT*/HMM (paper)": "narrow_passage_hmm_paper", "DeRRT*/HMM": "narrow_passage_hmm",
          "DeRRT*/GRU": "narrow_passage_gru"}
#: Passage families no model was tuned on, for --generalise: (spec, robot radius). All on the
#: val seed stream; each changes one thing about the test distribution.
FAMILIES = {
    "shorter, wider (40x30, width 0.3-0.5, length 12-24)":
        (PassageSpec(40.0, 30.0, (0.3, 0.5), (12.0, 24.0)), 0.0),
    "longer (80x30, length 45-60)": (PassageSpec(80.0, 30.0, (0.2, 0.35), (45.0, 60.0)), 0.0),
    "taller map (60x60)": (PassageSpec(60.0, 60.0, (0.2, 0.35), (26.0, 40.0)), 0.0),
    "disc robot (radius 0.1, width 0.4-0.55)": (PassageSpec(60.0, 30.0, (0.4, 0.55), (26.0, 40.0)), 0.1),
}
def steer_for(planner: str, overrides: dict | None = None, model_file: str | None = None):
    """None for RRT*; else the shipped model's steer with its carried settings (``overrides``
    replace some, for the val sweeps); ``model_file`` plans with that saved model instead."""
    if planner == "RRT*":
        return None
    return ModelSteer(shipped(model_file or MODELS[planner]), **(overrides or {}))


def carried(planner: str) -> str:
    s = shipped(MODELS[planner]).steering_
    return f"k = {s.k}, classic weight = {s.classic_weight}, mode {s.mode}"


def run_one(i: int, planner: str, max_samples: int, split: str, overrides: dict | None = None,
            model_file: str | None = None, family: str | None = None) -> dict:
    spec, radius = FAMILIES[family] if family else (None, 0.0)
    sc = narrow_passage(split, i, spec=spec)
    problem = sc.problem if not radius else Problem(
        sc.problem.world, sc.problem.start, sc.problem.goal, goal_radius=sc.problem.goal_radius,
        robot_radius=radius, landmarks=sc.problem.landmarks)
    steer = steer_for(planner, overrides, model_file)
    r = derrt.plan(problem, steer=steer, max_samples=max_samples, seed=i, step_size=sc.step_size)
    s = r.stats
    return {"planner": planner, "instance": i, "split": split, "solved": int(r.solved),
            "first_solution_sample": "" if s.first_solution_sample is None else s.first_solution_sample,
            "first_solution_time": "" if s.first_solution_time is None else round(s.first_solution_time, 5),
            "time_s": round(s.time_s, 5), "samples": s.samples, **time_row(s),
            "valid_moves": s.valid_moves, "rejected_moves": s.rejected_moves,
            "valid_fraction": round(s.valid_move_fraction, 4), "collision_checks": s.collision_checks,
            "nodes": s.nodes, "cost": round(r.cost, 4) if r.solved else ""}


def success_at(rows: list[dict], budget: int) -> np.ndarray:
    return np.array([r["first_solution_sample"] != "" and int(r["first_solution_sample"]) <= budget
                     for r in rows], dtype=float)


def run_all(planners, runs: int, max_samples: int, split: str, n_jobs: int, overrides: dict | None = None,
            model_file: str | None = None, family: str | None = None) -> list[dict]:
    return parallel(run_one, [(i, p, max_samples, split, overrides, model_file, family)
                              for p in planners for i in range(runs)], n_jobs, f"narrow passage {split}")


def heat_map(out: Path, instance: int, runs: int) -> None:
    from derrt.viz import draw_world, new_figure

    sc = narrow_passage("test", instance)
    planners = ["RRT*", *MODELS]
    fig = new_figure(sc.problem, width=18)
    fig.set_size_inches(18, 18 / 3 * sc.problem.world.extent[1] / sc.problem.world.extent[0] + 0.8)
    for j, planner in enumerate(planners):
        ax = fig.add_subplot(1, len(planners), j + 1)
        pts = []
        for seed in range(runs):
            pts.append(derrt.plan(sc.problem, steer=steer_for(planner), max_samples=600, seed=seed,
                                  step_size=sc.step_size).tree.nodes)
        pts = np.concatenate(pts)
        (x0, x1), (y0, y1) = sc.problem.world.bounds
        h, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=[120, 60], range=[[x0, x1], [y0, y1]])
        ax.imshow(np.log1p(h.T), origin="lower", extent=(x0, x1, y0, y1), cmap="magma", aspect="equal")
        draw_world(ax, sc.problem)
        ax.set_title(f"{planner}: tree density, {runs} runs x 600 samples (log scale)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


#: The sweeps' equal wall-clock budget: success within this time, beside success at 600 samples.
SWEEP_SECONDS = 0.1


def sweep(planner: str, runs: int, n_jobs: int, modes=("candidates",)) -> str:
    """Success on val at 600 samples and within SWEEP_SECONDS per (mode, k, classic weight);
    with the GRU also the direct-proposal mode (k does not apply to it). Runs go on to
    1,500 samples (RRT*: 8,000), beyond that time."""
    lines = ["| mode | k | classic weight | val success @600 | val success within "
             f"{1e3 * SWEEP_SECONDS:.0f} ms | µs/iteration |", "|---|---:|---:|---:|---:|---:|"]
    grid = [("candidates", k, w) for k in (5, 10, 20, 40, 80, 160) for w in (0.0, 0.2, 0.5)
            if "candidates" in modes] + [("proposal", None, w) for w in (0.0, 0.2, 0.5) if "proposal" in modes]
    for mode, k, w in grid:
        rows = run_all([planner], runs, 1500, "val", n_jobs, {"k": k, "classic_weight": w, "mode": mode})
        lines.append(f"| {mode} | {k or '—'} | {w} | {summary(success_at(rows, 600))} | "
                     f"{summary(success_by_time(rows, SWEEP_SECONDS))}{stopped_early(rows, SWEEP_SECONDS)} | "
                     f"{statistics.median(r['us_per_iteration'] for r in rows):.0f} |")
        print(lines[-1], flush=True)
    rows = run_all(["RRT*"], runs, RRT_SAMPLES, "val", n_jobs)
    lines.append(f"| RRT* | — | — | {summary(success_at(rows, 600))} | "
                 f"{summary(success_by_time(rows, SWEEP_SECONDS))}{stopped_early(rows, SWEEP_SECONDS)} | "
                 f"{statistics.median(r['us_per_iteration'] for r in rows):.0f} |")
    return "\n".join(lines)


#: The HMM sizes --sweep hmm-states compares, each the best of HMM_STARTS EM starts.
HMM_STATES = (3, 4, 5, 6, 8)
HMM_STARTS = 10


def training_traces(path: Path | None):
    """The narrow-passage HMM recipe's training traces (train split only): loaded from
    ``path`` if it exists, else collected as ``derrt train narrow_passage_hmm`` does (and
    saved to ``path`` when given)."""
    from derrt.models.training import RECIPES
    from derrt.traces import TraceSet, collect_traces

    if path is not None and path.exists():
        traces = TraceSet.load(path)
        if traces.env != "narrow_passage" or traces.split != "train":
            raise SystemExit(f"{path} holds {traces.env}/{traces.split} traces, not narrow_passage/train")
        return traces
    r = RECIPES["narrow_passage_hmm"]
    traces = collect_traces(r.env, r.n_traces, split="train", max_samples=r.max_samples, seed=0)
    if path is not None:
        traces.save(path)
    return traces


def states_sweep(runs: int, n_jobs: int, traces_path: Path | None) -> str:
    """The HMM's number of hidden states on the val split, at k = 80 and classic weight 0.2
    (the paper-faithful model's settings); each size is the best of HMM_STARTS EM starts by
    the training log-likelihood."""
    import tempfile

    from derrt.models import HMMSteering

    traces = training_traces(traces_path)
    lines = [f"| states | EM starts | training log-likelihood | val success @600 | val success within "
             f"{1e3 * SWEEP_SECONDS:.0f} ms | µs/iteration |", "|---:|---:|---:|---:|---:|---:|"]
    with tempfile.TemporaryDirectory() as tmp:
        for n in HMM_STATES:
            model = HMMSteering(n_states=n, n_init=HMM_STARTS, seed=0).fit(traces)
            path = str(Path(tmp) / f"hmm_{n}.npz")
            model.save(path)
            rows = run_all(["DeRRT*/HMM"], runs, 1500, "val", n_jobs, {"k": 80, "classic_weight": 0.2}, path)
            lines.append(f"| {n} | {HMM_STARTS} | {model.monitor_.history[-1]:.1f} | "
                         f"{summary(success_at(rows, 600))} | {summary(success_by_time(rows, SWEEP_SECONDS))}"
                         f"{stopped_early(rows, SWEEP_SECONDS)} | "
                         f"{statistics.median(r['us_per_iteration'] for r in rows):.0f} |")
            print(lines[-1], flush=True)
    return "\n".join(lines)


def generalise(runs: int, n_jobs: int) -> str:
    """Every planner, with its carried settings, on passage families none was tuned on
    (FAMILIES, val seeds): success at 600 samples and within SWEEP_SECONDS."""
    lines = [f"| passages | planner | success @600 | success within {1e3 * SWEEP_SECONDS:.0f} ms | "
             "µs/iteration |", "|---|---|---:|---:|---:|"]
    for family in FAMILIES:
        for p in ("RRT*", *MODELS):
            rows = run_all([p], runs, 3000 if p == "RRT*" else 1500, "val", n_jobs, family=family)
            lines.append(f"| {family} | {p} | {summary(success_at(rows, 600))} | "
                         f"{summary(success_by_time(rows, SWEEP_SECONDS))}{stopped_early(rows, SWEEP_SECONDS)} | "
                         f"{statistics.median(r['us_per_iteration'] for r in rows):.0f} |")
            print(lines[-1], flush=True)
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="60 runs")
    ap.add_argument("--runs", type=int, default=500)
    ap.add_argument("--jobs", type=int, default=-1)
    ap.add_argument("--sweep", choices=("hmm", "hmm-paper", "gru", "hmm-states"),
                    help="on the val split: sweep k and the weight of one shipped model, or (hmm-states) "
                         "the HMM's number of states")
    ap.add_argument("--modes", default="candidates",
                    help="steer modes the sweep covers (comma-separated: candidates,proposal; GRU only)")
    ap.add_argument("--traces", type=Path, default=None,
                    help="hmm-states: the training traces (.npz), collected and saved there if missing")
    ap.add_argument("--generalise", action="store_true",
                    help="every planner on passage families it was not tuned on (val seeds)")
    add_run_options(ap)
    args = ap.parse_args()
    use_scheduler(args.scheduler)
    RESULTS.mkdir(exist_ok=True)
    quick = "_quick" if args.quick else ""
    if args.sweep == "hmm-states":
        text = "## DeRRT*/HMM: the number of states on the val split (k = 80, classic weight 0.2)\n\n" + \
            states_sweep(60 if args.quick else 200, args.jobs, args.traces)
        write_report((RESULTS / f"narrow_passage_sweep_hmm_states{quick}.md"), text)
        print(text)
        return 0
    if args.sweep:
        planner = {"hmm": "DeRRT*/HMM", "hmm-paper": "DeRRT*/HMM (paper)", "gru": "DeRRT*/GRU"}[args.sweep]
        table = sweep(planner, 60 if args.quick else 200, args.jobs, tuple(args.modes.split(",")))
        text = f"## {planner} settings on the val split (600 samples)\n\n" + table
        name = "narrow_passage_sweep" + {"hmm": "", "hmm-paper": "_hmm_paper", "gru": "_gru"}[args.sweep] + quick
        write_report((RESULTS / f"{name}.md"), text)
        print(text)
        return 0
    if args.generalise:
        text = ("## Passages no model was tuned on (val seeds; carried settings)\n\n"
                + generalise(30 if args.quick else 100, args.jobs))
        write_report((RESULTS / f"narrow_passage_generalise{quick}.md"), text)
        print(text)
        return 0
    runs = 60 if args.quick else args.runs
    t0 = time.perf_counter()
    # RRT* runs longer, so that "success at DeRRT*'s wall-clock time" is not cut short
    rows = run_all(["RRT*"], runs, RRT_SAMPLES, "test", args.jobs) + \
        run_all(list(MODELS), runs, max(BUDGETS), "test", args.jobs)
    by = {p: [r for r in rows if r["planner"] == p] for p in ("RRT*", *MODELS)}
    # valid moves and time per iteration at the table's budget: dedicated 600-sample runs
    n600 = min(runs, 100)
    at600 = {p: run_all([p], n600, 600, "test", args.jobs) for p in by}
    suffix = "_quick" if args.quick else ""
    save_rows(RESULTS / f"narrow_passage{suffix}.csv", rows, args.ompl_log, time.perf_counter() - t0)

    cmd = "python benchmarks/narrow_passage.py" + (" --quick" if args.quick else "")
    settings = ", ".join(f"{p}: {carried(p)}" for p in MODELS)
    md = [f"## Table I: narrow passage, {runs} test runs at 600 samples\n",
          f"Command: `{cmd}` ({settings}); ± is the standard deviation over 5 batches of runs.\n",
          "| planner | success @600 samples (this run) | paper | valid-move fraction† | µs/iteration† |",
          "|---|---|---|---:|---:|"]
    for p, rs in by.items():
        vf = statistics.mean(r["valid_fraction"] for r in at600[p])
        md.append(f"| {p} | {summary(success_at(rs, 600))} | {PAPER[p]} | {vf:.3f} | "
                  f"{statistics.median(r['us_per_iteration'] for r in at600[p]):.0f} |")
    md.append(f"\n† mean / median over runs of exactly 600 samples on the first {n600} test instances.")
    md += [f"\n### Time per iteration, per valid move and in the steer (medians over the {n600} 600-sample runs, "
           "one run of this script)\n", *time_split(at600)]
    md += ["\n### Success against the sample budget\n", "| samples | " + " | ".join(by) + " |",
           "|---:|" + "---:|" * len(by)]
    for b in BUDGETS:
        md.append(f"| {b} | " + " | ".join(f"{100 * success_at(rs, b).mean():.1f}%" for rs in by.values()) + " |")
    # equal wall-clock time: RRT* gets the median time each DeRRT* takes for 600 samples
    for model_planner in MODELS:
        t600 = statistics.median(float(r["time_s"]) for r in at600[model_planner])
        md += [f"\n### Equal wall-clock time with {model_planner} ({t600 * 1e3:.1f} ms: its median time over "
               f"its 600-sample runs)\n",
               "| planner | success within that time |", "|---|---:|"]
        for p in ("RRT*", model_planner):
            md.append(f"| {p} | {summary(success_by_time(by[p], t600))} |")
        short = sum(1 for r in by["RRT*"] if not r["solved"] and float(r["time_s"]) < t600)
        md.append(f"\n({short} of {runs} unsolved RRT* runs stopped before that time, at {RRT_SAMPLES} samples; "
                  "they count as failures.)")
    heat = RESULTS / f"narrow_passage_heat{suffix}.png"
    heat_map(heat, instance=0, runs=10 if args.quick else 40)
    md.append(f"\nTree density on test instance 0: `{heat.relative_to(RESULTS.parent.parent)}`.")
    md.append(f"\n(wall time {time.perf_counter() - t0:.0f} s)")
    text = "\n".join(md) + "\n"
    write_report((RESULTS / f"narrow_passage{suffix}.md"), text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
