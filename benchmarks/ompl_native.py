"""OMPL's planners at native speed on derrt's problems: the C++ runner and its Python side.

OMPL is never a dependency of derrt. This module builds ``benchmarks/ompl_native/``
(a CMake project against the system's OMPL), writes derrt problems in the runner's
input format, runs it in ``jobs`` processes and reads its rows back, each solution
path checked by derrt's own collision checker (a row whose path is not valid is
counted unsolved and flagged ``valid=0``).

Install OMPL's development files once (Debian / Ubuntu)::

    sudo apt-get install libompl-dev cmake g++

The runner plans with RRT*, Informed RRT*, BIT* and RRT-Connect, with derrt's geometry
in C++ (the robot's disc against grid cells or polygons, swept motions checked exactly,
contact within derrt's tolerance of 1e-9 of the map's size colliding), derrt's step as
their range, the goal ball as the goal region and path length as the objective. Times
are wall-clock from before the planner's setup, as ``derrt.plan``'s ``time_limit``; RRT*
and Informed RRT* also take a sample budget (their own iteration counter). OMPL takes
one random seed per process, so a run's result depends on the runs before it in its
process: the split of runs over processes is fixed (run ``i`` goes to process ``i %
jobs``) to keep a benchmark repeatable.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derrt import Problem
from derrt.collision import CONTACT_TOL, make_checker

SOURCE = Path(__file__).resolve().parent / "ompl_native"
BUILD = SOURCE / "build"
FORMAT = 1
PLANNERS = ("RRTstar", "InformedRRTstar", "BITstar", "RRTConnect")
#: Planners whose loop draws one sample per iteration: they also run at a sample budget.
PER_SAMPLE = ("RRTstar", "InformedRRTstar")
INSTALL = "sudo apt-get install libompl-dev cmake g++   (Debian / Ubuntu)"


@dataclass(frozen=True)
class Run:
    """One planner run: the problem's index, the planner, "time" or "samples", the budget, a seed."""

    instance: int
    planner: str
    budget: str
    amount: float
    seed: int


def build(build_dir: Path = BUILD) -> Path:
    """The runner's executable, built with CMake on first use (a clear message without OMPL)."""
    exe = build_dir / "ompl_native"
    sources = [SOURCE / "runner.cpp", SOURCE / "CMakeLists.txt"]
    if exe.exists() and exe.stat().st_mtime >= max(f.stat().st_mtime for f in sources):
        return exe
    if shutil.which("cmake") is None:
        raise SystemExit(f"the native OMPL runner needs cmake and OMPL's headers: {INSTALL}")
    build_dir.mkdir(parents=True, exist_ok=True)
    for cmd in (["cmake", "-S", str(SOURCE), "-B", str(build_dir), "-DCMAKE_BUILD_TYPE=Release"],
                ["cmake", "--build", str(build_dir), "-j", "2"]):
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"building the native OMPL runner failed ({' '.join(cmd)}):\n"
                             f"{done.stdout[-2000:]}{done.stderr[-2000:]}\nIs OMPL installed? {INSTALL}")
    return exe


def instance_tokens(problem: Problem, step: float) -> str:
    """One problem in the runner's input format (see runner.cpp): bounds, query, radii, range and
    the obstacles -- a grid world's cells as they are, polygons ring by ring."""
    w = problem.world
    if w.dim != 2:
        raise ValueError(f"the native runner plans in the plane; this problem has dimension {w.dim}")
    (x0, x1), (y0, y1) = w.bounds.tolist()
    (sx, sy), (gx, gy) = problem.start.tolist(), problem.goal.tolist()
    tol = CONTACT_TOL * w.diagonal      # derrt's contact tolerance: within it, contact collides
    head = (f"bounds {x0!r} {x1!r} {y0!r} {y1!r} start {sx!r} {sy!r} goal {gx!r} {gy!r} "
            f"{float(problem.goal_radius)!r} robot {float(problem.robot_radius)!r} tol {tol!r} "
            f"range {float(step)!r}")
    if w.grid is not None:
        ny, nx = w.grid.shape
        rows = "\n".join("".join("1" if v else "0" for v in row) for row in w.grid)
        return f"{head}\ngrid {ny} {nx} {float(w.cell_size)!r} {x0!r} {y0!r}\n{rows}"
    polygons = []
    for geom in w.obstacles:
        for poly in getattr(geom, "geoms", [geom]):
            rings = [poly.exterior, *poly.interiors]
            text = [f"rings {len(rings)}"]
            for ring in rings:
                xy = np.asarray(ring.coords)[:-1]          # shapely closes rings: drop the repeat
                text.append(f"{len(xy)} " + " ".join(f"{v!r}" for v in xy.ravel().tolist()))
            polygons.append("\n".join(text))
    return f"{head}\npolygons {len(polygons)}\n" + "\n".join(polygons)


def write_input(path: Path, problems: list[Problem], steps: list[float], runs: list[Run]) -> None:
    """The runner's input file: every problem once, then the runs."""
    for r in runs:
        if r.planner not in PLANNERS:
            raise ValueError(f"unknown planner {r.planner!r}; the runner has {PLANNERS}")
        if r.budget not in ("time", "samples") or (r.budget == "samples" and r.planner not in PER_SAMPLE):
            raise ValueError(f"{r.planner} cannot run at a {r.budget!r} budget")
        if not 0 <= r.instance < len(problems):
            raise ValueError(f"run on instance {r.instance}, but there are {len(problems)}")
    parts = [f"derrt-ompl-native {FORMAT}", f"instances {len(problems)}"]
    parts += [instance_tokens(p, s) for p, s in zip(problems, steps, strict=True)]
    parts.append(f"runs {len(runs)}")
    parts += [f"{r.instance} {r.planner} {r.budget} {float(r.amount)!r} {int(r.seed)}" for r in runs]
    path.write_text("\n".join(parts) + "\n")


def read_output(path: Path) -> list[dict]:
    """The runner's rows: run index, solved, cost, time, iterations, first-solution time, path."""
    rows = []
    for line in path.read_text().splitlines():
        t = line.split()
        n = int(t[6])
        if len(t) != 7 + 2 * n:
            raise ValueError(f"{path}: a row with {len(t)} tokens, expected {7 + 2 * n}")
        xy = np.array(t[7:], dtype=float).reshape(n, 2)
        rows.append({"run": int(t[0]), "solved": int(t[1]), "cost": float(t[2]) if int(t[1]) else None,
                     "time_s": float(t[3]), "samples": None if int(t[4]) < 0 else int(t[4]),
                     "first_time_s": None if float(t[5]) < 0 else float(t[5]), "path": xy})
    return rows


def path_valid(problem: Problem, path: np.ndarray) -> bool:
    """Whether ``path`` starts at the start, ends in the goal ball and every segment is collision-free,
    by derrt's own checker."""
    if len(path) < 1 or not np.allclose(path[0], problem.start, rtol=0.0, atol=1e-9 * problem.world.diagonal):
        return False
    if np.linalg.norm(path[-1] - problem.goal) > problem.goal_radius * (1 + 1e-9):
        return False
    checker = make_checker(problem.world, problem.robot_radius)
    if not checker.states_valid(path).all():
        return False
    return len(path) < 2 or bool(checker.motions_valid(path[:-1], path[1:]).all())


def run_native(problems: list[Problem], steps: list[float], runs: list[Run], jobs: int = 1,
               exe: Path | None = None) -> list[dict]:
    """Every run, in ``jobs`` runner processes at once (run i in process i % jobs); rows in run order,
    each with ``valid`` (its path passed derrt's checker) and ``solved`` only if it did."""
    exe = exe or build()
    rows: list[dict] = [{}] * len(runs)
    with tempfile.TemporaryDirectory() as tmp:
        procs = []
        for w in range(max(1, jobs)):
            mine = list(range(w, len(runs), max(1, jobs)))
            if not mine:
                continue
            inp, out = Path(tmp) / f"in{w}.txt", Path(tmp) / f"out{w}.txt"
            write_input(inp, problems, steps, [runs[i] for i in mine])
            procs.append((subprocess.Popen([str(exe), str(inp), str(out)]), out, mine))
        for proc, out, mine in procs:
            if proc.wait() != 0:
                raise SystemExit(f"the native OMPL runner failed (exit {proc.returncode})")
            got = read_output(out)
            if len(got) != len(mine):
                raise SystemExit(f"the native OMPL runner returned {len(got)} rows for {len(mine)} runs")
            for row in got:
                i = mine[row["run"]]
                row["run"] = i
                ok = not row["solved"] or path_valid(problems[runs[i].instance], row["path"])
                row["valid"] = int(ok)
                if not ok:
                    row["solved"], row["cost"] = 0, None
                rows[i] = row
    return rows


def native_row(row: dict, run: Run, family: str, instance: int) -> dict:
    """A runner row in the benchmark scripts' row layout (planner named ``OMPL <name>``)."""
    return {"family": family, "instance": instance, "planner": f"OMPL {run.planner}", "budget": run.budget,
            "amount": run.amount, "solved": row["solved"], "cost": row["cost"], "time_s": row["time_s"],
            "samples": row["samples"], "first_time_s": row["first_time_s"], "valid": row["valid"]}


if __name__ == "__main__":   # build it, and plan one development-map query with each planner
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from common import DEV_MAPS

    from derrt.envs.map_files import MapQueries

    p = MapQueries(DEV_MAPS, distance=(30.0, 100.0), step_size=4.0)("val", 0).problem
    rs = [Run(0, name, "time", 1.0, 1) for name in PLANNERS]
    for r, row in zip(rs, run_native([p], [4.0], rs)):
        cost = "-" if row["cost"] is None else f"{row['cost']:.1f}"
        first = "-" if row["first_time_s"] is None else f"{1000 * row['first_time_s']:.1f} ms"
        print(f"{r.planner:16s} solved {row['solved']} valid {row['valid']} cost {cost} first {first}")
