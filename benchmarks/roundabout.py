"""Table II: the multi-agent roundabout, success and path length per agent count.

Planners, each replanning at every time step from where the robot is and moving one
bounded step along the plan (``derrt.simulate``):

- **RRT*** (100 samples per replanning): the other agents are a static snapshot;
- **DeRRT*/HMM**, **DeRRT*/GRU** (100 samples): the same, steered by the shipped
  per-agent models ``roundabout_hmm`` / ``roundabout_gru``, which watch the agents'
  positions and velocities (:mod:`derrt.models.multiagent`);
- **RRT*-joint** (5,000 samples): RRT* in the joint space of the robot and all agents
  (:mod:`derrt.agents.joint`);
- only when named in ``--planners``, not being the paper's: **RRT* + forecast**,
  **DeRRT*/HMM + forecast** and **DeRRT*/GRU + forecast** (100 samples), the same
  planners replanning among the discs the agents sweep over their next 6 moves as
  their last displacement predicts them along their orbits about the centre
  (``simulate(forecast=derrt.agents.Forecast(6, "orbit"))``) instead of among their
  current discs: no more learning, no privileged knowledge.

Protocol: test instances ``roundabout(n, "test", i)`` for n in 2, 4, 6, 8 and i in
0..runs-1, episode seed i; the same instances and agent tracks for every planner.
Success rate with a 95% Wilson interval; path length as mean ± standard error over
the successful episodes (the paper's statistic). DeRRT*'s settings (k, classic
weight) were chosen on the val split with 2 and 4 agents (``--sweep``), never on test.

    python benchmarks/roundabout.py                 # 100 episodes per agent count, 50 for RRT*-joint
    python benchmarks/roundabout.py --quick         # 8 per agent count (joint: 1), about a minute
    python benchmarks/roundabout.py --sweep gru     # settings on val seeds
    python benchmarks/roundabout.py --ablation      # the GRU blind to the agents; the training teacher
    python benchmarks/roundabout.py --paired        # DeRRT* against RRT* per episode (reads the CSV)
    python benchmarks/roundabout.py --equal-time    # time split; RRT* given DeRRT*'s planning time
    python benchmarks/roundabout.py --dagger roundabout_gru [--foresight] [--gate]   # DAgger rounds on val
    python benchmarks/roundabout.py --val-models a.npz,b.npz --runs 60 --first 30  # models side by side, val

Equal wall-clock time: RRT* replans, with no sample limit, until DeRRT*'s mean loop time
per replanning step at that agent count (measured in the same run) has passed
(``simulate(time_limit_per_step=...)``).
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import shlex
import sys
import time
from pathlib import Path

import numpy as np
from common import add_run_options, parallel, save_rows, shipped, use_scheduler, wilson, write_report

import derrt
from derrt.envs import roundabout

RESULTS = Path(__file__).resolve().parent / "results"
AGENTS = (2, 4, 6, 8)
PLANNERS = ("RRT*", "DeRRT*/HMM", "DeRRT*/GRU", "RRT*-joint")
#: the planners replanning among the agents' forecast capsules (``simulate(forecast=FORECAST)``)
#: instead of their current discs; not the paper's, so only when named in ``--planners``
FORECAST = " + forecast"
FORECASTS = ("RRT*" + FORECAST, "DeRRT*/HMM" + FORECAST, "DeRRT*/GRU" + FORECAST)
ALL_PLANNERS = PLANNERS + FORECASTS
MODELS = {"DeRRT*/HMM": "roundabout_hmm", "DeRRT*/GRU": "roundabout_gru"}
SAMPLES = {"RRT*": 100, "DeRRT*/HMM": 100, "DeRRT*/GRU": 100, "RRT*-joint": 5000, **{f: 100 for f in FORECASTS}}
PAPER = {"RRT*": (0.82, 0.68, 0.22, 0.26), "DeRRT*/HMM": (1.00, 0.54, 0.30, 0.46),
         "DeRRT*/GRU": (1.00, 0.90, 0.33, 0.18), "RRT*-joint": (0.98, 0.46, 0.40, 0.00)}
PAPER_GRU_LENGTH = (96.75, 110.88, 111.31, 108.37)
VAL_SEEDS = 1000          # val instances 1000, 1001, ... (the split's seeds are disjoint anyway)


def episode(planner: str, n: int, split: str, i: int, settings: tuple[int, float] | None = None,
            samples: int | None = None, seconds: float | None = None):
    """One episode of ``planner``: the shipped models with their carried settings, unless
    ``settings`` (k, classic weight) overrides them (the val sweeps); ``samples`` per step."""
    from derrt.agents import Forecast

    sc = roundabout(n, split, i)
    samples = samples or SAMPLES[planner]
    forecast = Forecast(6, "orbit") if planner.endswith(FORECAST) else None
    planner = planner.removesuffix(FORECAST)
    if planner == "RRT*":
        return sc, derrt.simulate(sc, samples_per_step=samples, seed=i, time_limit_per_step=seconds,
                                  forecast=forecast)
    if planner == "RRT*-joint":
        from derrt.agents import joint_planner

        return sc, derrt.simulate(sc, samples_per_step=samples, seed=i, planner=joint_planner)
    k, weight = settings or (None, None)
    return sc, derrt.simulate(sc, shipped(MODELS[planner]), samples_per_step=samples, seed=i, k=k,
                              classic_weight=weight, forecast=forecast)


def carried(planner: str) -> str:
    s = shipped(MODELS[planner.removesuffix(FORECAST)]).steering_
    return f"k = {s.k}, classic weight {s.classic_weight}"


def run_one(planner: str, n: int, split: str, i: int, settings=None, samples: int | None = None,
            seconds: float | None = None) -> dict:
    _, ep = episode(planner, n, split, i, settings, samples, seconds)
    return {"planner": planner, "agents": n, "instance": i, "outcome": ep.outcome, "steps": ep.steps,
            "length": round(ep.length, 3), "planning_time_s": round(ep.planning_time_s, 4),
            "collided_with": ep.collided_with or "", "samples": ep.samples,
            "steer_time_s": round(ep.steer_time_s, 4), "loop_time_s": round(ep.loop_time_s, 4)}


def length_stat(rows: list[dict]) -> tuple[float, float, int]:
    """Mean and standard error of the successful episodes' path lengths, and their number."""
    lengths = np.array([r["length"] for r in rows if r["outcome"] == "success"])
    if len(lengths) < 2:
        return (float(lengths.mean()) if len(lengths) else math.nan), math.nan, len(lengths)
    return float(lengths.mean()), float(lengths.std(ddof=1) / math.sqrt(len(lengths))), len(lengths)


def trajectory_figure(out: Path, planner: str, n: int, instance: int) -> str:
    """One episode at mid-time and at the end: the robot's path, the agents' tracks in grey."""
    from derrt.viz import draw_world, new_figure

    sc, ep = episode(planner, n, "test", instance)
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
        ax.set_title(f"{planner}, {n} agents, test {instance}: t = {t} "
                     f"({'end: ' + ep.outcome if j else 'mid-time'})", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    return ep.outcome


def length_figure(out: Path, rows: list[dict], planners: list[str]) -> None:
    """Path length (mean ± s.e. over successes) against the number of agents."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for j, planner in enumerate(planners):
        stats = [length_stat([r for r in rows if r["planner"] == planner and r["agents"] == n]) for n in AGENTS]
        x = np.array(AGENTS) + (j - 1.5) * 0.12
        ax.errorbar(x, [s[0] for s in stats], yerr=[s[1] for s in stats], marker="o", capsize=3, label=planner)
    ax.plot(AGENTS, PAPER_GRU_LENGTH, "k:", marker="x", label="paper, DeRRT*/GRU")
    ax.set_xlabel("other agents")
    ax.set_ylabel("path length of successful episodes")
    ax.set_xticks(AGENTS)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)


def equal_time(runs: int, n_jobs: int, forecast: bool = False) -> int:
    """Per agent count: the time split of each DeRRT* against RRT* at 100 samples per step,
    and RRT* whose every replanning runs for DeRRT*'s mean planning-loop time per step at
    that agent count (``simulate(time_limit_per_step=...)``), measured in this run. With
    ``forecast``, also DeRRT*/GRU and RRT* among the forecast capsules, the RRT* at the
    time of the DeRRT* beside it."""
    t0 = time.perf_counter()
    learned = [*MODELS] + (["DeRRT*/GRU" + FORECAST] if forecast else [])
    bases = ["RRT*"] + (["RRT*" + FORECAST] if forecast else [])
    # each DeRRT*'s time also given to RRT*, and to RRT* among the same capsules for one among them
    base_of = {p: ["RRT*"] + (["RRT*" + FORECAST] if p.endswith(FORECAST) else []) for p in learned}
    jobs = [(p, n, "test", i) for p in bases + learned for n in AGENTS for i in range(runs)]
    rows = parallel(run_one, jobs, n_jobs, "episodes")

    def of(p, n=None):
        return [r for r in rows if r["planner"] == p and (n is None or r["agents"] == n)]

    def per_step(rs, field):
        return sum(r[field] for r in rs) / sum(r["steps"] for r in rs)

    lines = [f"## Roundabout: time split and equal wall-clock time ({runs} test episodes per agent count)\n",
             f"Command: `python benchmarks/roundabout.py --equal-time{' --forecast' if forecast else ''}`. "
             "DeRRT*: " + ", ".join(f"{p} {carried(p)}" for p in learned) + ". One run of the script. The "
             "equal-time RRT* replans at every step until the DeRRT*'s mean loop time per step at that agent "
             "count has passed (among the forecast capsules for a DeRRT* among them); the last two columns "
             "are measured.\n",
             "| planner | µs / iteration | × RRT* | steer µs / iteration | steer / RRT*'s iteration |",
             "|---|---:|---:|---:|---:|"]
    def per_iteration(rs, field):
        return 1e6 * sum(r[field] for r in rs) / sum(r["samples"] for r in rs)

    rrt_it = per_iteration(of("RRT*"), "loop_time_s")
    for p in bases + learned:
        it, st = per_iteration(of(p), "loop_time_s"), per_iteration(of(p), "steer_time_s")
        lines.append(f"| {p} | {it:.0f} | {it / rrt_it:.2f} | {st:.0f} | {st / rrt_it:.2f} |")
    for p in learned:
        # (at least 1 ms: an episode may end before any planning loop runs)
        budget = {n: max(per_step(of(p, n), "loop_time_s"), 1e-3) for n in AGENTS}
        for base in base_of[p]:
            timed = parallel(run_one, [(base, n, "test", i, None, 1_000_000, budget[n]) for n in AGENTS
                                       for i in range(runs)], n_jobs, "RRT* at equal time")
            for r in timed:
                r["planner"] = f"{base} @ {p}'s time"
            rows += timed
    lines += ["\n| agents | planner | success | 95% CI | path length (n) | samples per step | "
              "loop ms per step | planning ms per step |", "|---:|---|---:|---:|---:|---:|---:|---:|"]
    for n in AGENTS:
        for p in (*bases, *learned, *(f"{b} @ {m}'s time" for m in learned for b in base_of[m])):
            rs = of(p, n)
            ok = sum(r["outcome"] == "success" for r in rs)
            lo, hi = wilson(ok, len(rs))
            m, se, n_ok = length_stat(rs)
            lines.append(f"| {n} | {p} | {ok / len(rs):.2f} | {lo:.2f}–{hi:.2f} | {m:.1f} ± {se:.1f} ({n_ok}) | "
                         f"{per_step(rs, 'samples'):.0f} | {1e3 * per_step(rs, 'loop_time_s'):.1f} | "
                         f"{1e3 * per_step(rs, 'planning_time_s'):.1f} |")
    lines.append(f"\n(wall time {time.perf_counter() - t0:.0f} s)")
    text = "\n".join(lines) + "\n"
    write_report((RESULTS / f"roundabout_equal_time{'_forecast' if forecast else ''}.md"), text)
    print(text)
    return 0


def _disc(c, r, color):
    from matplotlib.patches import Circle

    return Circle(tuple(c), r, color=color, zorder=5)


def sweep(which: str, runs: int, jobs: int) -> int:
    """Success on val (2 and 4 agents) for a grid of (k, classic weight)."""

    planner = {"hmm": "DeRRT*/HMM", "gru": "DeRRT*/GRU"}[which]
    grid = [(k, w) for k in (10, 20, 40) for w in (0.0, 0.2, 0.5)]
    t0 = time.perf_counter()
    jobs_list = [(s, n, VAL_SEEDS + i) for s in grid for n in (2, 4) for i in range(runs)]
    rows = parallel(run_one, [(planner, n, "val", i, s) for s, n, i in jobs_list], jobs, "sweep")
    md = [f"## {planner} settings on val (roundabout, 2 and 4 agents, {runs} episodes each)\n",
          f"Command: `python benchmarks/roundabout.py --sweep {which}`.\n",
          "| k | classic weight | success, 2 agents | success, 4 agents | mean | length (mean ± s.e.) |",
          "|---:|---:|---:|---:|---:|---:|"]
    for (k, w) in grid:
        rs = [r for (s, _, _), r in zip(jobs_list, rows) if s == (k, w)]
        by = [np.mean([r["outcome"] == "success" for r in rs if r["agents"] == n]) for n in (2, 4)]
        m, se, _ = length_stat(rs)
        md.append(f"| {k} | {w} | {by[0]:.2f} | {by[1]:.2f} | {np.mean(by):.3f} | {m:.1f} ± {se:.1f} |")
    md.append(f"\n(wall time {time.perf_counter() - t0:.0f} s)")
    text = "\n".join(md) + "\n"
    write_report((RESULTS / f"roundabout_sweep_{which}.md"), text)
    print(text)
    return 0


def ablation_one(what: str, n: int, split: str, i: int) -> bool:
    """One episode of the ablation: the GRU seeing / not seeing the agents, or the teacher."""
    import dataclasses

    from derrt.agents import ForesightPlanner
    from derrt.envs.roundabout import Roundabout

    sc = roundabout(n, split, i)
    if what == "teacher":
        return derrt.simulate(sc, samples_per_step=100, seed=i, planner=ForesightPlanner(6)).success
    if what == "rrt":
        return derrt.simulate(sc, samples_per_step=100, seed=i).success
    if what == "gru blind":
        class Blind(Roundabout):
            def snapshot(self, t, position=None):
                p = super().snapshot(t, position)
                p.agents = None          # the agents stay obstacles in the snapshot, but the model sees none
                return p

        sc = Blind(**{f.name: getattr(sc, f.name) for f in dataclasses.fields(sc)})
    return derrt.simulate(sc, shipped("roundabout_gru"), samples_per_step=100, seed=i).success


def ablation(runs: int, jobs: int) -> int:
    """Does the GRU use the agents (val)? Does the teacher beat plain RRT* (train)?"""

    t0 = time.perf_counter()
    cases = [("gru", "val", VAL_SEEDS), ("gru blind", "val", VAL_SEEDS), ("rrt", "train", 0),
             ("teacher", "train", 0)]
    counts = {"gru": (2, 4, 6), "gru blind": (2, 4, 6), "rrt": (2, 4), "teacher": (2, 4)}
    jobs_list = [(w, n, sp, s0 + i) for w, sp, s0 in cases for n in counts[w] for i in range(runs)]
    ok = parallel(ablation_one, jobs_list, jobs, "ablation")
    md = [f"## Roundabout ablations ({runs} episodes per cell)\n",
          "Command: `python benchmarks/roundabout.py --ablation`. DeRRT*/GRU with the shipped model and "
          "its settings on **val**, seeing the agents or not (they stay obstacles in the snapshot either "
          "way); the training teacher (RRT* among the agents' next 6 moves) against plain RRT* on "
          "**train** instances.\n",
          "| planner | split | " + " | ".join(f"{n} agents" for n in (2, 4, 6)) + " |", "|---|---|---:|---:|---:|"]
    for w, sp, _ in cases:
        cells = []
        for n in (2, 4, 6):
            got = [o for (w2, n2, _, _), o in zip(jobs_list, ok) if w2 == w and n2 == n]
            cells.append(f"{np.mean(got):.2f}" if got else "—")
        md.append(f"| {w} | {sp} | " + " | ".join(cells) + " |")
    md.append(f"\n(wall time {time.perf_counter() - t0:.0f} s)")
    text = "\n".join(md) + "\n"
    write_report((RESULTS / "roundabout_ablation.md"), text)
    print(text)
    return 0


def val_episode(model_file: str, n: int, i: int, k: int, weight: float) -> bool:
    """One val episode of the model saved in ``model_file`` at (k, classic weight)."""
    sc = roundabout(n, "val", VAL_SEEDS + i)
    return derrt.simulate(sc, shipped(model_file), samples_per_step=100, seed=VAL_SEEDS + i, k=k,
                          classic_weight=weight).success


def val_row(label: str, model_file: str, runs: int, jobs: int, k: int, weight: float,
            first: int = 0) -> tuple[str, list]:
    """A report row: success on ``runs`` val episodes per agent count (from val seed
    ``VAL_SEEDS + first``), and their mean."""
    calls = [(model_file, n, first + i, k, weight) for n in AGENTS for i in range(runs)]
    ok = np.array(parallel(val_episode, calls, jobs, label), dtype=float).reshape(len(AGENTS), runs)
    cells = " | ".join(f"{v:.2f}" for v in ok.mean(axis=1))
    return f"| {label} | {cells} | {ok.mean():.3f} |", ok.mean(axis=1).tolist()


def dagger_rounds(model_name: str, rounds: int, episodes: int, runs: int, jobs: int, foresight: bool,
                  gate: bool, out: Path) -> int:
    """DAgger for a per-agent model from the shipped teacher traces; each round on val."""
    from derrt.dagger import dagger
    from derrt.models.training import RECIPES, recipe_steering
    from derrt.observers import Agents
    from derrt.traces import TraceSet

    recipe = RECIPES[model_name]
    if (foresight or gate) and model_name != "roundabout_gru":
        raise SystemExit("--foresight and --gate are the GRU's (the HMM emits four of the pair's features and "
                         "mixes its pairs equally)")
    k, weight = recipe.steering["k"], recipe.steering["classic_weight"]

    def build():
        model = recipe.build()
        if foresight or gate:
            model = type(model)(Agents(foresight=foresight), gate=gate,
                                **{n: getattr(model, n) for n in ("epochs", "patience", "seed")})
        model.progress = False
        return model

    out.mkdir(parents=True, exist_ok=True)
    tag = model_name + ("_foresight" if foresight else "") + ("_gate" if gate else "")
    flags = (" --foresight" if foresight else "") + (" --gate" if gate else "")
    what = " and ".join(w for w, on in (("foresight features", foresight), ("a learned gate", gate)) if on)
    t0 = time.perf_counter()
    md = [f"## DAgger for {model_name}{' with ' + what if what else ''}: each round on val\n",
          f"Command: `python benchmarks/roundabout.py --dagger {model_name} --rounds {rounds} --episodes "
          f"{episodes} --runs {runs}{flags}`. Round 0 is the model fitted on the teacher's "
          f"traces ({RESULTS.name}/roundabout_train_traces.npz); round r adds the teacher's paths from the "
          f"states the round-(r - 1) model reached on {episodes} new train episodes (1-4 agents), and refits "
          f"on everything. Success on {runs} val episodes per agent count (seeds {VAL_SEEDS}-"
          f"{VAL_SEEDS + runs - 1}), k = {k}, classic weight {weight}.\n",
          "| round | traces | student success on its rollouts | " + " | ".join(f"{n} agents" for n in AGENTS)
          + " | mean |", "|---|---:|---:|" + "---:|" * len(AGENTS) + "---:|"]

    def on_round(r, model, traces):
        path = out / f"{tag}_round{r}.npz"
        model.steering_ = recipe_steering(model_name, model)          # what --val-models reads
        model.save(path)
        row, _ = val_row(f"round {r}", str(path), runs, jobs, k, weight)
        rollouts = traces.meta.get("student_successes_last", "—")
        md.append(row.replace(f"| round {r} |", f"| {r} | {len(traces)} | {rollouts} |", 1))
        print(md[-1], f"({time.perf_counter() - t0:.0f} s)", flush=True)
        traces.save(out / f"{tag}_round{r}_traces.npz")

    base = TraceSet.load(RESULTS / "roundabout_train_traces.npz")
    dagger(build, base, rounds, episodes, on_round=on_round, n_jobs=jobs, progress=False, k=k,
           classic_weight=weight)
    md.append(f"\n(wall time {time.perf_counter() - t0:.0f} s)")
    text = "\n".join(md) + "\n"
    write_report(RESULTS / f"roundabout_dagger_{tag}.md", text)
    print(text)
    return 0


def val_models(files: list[str], runs: int, first: int, jobs: int) -> int:
    """Model files side by side on the same val episodes, each at its carried settings."""
    t0 = time.perf_counter()
    md = [f"## Roundabout models on val ({runs} episodes per agent count, val seeds {VAL_SEEDS + first}-"
          f"{VAL_SEEDS + first + runs - 1})\n",
          f"Command: `python benchmarks/roundabout.py --val-models {','.join(files)} --runs {runs} "
          f"--first {first}`. "
          "Each model at its carried k and classic weight; the same episodes for every model.\n",
          "| model | k | classic weight | " + " | ".join(f"{n} agents" for n in AGENTS) + " | mean |",
          "|---|---:|---:|" + "---:|" * len(AGENTS) + "---:|"]
    for f in files:
        s = shipped(f).steering_
        row, _ = val_row(f, f, runs, jobs, s.k, s.classic_weight, first)
        md.append(row.replace(f"| {f} |", f"| {Path(f).stem} | {s.k} | {s.classic_weight} |", 1))
        print(md[-1], flush=True)
    md.append(f"\n(wall time {time.perf_counter() - t0:.0f} s)")
    text = "\n".join(md) + "\n"
    write_report(RESULTS / "roundabout_val_models.md", text)
    print(text)
    return 0


def paired() -> int:
    """DeRRT* against RRT* on the same test episodes, from the Table II CSV (no planning)."""
    rows = list(csv.DictReader(open(RESULTS / "roundabout.csv")))
    ok = {(r["planner"], int(r["agents"]), int(r["instance"])): r["outcome"] == "success" for r in rows}
    rng = np.random.default_rng(0)
    md = ["## Table II, paired: DeRRT* against RRT* on the same test episodes\n",
          "Command: `python benchmarks/roundabout.py --paired` (reads `roundabout.csv`). Difference of "
          "success rates with a 95% bootstrap interval (5,000 resamples of the episodes), and the episodes "
          "only one of the two planners solved.\n",
          "| planner | agents | success − RRT*'s | 95% CI | solved by it only | by RRT* only |",
          "|---|---:|---:|---:|---:|---:|"]
    for p in MODELS:
        for n in AGENTS:
            ids = sorted(i for (q, m, i) in ok if q == p and m == n and ("RRT*", n, i) in ok)
            if not ids:
                continue
            d = np.array([ok[(p, n, i)] - ok[("RRT*", n, i)] for i in ids], dtype=float)
            boot = d[rng.integers(0, len(d), (5000, len(d)))].mean(axis=1)
            lo, hi = np.percentile(boot, [2.5, 97.5])
            md.append(f"| {p} | {n} | {d.mean():+.2f} | {lo:+.2f} to {hi:+.2f} | {int((d > 0).sum())} | "
                      f"{int((d < 0).sum())} |")
    text = "\n".join(md) + "\n"
    write_report((RESULTS / "roundabout_paired.md"), text)
    print(text)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="8 episodes per agent count (joint: 1)")
    ap.add_argument("--runs", type=int, default=None,
                    help="test episodes per agent count (default 100; 30 with --equal-time)")
    ap.add_argument("--joint-runs", type=int, default=50,
                    help="test episodes per agent count for RRT*-joint (default 50: ~20 s each)")
    ap.add_argument("--planners", default=",".join(PLANNERS), help="comma-separated subset of the planners")
    ap.add_argument("--sweep", choices=("hmm", "gru"), default=None)
    ap.add_argument("--ablation", action="store_true", help="the GRU blind to the agents; the teacher")
    ap.add_argument("--paired", action="store_true", help="DeRRT* against RRT* per episode, from the CSV")
    ap.add_argument("--equal-time", action="store_true",
                    help="time split and RRT* at DeRRT*'s planning time (--runs per agent count, default 30)")
    ap.add_argument("--dagger", default=None, choices=tuple(MODELS.values()),
                    help="DAgger rounds for this per-agent model, each round's model on val")
    ap.add_argument("--rounds", type=int, default=2, help="DAgger rounds after round 0 (default 2)")
    ap.add_argument("--episodes", type=int, default=200, help="student episodes per DAgger round (default 200)")
    ap.add_argument("--foresight", action="store_true", help="with --dagger: the Agents observer's foresight "
                    "features")
    ap.add_argument("--forecast", action="store_true", help="with --equal-time: also DeRRT*/GRU and RRT* "
                    "replanning among the agents' forecast capsules")
    ap.add_argument("--gate", action="store_true", help="with --dagger: the GRU's learned gate over the pairs")
    ap.add_argument("--out", type=Path, default=Path("dagger_models"),
                    help="with --dagger: where each round's model and traces go (default ./dagger_models)")
    ap.add_argument("--val-models", default=None,
                    help="comma-separated model files (or shipped names) compared on the same val episodes")
    ap.add_argument("--first", type=int, default=0, help="with --val-models: the first val episode (default 0)")
    ap.add_argument("--jobs", type=int, default=-1)
    add_run_options(ap)
    args = ap.parse_args()
    use_scheduler(args.scheduler)

    RESULTS.mkdir(exist_ok=True)
    if args.sweep:
        return sweep(args.sweep, 24, args.jobs)
    if args.ablation:
        return ablation(40, args.jobs)
    if args.val_models:
        return val_models(args.val_models.split(","), args.runs or 30, args.first, args.jobs)
    if args.dagger:
        return dagger_rounds(args.dagger, args.rounds, args.episodes, args.runs or 30, args.jobs, args.foresight,
                             args.gate, args.out)
    if args.paired:
        return paired()
    if args.equal_time:
        return equal_time(args.runs or 30, args.jobs, args.forecast)
    t0 = time.perf_counter()
    planners = [p for p in args.planners.split(",") if p]
    unknown = sorted(set(planners) - set(ALL_PLANNERS))
    if unknown:
        ap.error(f"unknown planners {unknown}; choose from {list(ALL_PLANNERS)}")
    runs = 8 if args.quick else (args.runs or 100)
    joint_runs = 1 if args.quick else min(args.joint_runs, runs)
    todo = [(p, n, i) for p in planners for n in AGENTS for i in range(joint_runs if p == "RRT*-joint" else runs)]
    # the slow joint episodes first, so the workers finish together
    todo.sort(key=lambda job: job[0] != "RRT*-joint")
    rows = parallel(run_one, [(p, n, "test", i) for p, n, i in todo], args.jobs, "Table II episodes")
    rows.sort(key=lambda r: (ALL_PLANNERS.index(r["planner"]), r["agents"], r["instance"]))
    # a subset of the planners writes its own files, so Table II's full files are kept
    suffix = ("_quick" if args.quick else "") + ("" if set(planners) == set(PLANNERS) else
                                                 "_" + "_".join(re.sub(r"[^a-z0-9]+", "-", p.lower()).strip("-")
                                                                for p in planners))
    save_rows(RESULTS / f"roundabout{suffix}.csv", rows, args.ompl_log, time.perf_counter() - t0)
    cmd = "python benchmarks/roundabout.py" + (" --quick" if args.quick else "") \
        + ("" if set(planners) == set(PLANNERS) else f" --planners {shlex.quote(args.planners)}")
    settings = ", ".join(f"{p} {carried(p)}" for p in MODELS)
    md = [f"## Table II: roundabout, {runs} test episodes per agent count"
          + (f" ({joint_runs} for RRT*-joint)" if joint_runs != runs and "RRT*-joint" in planners else "") + "\n",
          f"Command: `{cmd}`. Samples per replanning step: "
          + ", ".join(f"{p} {SAMPLES[p]}" for p in planners) + f". DeRRT*: {settings} (chosen on val). "
          "Success with a 95% Wilson interval; length: mean ± standard error over successful episodes "
          "(n = their number). Paper's figures in brackets.\n",
          "| planner | agents | success | 95% CI | paper | path length (n) | collisions | timeouts | "
          "planning s / episode |",
          "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for p in planners:
        for j, n in enumerate(AGENTS):
            rs = [r for r in rows if r["planner"] == p and r["agents"] == n]
            ok = sum(r["outcome"] == "success" for r in rs)
            lo, hi = wilson(ok, len(rs))
            m, se, n_ok = length_stat(rs)
            length = f"{m:.2f} ± {se:.2f} ({n_ok})" if n_ok > 1 else (f"{m:.2f} (1)" if n_ok else "—")
            if p == "DeRRT*/GRU":
                length += f" [{PAPER_GRU_LENGTH[j]}]"
            crashes = sum(r["outcome"] == "collision" for r in rs)
            timeouts = sum(r["outcome"] == "timeout" for r in rs)
            t = np.mean([r["planning_time_s"] for r in rs])
            paper = f"{PAPER[p][j]:.2f}" if p in PAPER else "—"
            md.append(f"| {p} | {n} | {ok / len(rs):.2f} | {lo:.2f}–{hi:.2f} | {paper} | {length} | "
                      f"{crashes} | {timeouts} | {t:.2f} |")
    lengths = RESULTS / f"roundabout_length{suffix}.png"
    length_figure(lengths, rows, planners)
    md.append(f"\nPath length against the number of agents: `{lengths.relative_to(RESULTS.parent.parent)}`.")
    if "DeRRT*/GRU" in planners:
        fig = RESULTS / f"roundabout_episode{suffix}.png"
        outcome = trajectory_figure(fig, "DeRRT*/GRU", 6, 0)
        md.append(f"One 6-agent DeRRT*/GRU episode (test 0, {outcome}) at mid-time and at the end: "
                  f"`{fig.relative_to(RESULTS.parent.parent)}`.")
    md.append(f"\n(wall time {time.perf_counter() - t0:.0f} s)")
    text = "\n".join(md) + "\n"
    write_report((RESULTS / f"roundabout{suffix}.md"), text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
