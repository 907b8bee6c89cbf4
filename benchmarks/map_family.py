"""Training on one's own maps, measured: half a family of maps to train on, the other half to test.

A user with many maps of one kind (the floors of one company's buildings) can train the
map model on their own maps (``derrt train occupancy_cue_gru --maps DIR``). This script
measures what that gives over the shipped general model, on maps of the same family it
never saw:

- **the family**: 16 furnished office floors, 256 x 256 cells (a grid of rooms 20-40
  cells across with walls 2 cells thick and doors 4-8 wide along a random spanning tree,
  each room holding 0-4 desks and cabinets: boxes 2-8 cells a side), drawn by this
  script from a fixed seed into ``benchmarks/family_maps/`` as MovingAI ``.map`` files
  -- not the procedural generator the shipped models learned on (128 x 128; other room
  sizes, wall thicknesses, doors; no furniture);
- **train**: floors 0-7, ``--traces`` RRT* traces (10,000 iterations each) on random
  queries there, the ``occupancy_cue_gru`` recipe (its step, carried settings and
  shortcut teacher);
- **test**: floors 8-15, ``--queries`` queries (stream ``test``; start and goal 30-100
  units apart in one free region), planner seed = query number, at equal wall-clock time
  (``--seconds``, setup included) and at equal samples.

Planners: RRT* at step 4, ``CueSteer``, DeRRT* with the shipped ``occupancy_cue_gru``
(general) and with the family-trained model.

    python benchmarks/map_family.py              # about 25 min on 2 cores (most of it training)
    python benchmarks/map_family.py --quick      # a small model, few queries
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from common import fmt, mean_ci, parallel, shipped, wilson, write_report

import derrt
from derrt.envs.map_files import MapQueries
from derrt.envs.occupancy import DISTANCE, GOAL_RADIUS, STEP_SIZE, _spanning_tree

HERE = Path(__file__).resolve().parent
FAMILY = HERE / "family_maps"
RESULTS = HERE / "results"
SIZE, FLOORS = 256, 16
PLANNERS = ("RRT* (step 4)", "CueSteer", "DeRRT* general", "DeRRT* family")


def office_floor(rng: np.random.Generator) -> np.ndarray:
    """One furnished floor: rooms on a grid, doors along a spanning tree (plus a few), desks."""
    room, wall = int(rng.integers(20, 41)), 2
    n = SIZE // room
    edges = np.linspace(0, SIZE, n + 1).round().astype(int)
    grid = np.zeros((SIZE, SIZE), bool)
    grid[:wall], grid[-wall:], grid[:, :wall], grid[:, -wall:] = True, True, True, True
    for e in edges[1:-1]:
        grid[e - 1:e + 1, :] = True
        grid[:, e - 1:e + 1] = True
    doors = _spanning_tree(rng, n, n)
    doors += [((r, c), (r, c + 1)) for r in range(n) for c in range(n - 1) if rng.random() < 0.15]
    for (r0, c0), (r1, c1) in doors:
        width = int(rng.integers(4, 9))
        if r0 == r1:   # between two rooms side by side: a door in the vertical wall
            e, lo, hi = edges[max(c0, c1)], edges[r0], edges[r0 + 1]
            y = int(rng.integers(lo + wall + 1, max(lo + wall + 2, hi - wall - width)))
            grid[y:y + width, e - 1:e + 1] = False
        else:
            e, lo, hi = edges[max(r0, r1)], edges[c0], edges[c0 + 1]
            x = int(rng.integers(lo + wall + 1, max(lo + wall + 2, hi - wall - width)))
            grid[e - 1:e + 1, x:x + width] = False
    for r in range(n):
        for c in range(n):
            for _ in range(int(rng.integers(0, 5))):
                w, h = rng.integers(2, 9, 2)
                x = int(rng.integers(edges[c] + 4, max(edges[c] + 5, edges[c + 1] - 4 - w)))
                y = int(rng.integers(edges[r] + 4, max(edges[r] + 5, edges[r + 1] - 4 - h)))
                grid[y:y + h, x:x + w] = True
    return grid


def write_family(folder: Path = FAMILY) -> tuple[Path, Path]:
    """The family's floors as MovingAI maps: ``train/`` floors 0-7, ``test/`` floors 8-15."""
    rng = np.random.default_rng(2026)
    for half in ("train", "test"):
        (folder / half).mkdir(parents=True, exist_ok=True)
    for i in range(FLOORS):
        grid = office_floor(rng)
        rows = ["".join("@" if v else "." for v in row) for row in grid[::-1]]   # the file's top row first
        half = "train" if i < FLOORS // 2 else "test"
        text = f"type octile\nheight {SIZE}\nwidth {SIZE}\nmap\n" + "\n".join(rows) + "\n"
        (folder / half / f"floor{i:02d}.map").write_text(text)
    return folder / "train", folder / "test"


def queries(folder: Path) -> MapQueries:
    return MapQueries(folder, distance=DISTANCE, step_size=STEP_SIZE, goal_radius=GOAL_RADIUS)


def run(i: int, planner: str, budget: str, amount: float, family_model: str) -> dict:
    p = queries(FAMILY / "test")("test", i).problem
    kwargs: dict = {"seed": i}
    if planner == "RRT* (step 4)":
        kwargs["step_size"] = STEP_SIZE
    elif planner == "CueSteer":
        kwargs.update(step_size=STEP_SIZE, steer=derrt.CueSteer())
    else:
        kwargs["model"] = shipped("occupancy_cue_gru" if planner == "DeRRT* general" else family_model)
    if budget == "time":
        r = derrt.plan(p, max_samples=10_000_000, time_limit=amount, **kwargs)
    else:
        r = derrt.plan(p, max_samples=int(amount), **kwargs)
    return {"instance": i, "planner": planner, "budget": budget, "solved": int(r.solved),
            "cost": r.cost if r.solved else np.nan, "samples": r.stats.samples,
            "first": r.stats.first_solution_time}


def table(rows: list[dict], budget: str, amount: float, n: int) -> list[str]:
    by = {p: sorted((r for r in rows if r["planner"] == p and r["budget"] == budget), key=lambda r: r["instance"])
          for p in PLANNERS}
    cost = {p: np.array([r["cost"] for r in rs], float) for p, rs in by.items()}
    ref = "DeRRT* family"
    lines = [f"**test floors, {amount:g} {'s' if budget == 'time' else 'samples'}** ({n} queries):\n",
             f"| planner | solved | cost (solved) | {ref} − this (both solved) | both | first solution (median) |",
             "|---|---:|---:|---:|---:|---:|"]
    for p in PLANNERS:
        k = int(np.isfinite(cost[p]).sum())
        lo, hi = wilson(k, n)
        both = np.isfinite(cost[p]) & np.isfinite(cost[ref])
        firsts = [r["first"] for r in by[p] if r["solved"]]
        lines.append(f"| {p} | {k}/{n} ({100 * lo:.0f}–{100 * hi:.0f}%) | {fmt(*mean_ci(cost[p]))} | "
                     f"{'' if p == ref else fmt(*mean_ci(cost[ref][both] - cost[p][both]))} | "
                     f"{'' if p == ref else int(both.sum())} | "
                     f"{f'{1000 * np.median(firsts):.0f} ms' if firsts else '—'} |")
    return lines + [""]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--traces", type=int, default=400, help="training traces on the train floors")
    ap.add_argument("--queries", type=int, default=48, help="test queries")
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--model", default=None, help="an already trained family model (.npz): skip training")
    ap.add_argument("--train-only", action="store_true", help="train the family model and stop (evaluate later "
                                                              "with --model on a quiet machine)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=-1)
    args = ap.parse_args()
    t0 = time.perf_counter()
    train_dir, _ = write_family()
    n = 8 if args.quick else args.queries
    model_path = args.model
    if model_path is None:
        from derrt.models.training import train

        model_path = str(RESULTS / ("family_model_quick.npz" if args.quick else "family_model.npz"))
        model, traces = train("occupancy_cue_gru", model_path, maps=str(train_dir),
                              n_traces=40 if args.quick else args.traces, n_jobs=args.jobs)
        trained = (f"trained on {len(traces)} traces of the train floors ({traces.meta.get('of', len(traces))} "
                   f"collected; {time.perf_counter() - t0:.0f} s), best validation log-density "
                   f"{model.best_val_nll_ * -1:.2f} per step")
        if args.train_only:
            print(trained)
            return 0
    else:
        trained = f"the family model {model_path}"
    calls = [(i, p, b, args.seconds if b == "time" else args.samples, model_path)
             for i in range(n) for p in PLANNERS for b in ("time", "samples")]
    rows = parallel(run, calls, args.jobs, "family")
    lines = [f"`python benchmarks/map_family.py{' --quick' if args.quick else ''}` "
             f"({time.perf_counter() - t0:.0f} s): {trained}. Cost mean ± 95% t-interval; solved with 95% "
             "Wilson intervals.\n"]
    lines += table(rows, "time", args.seconds, n) + table(rows, "samples", args.samples, n)
    out = RESULTS / f"map_family{'_quick' if args.quick else ''}.md"
    write_report(out, lines, title="Training on half a family of maps, tested on the other half")
    print("\n".join(lines))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
