"""A polygon body in SE(2) on the office floors (``derrt.envs.floor``): derrt's planners and OMPL's.

Protocol:
- instances ``floor("test", i)`` for i in 0..``--instances``-1 (the family's **test** split,
  fixed seeds; the default 0.6 m x 0.4 m body, doors it must turn to pass, goal radius
  0.2 m and the default heading tolerance, the floors' step, 0.5 m); ``--seeds S`` runs per instance, run
  ``r = S * i + s`` planned with seed ``r`` (so with one seed per instance, seed = instance).
  Every planner sees the same runs; the report says how many. ``--maps FILES`` plans held-out
  map files instead (``MapQueries`` with the default body: test-split pose queries 2-12 m
  apart where the body fits at both ends; the report is ``footprint_maps.md``).
- planners: derrt's RRT* (the classic steer), ``CueSteer`` (RRT* pulled along the
  distance-to-goal field), DeRRT* with the shipped ``footprint_gru`` when it is shipped
  (its carried settings; skipped with a note otherwise), and with ``--native`` OMPL's
  RRT*, BIT*, RRT-Connect and KPIECE1 in C++ (``benchmarks/ompl_footprint.py``, needs
  ``apt-get install libompl-dev cmake g++``; skipped with a note when missing).
- **equal samples**: one derrt run per planner and run up to the largest sample budget,
  ``checkpoints=`` giving every smaller budget from it (a run is a prefix of any longer run
  with the same seed); native RRT* runs once per budget. Success with a 95% Wilson
  interval, the cost of the solved runs (mean ± standard deviation), time per iteration.
- **valid moves and collision checks**: from the same derrt runs, the valid-move fraction
  ``valid / (valid + rejected)`` at each budget, and at the largest budget the collision
  checks (states and motions) and placed poses per iteration and the share of the plan's
  wall time spent in collision checking. That share is measured in the run itself: while a
  samples-budget run plans, the public checks of ``FootprintChecker`` (``states_valid``,
  ``motions_valid``, ``motion_valid``: every way the planner asks) are wrapped, at class
  level in the worker process, by a clock that adds their time (outermost call only). The
  planner's arguments are unchanged (no ``checker=``, which would change how a model's
  map is read) and a samples run has no deadline, so the tree is the one an untimed run
  with that seed grows; the clock adds two ``perf_counter`` calls to checks of tens of µs.
  Equal-time runs are never clocked.
- **equal wall time**: ``time_limit=`` of ``TIMES`` seconds counted from the call, setup
  (the checker, the distance field, a model's binding) included; the floor's world is built
  anew for every run (``floor()``), so nothing carries over from the run before. Each
  worker process first plans a few samples on a val floor, so the first timed run does not
  pay for imports. Success (Wilson), median first-solution time [IQR] from the call, cost.
- **every path is validated** by a dense sweep independent of derrt's geometry (the test
  suite's ``sweep_clear``, vectorised: the body placed by its own rotation, shapely's
  exact ``intersects``, no point of the body moving more than a tenth of the margin
  between samples), plus the endpoints (the start pose; the goal's radius and heading
  tolerance for a solution). derrt: every run's final path, an unsolved run's path to its
  closest node included; native: every claimed solution. An invalid derrt path is a bug:
  the report's "invalid paths" line must read 0; an invalid native solution counts unsolved.

    python benchmarks/footprint.py --native         # 20 instances, derrt's and OMPL's (about 7 min on 2 cores)
    python benchmarks/footprint.py                  # derrt's planners alone (about 4 min)
    python benchmarks/footprint.py --quick          # 3 instances, small budgets (about 15 s)
    python benchmarks/footprint.py --maps derrt/sample_maps/office.yaml --native   # held-out map files
    python benchmarks/footprint.py --instances 40 --seeds 2 --samples 1000,4000 --times 1   # other sizes

Results: ``benchmarks/results/footprint.md`` (the report, stamped with the command line) and
``footprint.csv`` (a row per run and budget; a samples run has a row per checkpoint, and only
its last row, the run's end, carries the path's ``valid`` and the run's check counters);
``--quick`` writes ``footprint_quick.{md,csv}``.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import shapely
from common import add_run_options, fmt, parallel, save_rows, shipped, use_scheduler, wilson, write_report

import derrt
from derrt.envs import floor
from derrt.footprint_checker import FootprintChecker
from derrt.models import pretrained

RESULTS = Path(__file__).resolve().parent / "results"
SPLIT = "test"
INSTANCES = 20
SAMPLES = (500, 1000, 2000, 4000, 8000, 16000)
TIMES = (0.5, 2.0)
QUICK = {"instances": 3, "samples": (250, 500, 1000, 2000), "times": (0.2, 0.5)}
MODEL = "footprint_gru"
#: planner -> how it plans (the cue steer, a shipped model's name)
SPECS: dict[str, dict] = {"RRT*": {}, "CueSteer": {"cue": True}, f"DeRRT* {MODEL}": {"model": MODEL}}
NATIVE = ("RRTstar", "BITstar", "RRTConnect", "KPIECE1")
NATIVE_PER_SAMPLE = ("RRTstar",)
MANY = 10_000_000               # the sample cap of a time-limited run: never the limit
#: The public checks the planner calls, clocked during a samples run (module docstring).
CHECKS = ("states_valid", "motions_valid", "motion_valid")
TOL = 1e-9


# -- the independent validator ------------------------------------------------------
def sweep_clear(problem: derrt.Problem, path: np.ndarray, spacing: float | None = None) -> bool:
    """Whether the footprint swept along ``path`` (poses; each motion translating along the
    segment and turning the shorter way, at constant rates) stays in bounds and meets no
    obstacle, by dense sampling of the placed polygon: no point of the body moves more than
    ``spacing`` (default a tenth of its margin) between two samples. The logic of
    tests/helpers.py's ``sweep_clear``, vectorised; the body is placed by this function's own
    rotation (not derrt's), and shapely judges the contact exactly."""
    fp = problem.footprint
    spacing = fp.margin / 10.0 if spacing is None else spacing
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or not len(path):
        return False
    poses = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        turn = (b[2] - a[2] + np.pi) % (2 * np.pi) - np.pi
        travel = float(np.hypot(*(b[:2] - a[:2])) + fp.radius * abs(turn))
        t = np.linspace(0.0, 1.0, max(int(np.ceil(travel / spacing)), 1) + 1)[1:, None]
        poses.append(np.hstack([a[:2] + t * (b[:2] - a[:2]), a[2] + t * turn]))
    poses = np.concatenate(poses)
    (x0, x1), (y0, y1) = problem.world.bounds.tolist()
    if not ((poses[:, 0] >= x0) & (poses[:, 0] <= x1) & (poses[:, 1] >= y0) & (poses[:, 1] <= y1)).all():
        return False
    union = problem.world.obstacle_union
    if union.is_empty:
        return True
    shapely.prepare(union)
    body = np.asarray(fp.points, dtype=float)
    for lo in range(0, len(poses), 20_000):
        chunk = poses[lo:lo + 20_000]
        c, s = np.cos(chunk[:, 2:3]), np.sin(chunk[:, 2:3])
        ring = np.stack([chunk[:, 0:1] + c * body[:, 0] - s * body[:, 1],
                         chunk[:, 1:2] + s * body[:, 0] + c * body[:, 1]], axis=-1)
        if shapely.intersects(union, shapely.polygons(ring)).any():
            return False
    return True


def _turn(a: float, b: float) -> float:
    return abs((b - a + math.pi) % (2 * math.pi) - math.pi)


def check_path(problem: derrt.Problem, path, solved: bool) -> str:
    """"" for a valid path, else why not: it does not start at the start pose, a solution
    ends outside the goal region, or the dense sweep meets an obstacle or leaves the bounds."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or not len(path):
        return "no path"
    atol = TOL * problem.world.diagonal
    s, g = problem.start, problem.goal
    if np.hypot(*(path[0, :2] - s[:2])) > atol or _turn(path[0, 2], s[2]) > TOL:
        return "start"
    if solved and (np.hypot(*(path[-1, :2] - g[:2])) > problem.goal_radius * (1 + TOL) + atol
                   or _turn(path[-1, 2], g[2]) > problem.heading_tolerance * (1 + TOL)):
        return "goal"
    return "" if sweep_clear(problem, path) else "sweep"


# -- derrt's runs -----------------------------------------------------------------
class CheckClock:
    """The time, calls and placed poses of the clocked checks (outermost calls only)."""

    def __init__(self) -> None:
        self.seconds, self.calls, self.poses, self.depth = 0.0, 0, 0, 0


@contextmanager
def timed_checks():
    """While inside: every FootprintChecker's public checks (CHECKS) add their wall time to
    the yielded :class:`CheckClock` (module docstring); restored on the way out."""
    clock = CheckClock()
    saved = {name: FootprintChecker.__dict__.get(name) for name in CHECKS}

    def timed(inner):
        @functools.wraps(inner)
        def wrapper(self, *args, **kwargs):
            if clock.depth:
                return inner(self, *args, **kwargs)
            clock.depth, poses, t = 1, self.poses_checked, time.perf_counter()
            try:
                return inner(self, *args, **kwargs)
            finally:
                clock.seconds += time.perf_counter() - t
                clock.calls += 1
                clock.poses += self.poses_checked - poses
                clock.depth = 0
        return wrapper

    for name in CHECKS:
        setattr(FootprintChecker, name, timed(getattr(FootprintChecker, name)))
    try:
        yield clock
    finally:
        for name, original in saved.items():
            if original is None:
                delattr(FootprintChecker, name)
            else:
                setattr(FootprintChecker, name, original)


#: Held-out map files (``--maps``): pose queries for the floors' default body, start and goal this far apart (m).
MAP_DISTANCE = (2.0, 12.0)


def scenario(instance: int, maps: str | None = None):
    """Instance ``instance`` of the test split: a floor, or a pose query on the map files ``maps``
    (the queries' maps load once per process)."""
    if maps is None:
        return floor(SPLIT, instance)
    from derrt.envs.floors import DEFAULT_FOOTPRINT, GOAL_RADIUS, STEP_SIZE
    from derrt.envs.map_files import MapQueries

    queries = MapQueries(maps, step_size=STEP_SIZE, goal_radius=GOAL_RADIUS, distance=MAP_DISTANCE,
                         footprint=DEFAULT_FOOTPRINT)
    return queries(SPLIT, instance)


def model_shipped() -> bool:
    return MODEL in pretrained()


def plan_kwargs(spec: dict, sc) -> dict:
    """How a planner plans: the floor's step, the cue steer, or a shipped model with its
    carried settings (its own step, the floor's when it carries none)."""
    if "model" in spec:
        model = shipped(spec["model"])
        step = getattr(getattr(model, "steering_", None), "step_size", None)
        return {"model": model, **({} if step is not None else {"step_size": sc.step_size})}
    kwargs: dict = {"step_size": sc.step_size}
    if spec.get("cue"):
        kwargs["steer"] = derrt.CueSteer()
    return kwargs


_warm: set = set()


def warm_up(planner: str) -> None:
    """Once per process and planner: a few samples on a val floor, so that no timed run pays
    for imports and first calls."""
    if planner not in _warm:
        sc = floor("val", 0)
        derrt.plan(sc.problem, max_samples=64, seed=0, **plan_kwargs(SPECS[planner], sc))
        _warm.add(planner)


def _num(v, digits: int = 5):
    return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else round(float(v), digits)


def run_derrt(planner: str, instance: int, seed: int, budget: str, amounts: tuple,
              maps: str | None = None) -> list[dict]:
    """One derrt run: at the samples budget up to max(amounts) with a row per checkpoint, or
    one row at the time limit amounts[0]. Every run's final path is validated."""
    warm_up(planner)
    sc = scenario(instance, maps)
    p = sc.problem
    kwargs = plan_kwargs(SPECS[planner], sc)
    clock = None
    t0 = time.perf_counter()
    if budget == "samples":
        with timed_checks() as clock:
            r = derrt.plan(p, max_samples=max(amounts), checkpoints=tuple(sorted(amounts)), seed=seed, **kwargs)
    else:
        r = derrt.plan(p, max_samples=MANY, time_limit=amounts[0], seed=seed, **kwargs)
    wall = time.perf_counter() - t0
    s = r.stats
    why = check_path(p, r.path, r.solved)
    base = {"planner": planner, "instance": instance, "seed": seed, "budget": budget}
    final = {"solved": int(r.solved and not why), "cost": _num(r.cost if r.solved else None, 6),
             "time_s": _num(s.setup_time_s + s.time_s), "samples": s.samples,
             "first_time_s": _num(s.first_solution_time), "first_sample": s.first_solution_sample or "",
             "valid": int(not why), "invalid_why": why, "path_solved": int(r.solved),
             "valid_moves": s.valid_moves, "rejected_moves": s.rejected_moves,
             "valid_move_fraction": _num(s.valid_move_fraction, 4), "collision_checks": s.collision_checks,
             "state_checks": s.state_checks, "motion_checks": s.motion_checks, "nodes": s.nodes,
             "setup_s": _num(s.setup_time_s), "loop_s": _num(s.time_s), "wall_s": _num(wall)}
    if budget == "time":
        return [{**base, "amount": amounts[0], **final}]
    final.update(check_s=_num(clock.seconds), check_calls=clock.calls, poses_checked=clock.poses,
                 check_share=_num(clock.seconds / wall, 4))
    rows = []
    reached = {c.samples: c for c in s.checkpoints}
    for b in sorted(amounts):
        c = reached.get(b)
        if c is None:   # a run that never started (an invalid start or goal): unsolved at every budget
            rows.append({**base, "amount": b, "solved": 0, "cost": "", "time_s": final["time_s"],
                         "samples": s.samples, "first_time_s": "", "valid": ""})
            continue
        moves = c.valid_moves + c.rejected_moves
        first = s.first_solution_sample is not None and s.first_solution_sample <= c.samples
        row = {**base, "amount": c.samples, "solved": int(math.isfinite(c.cost)),
               "cost": _num(c.cost, 6), "time_s": _num(c.time_s), "samples": c.samples,
               "first_time_s": _num(s.first_solution_time) if first else "",
               "first_sample": s.first_solution_sample if first else "",
               "valid": "", "valid_moves": c.valid_moves, "rejected_moves": c.rejected_moves,
               "valid_move_fraction": _num(c.valid_moves / moves if moves else None, 4), "nodes": c.nodes}
        if c.samples == s.samples:   # the run's end: its path was checked, its counters are the run's
            row.update({k: v for k, v in final.items() if k not in row or k in ("valid", "solved", "cost")})
            row["time_s"] = final["time_s"]
        rows.append(row)
    return rows


# -- native runs ------------------------------------------------------------------
def run_native(problems: list, steps: list, runs_per: list[tuple[int, int]], samples, times,
               jobs: int) -> tuple[list[dict], str]:
    """OMPL's planners, natively (benchmarks/ompl_footprint.py), every claimed solution checked
    by the dense sweep; ([], a note) when the module or OMPL is missing."""
    try:
        import ompl_footprint
    except ImportError as error:
        return [], f"native OMPL rows skipped: benchmarks/ompl_footprint.py did not import ({error})"
    runs, meta = [], []
    for i, seed in runs_per:
        for name in NATIVE:
            for t in times:
                runs.append(ompl_footprint.Run(i, name, "time", t, seed))
                meta.append((i, seed))
            if name in NATIVE_PER_SAMPLE:
                for b in samples:
                    runs.append(ompl_footprint.Run(i, name, "samples", b, seed))
                    meta.append((i, seed))
    try:
        ompl_footprint.build()
        got = ompl_footprint.run_native(problems, steps, runs, jobs=jobs)
    except (SystemExit, OSError, RuntimeError) as error:
        return [], f"native OMPL rows skipped: the runner could not build or run ({error})"
    rows = []
    for run, (i, seed), g in zip(runs, meta, got):
        path = g.get("path")
        claimed = bool(g.get("solved")) or g.get("valid") == 0          # a solution the runner returned
        why = ""
        if claimed:
            why = "runner" if g.get("valid", 1) == 0 else ""
            checked = check_path(problems[i], path, True) if path is not None and len(path) else "no path"
            why = why or checked
        samples_done = g.get("samples")
        checks = g.get("checks", g.get("collision_checks"))
        rows.append({"planner": f"OMPL {run.planner}", "instance": i, "seed": seed, "budget": run.budget,
                     "amount": run.amount, "solved": int(claimed and not why),
                     "cost": _num(g.get("cost") if claimed and not why else None, 6),
                     "time_s": _num(g.get("time_s")), "samples": "" if samples_done is None else samples_done,
                     "first_time_s": _num(g.get("first_time_s")) if claimed and not why else "",
                     "valid": int(not why) if claimed else "", "invalid_why": why, "path_solved": int(claimed),
                     "valid_move_fraction": "", "collision_checks": "" if checks is None else checks,
                     **{k: g.get(k, "") for k in ("state_checks", "motion_checks", "poses_checked")}})
    return rows, ""


# -- tables -----------------------------------------------------------------------
def _f(v) -> float:
    return math.nan if v in ("", None) else float(v)


def _mean_std(x) -> str:
    x = np.asarray([v for v in x if math.isfinite(v)], dtype=float)
    if not len(x):
        return "—"
    return fmt(float(x.mean()), float(x.std(ddof=1)) if len(x) > 1 else math.nan)


def _solved(k: int, n: int) -> str:
    if not n:
        return "—"
    lo, hi = wilson(k, n)
    return f"{k}/{n} ({100 * lo:.0f}–{100 * hi:.0f}%)"


def _select(rows, planner, budget, amount=None):
    return [r for r in rows if r["planner"] == planner and r["budget"] == budget
            and (amount is None or math.isclose(float(r["amount"]), amount))]


def _median(x, digits: int = 0) -> str:
    return f"{np.median(x):.{digits}f}" if len(x) else "—"


def _median_iqr_ms(x) -> str:
    x = [v for v in x if math.isfinite(v)]
    if not x:
        return "—"
    q1, q2, q3 = np.percentile(x, [25, 50, 75]) * 1000
    return f"{q2:.0f} ms [{q1:.0f}–{q3:.0f}]"


def invalid_line(rows: list[dict]) -> tuple[str, int, int]:
    """The report's "invalid paths" line, and the derrt and native counts of invalid paths."""
    checked = [r for r in rows if r.get("valid") != ""]
    ours = [r for r in checked if not r["planner"].startswith("OMPL ")]
    theirs = [r for r in checked if r["planner"].startswith("OMPL ")]
    bad_ours = [r for r in ours if not r["valid"]]
    bad_theirs = [r for r in theirs if not r["valid"]]

    def detail(bad):
        if not bad:
            return ""
        reasons = {}
        for r in bad:
            reasons[r["invalid_why"]] = reasons.get(r["invalid_why"], 0) + 1
        return " (" + ", ".join(f"{v} {k}" for k, v in reasons.items()) + ")"

    line = (f"**Invalid paths: {len(bad_ours) + len(bad_theirs)}** by the dense sweep — derrt "
            f"{len(bad_ours)}{detail(bad_ours)} of {len(ours)} paths (every run's final path, unsolved ones' "
            f"included: {sum(r['path_solved'] for r in ours)} solutions)")
    line += (f", native {len(bad_theirs)}{detail(bad_theirs)} of {len(theirs)} claimed solutions (an invalid "
             "one counts unsolved)." if theirs else ".")
    return line, len(bad_ours), len(bad_theirs)


def report(rows: list[dict], planners: list[str], n_runs: int, samples, times, notes: list[str]) -> list[str]:
    native = [p for p in dict.fromkeys(r["planner"] for r in rows) if p.startswith("OMPL ")]
    top = max(samples)
    lines = [invalid_line(rows)[0], ""]
    lines += [f"{n_runs} runs per planner and budget." + "".join(f" {n}." for n in notes if n), ""]

    # 1. equal samples
    per_sample = planners + [p for p in native if p[5:] in NATIVE_PER_SAMPLE]
    lines += ["## Success against samples (equal samples)", "",
              f"Solved of {n_runs} runs (95% Wilson interval) at each sample budget; derrt's from one run "
              "per planner and run, read at checkpoints, OMPL RRT* one run per budget.", "",
              "| planner | " + " | ".join(f"{b} samples" for b in samples) + " |",
              "|---|" + "---:|" * len(samples)]
    for p in per_sample:
        cells = [_solved(sum(int(r["solved"]) for r in rs), len(rs))
                 for rs in (_select(rows, p, "samples", b) for b in samples)]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    lines += ["", "Cost of the solved runs (path length in SE(2)'s metric: mean ± standard deviation, solved "
              "runs in brackets):", "",
              "| planner | " + " | ".join(f"{b} samples" for b in samples) + " |",
              "|---|" + "---:|" * len(samples)]
    for p in per_sample:
        cells = []
        for b in samples:
            costs = [_f(r["cost"]) for r in _select(rows, p, "samples", b) if int(r["solved"])]
            cells.append(f"{_mean_std(costs)} ({len(costs)})" if costs else "—")
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    lines += ["", f"Time per iteration at {top} samples (medians over the runs): the planning loop alone, and "
              "the whole call (setup included; OMPL's as its runner measures it).", "",
              "| planner | µs / iteration (loop) | µs / iteration (call) | setup (ms) |", "|---|---:|---:|---:|"]
    for p in per_sample:
        rs = [r for r in _select(rows, p, "samples", top) if _f(r["samples"]) > 0]
        call = [_f(r["time_s"]) / _f(r["samples"]) * 1e6 for r in rs]
        loop = [_f(r["loop_s"]) / _f(r["samples"]) * 1e6 for r in rs if r.get("loop_s", "") != ""]
        setup = [_f(r["setup_s"]) * 1e3 for r in rs if r.get("setup_s", "") != ""]
        lines.append(f"| {p} | {_median(loop)} | {_median(call)} | {_median(setup, 1)} |")

    # 2. valid moves, checks and their time
    lines += ["", "## Valid moves, collision checks and their share of the time", "",
              "Valid-move fraction valid / (valid + rejected) at each budget (mean ± standard deviation over "
              "the runs):", "",
              "| planner | " + " | ".join(f"{b} samples" for b in samples) + " |",
              "|---|" + "---:|" * len(samples)]
    for p in planners:
        cells = [_mean_std([_f(r["valid_move_fraction"]) for r in _select(rows, p, "samples", b)])
                 for b in samples]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    lines += ["", f"At {top} samples: collision checks (states and motions) and placed poses per iteration, "
              "checks per millisecond of the call, the time of one check and of one placed pose, and the share "
              "of the call's wall time spent in collision checking (clocked in the run, module docstring). "
              f"OMPL's, counted by its runner: RRT* at {top} samples, the others at {max(times):g} s (no "
              "iteration count), no clock. Mean ± standard deviation over the runs.", "",
              "| planner | checks / iteration | poses / iteration | checks / ms | µs / check | µs / pose | "
              "collision share of the time |", "|---|---:|---:|---:|---:|---:|---:|"]

    def ratio(rs, num, den, scale=1.0):
        return _mean_std([scale * _f(r[num]) / _f(r[den]) for r in rs
                          if r.get(num, "") != "" and _f(r.get(den, "")) > 0])

    for p in planners:
        rs = _select(rows, p, "samples", top)
        share = _mean_std([100 * _f(r["check_share"]) for r in rs])
        cells = [ratio(rs, "collision_checks", "samples"), ratio(rs, "poses_checked", "samples"),
                 ratio(rs, "collision_checks", "wall_s", 1e-3), ratio(rs, "check_s", "collision_checks", 1e6),
                 ratio(rs, "check_s", "poses_checked", 1e6), share + " %" if share != "—" else share]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    for p in native:
        per_sample = p[5:] in NATIVE_PER_SAMPLE
        rs = _select(rows, p, "samples", top) if per_sample else _select(rows, p, "time", max(times))
        if any(r["collision_checks"] != "" for r in rs):
            cells = [ratio(rs, "collision_checks", "samples"), ratio(rs, "poses_checked", "samples"),
                     ratio(rs, "collision_checks", "time_s", 1e-3), "—", "—", "—"]
            lines.append(f"| {p} | " + " | ".join(cells) + " |")

    # 3. equal wall time
    lines += ["", "## Equal wall time (setup included)", "",
              "`time_limit=` from the call, setup included; first solution: median [IQR] over the solved runs, "
              "from the call; cost of the solved runs mean ± standard deviation.", "",
              "| limit | planner | solved | first solution | cost (solved) | median samples | µs / iteration |",
              "|---:|---|---:|---:|---:|---:|---:|"]
    for t in times:
        for p in planners + native:
            rs = _select(rows, p, "time", t)
            if not rs:
                continue
            k = sum(int(r["solved"]) for r in rs)
            firsts = [_f(r["first_time_s"]) for r in rs if int(r["solved"])]
            costs = [_f(r["cost"]) for r in rs if int(r["solved"])]
            done = [_f(r["samples"]) for r in rs if r["samples"] != ""]
            rate = [_f(r["time_s"]) / _f(r["samples"]) * 1e6 for r in rs if _f(r["samples"]) > 0]
            lines.append(f"| {t:g} s | {p} | {_solved(k, len(rs))} | {_median_iqr_ms(firsts)} | "
                         f"{_mean_std(costs)} | {f'{np.median(done):.0f}' if done else '—'} | "
                         f"{f'{np.median(rate):.0f}' if rate else '—'} |")
    return lines


# -- the whole benchmark ------------------------------------------------------------
def benchmark(instances: int, seeds: int = 1, samples=SAMPLES, times=TIMES, jobs: int = 2,
              native: bool = False, maps: str | None = None) -> tuple[list[str], list[dict], list[str]]:
    """Run everything; (the report's lines, the per-run rows, the notes printed on the way)."""
    notes = []
    planners = [p for p in SPECS if "model" not in SPECS[p] or model_shipped()]
    if f"DeRRT* {MODEL}" not in planners:
        notes.append(f"DeRRT* {MODEL} skipped: no shipped model {MODEL!r} (derrt.models.pretrained())")
    runs_per = [(i, seeds * i + s) for i in range(instances) for s in range(seeds)]
    calls = [(p, i, seed, "samples", tuple(samples), maps) for p in planners for i, seed in runs_per]
    calls += [(p, i, seed, "time", (t,), maps) for t in times for p in planners for i, seed in runs_per]
    rows = [row for rs in parallel(run_derrt, calls, jobs, "footprint") for row in rs]
    if native:
        sc = [scenario(i, maps) for i in range(instances)]
        native_rows, note = run_native([s.problem for s in sc], [s.step_size for s in sc], runs_per, samples,
                                       times, max(1, jobs if jobs > 0 else 2))
        rows += native_rows
        if note:
            notes.append(note)
    else:
        notes.append("native OMPL rows not run (add --native)")
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    return report(rows, planners, len(runs_per), samples, times, notes), rows, notes


def write_ompl_logs(out: str, rows: list[dict], seconds: float) -> None:
    """--ompl-log: one OMPL benchmark log per budget (ompl_log.write_log; run i is run i of every planner)."""
    from ompl_log import by_planner, write_log

    groups = dict.fromkeys((r["budget"], float(r["amount"])) for r in rows)
    for budget, amount in groups:
        rs = [r for r in rows if r["budget"] == budget and math.isclose(float(r["amount"]), amount)]
        what = f"{amount:g}_samples" if budget == "samples" else f"{amount:g}_s"
        path = Path(out).with_name(f"{Path(out).stem}_{what}.log")
        write_log(path, f"derrt_footprint_floor_{what}", by_planner(rs),
                  seconds_per_run=amount if budget == "time" else 0.0, total_seconds=seconds,
                  setup=f"derrt benchmarks/footprint.py: floor test instances, budget {what.replace('_', ' ')}.")
        print(f"wrote {path}")


def _shown(path: Path) -> str:
    """A path from the repository root where it lies inside it."""
    root = Path(__file__).resolve().parents[1]
    return str(path.relative_to(root)) if path.is_relative_to(root) else str(path)


def _budgets(kind):
    def parse(text: str) -> tuple:
        values = tuple(sorted(kind(v) for v in text.split(",") if v.strip()))
        if not values or values[0] <= 0:
            raise argparse.ArgumentTypeError(f"positive budgets, comma-separated: got {text!r}")
        return values
    return parse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--instances", type=int, default=INSTANCES, help=f"test floors (default {INSTANCES})")
    ap.add_argument("--seeds", type=int, default=1, help="runs per floor (default 1)")
    ap.add_argument("--quick", action="store_true",
                    help=f"{QUICK['instances']} floors, budgets {QUICK['samples']} samples and {QUICK['times']} s")
    ap.add_argument("--samples", type=_budgets(int), default=None,
                    help=f"sample budgets, comma-separated (default {','.join(map(str, SAMPLES))})")
    ap.add_argument("--times", type=_budgets(float), default=None,
                    help=f"time limits in seconds, comma-separated (default {','.join(map(str, TIMES))})")
    ap.add_argument("--native", action="store_true", help="also OMPL's planners natively (needs libompl-dev)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--maps", default=None,
                    help="held-out map files instead of the floors (a folder or a file, e.g. "
                         "derrt/sample_maps/office.yaml): test pose queries for the default body, start and goal "
                         f"{MAP_DISTANCE[0]:g}-{MAP_DISTANCE[1]:g} m apart; writes footprint_maps.md")
    add_run_options(ap)
    args = ap.parse_args(argv)
    use_scheduler(args.scheduler)
    RESULTS.mkdir(exist_ok=True)
    instances, samples, times = args.instances, SAMPLES, TIMES
    if args.quick:
        instances, samples, times = min(instances, QUICK["instances"]), QUICK["samples"], QUICK["times"]
    samples, times = args.samples or samples, args.times or times
    suffix = ("_maps" if args.maps else "") + ("_quick" if args.quick else "")
    t0 = time.perf_counter()
    lines, rows, _ = benchmark(instances, args.seeds, samples, times, args.jobs, args.native, args.maps)
    seconds = time.perf_counter() - t0
    csv_path = RESULTS / f"footprint{suffix}.csv"
    save_rows(csv_path, rows)
    if args.ompl_log:
        write_ompl_logs(args.ompl_log, rows, seconds)
    sc = scenario(0, args.maps)
    fp = sc.problem.footprint
    family = ("Floor family (`derrt.envs.floor`)" if args.maps is None else
              f"Held-out map files `{args.maps}` (`MapQueries`, pose queries {MAP_DISTANCE[0]:g}-"
              f"{MAP_DISTANCE[1]:g} m apart where the body fits)")
    head = [f"{family}, **{SPLIT}** instances 0..{instances - 1}, {args.seeds} seed(s) "
            f"each (seed = run index); body {fp.points.tolist()} (margin {fp.margin:.3f} m), goal radius "
            f"{sc.problem.goal_radius:g} m, heading tolerance {math.degrees(sc.problem.heading_tolerance):.0f}°, "
            f"step {sc.step_size:g} m; sample budgets {', '.join(map(str, samples))}, time limits "
            f"{', '.join(f'{t:g} s' for t in times)}. Wall time {seconds:.0f} s. Per-run rows: "
            f"`{_shown(csv_path)}`.", ""]
    out = RESULTS / f"footprint{suffix}.md"
    write_report(out, head + lines, title="A polygon body in SE(2) on office floors: derrt and OMPL")
    print("\n".join(head + lines))
    print(f"wrote {out} and {csv_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
