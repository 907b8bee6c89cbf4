"""OMPL's planners at native speed on derrt's SE(2) footprint problems: the C++ runner and its Python side.

The footprint counterpart of ``ompl_native.py`` (same conventions: a CMake project against the
system's OMPL, never a dependency of derrt; ``jobs`` runner processes; every solution path
re-checked by derrt itself, a path that fails counted unsolved and flagged ``valid=0``).

``benchmarks/ompl_native/footprint_runner.cpp`` plans in OMPL's ``SE2StateSpace`` (the world's
bounds; position weight 1, heading 0.5: derrt's :class:`derrt.spaces.SE2`) with a state
validity checker and a motion validator that are derrt's
:class:`derrt.footprint_checker.FootprintChecker` in C++: the grown footprint (sent as
``footprint.grown``, with ``radius`` and ``margin``) placed at a pose against the occupied cells
(closed boxes) or polygons, and a motion's ``n + 1`` poses placed as
:func:`derrt.footprint.sweep_poses` counts them. The goal is derrt's SE(2) goal region (position
within ``goal_radius``, heading within ``heading_tolerance``), sampleable: OMPL's planners treat a
sampleable region as up to ``goal_samples`` goal states (BIT* draws them all at once, RRT-Connect
roots its goal tree at them), RRT* and KPIECE1 also sample it for their goal bias. The objective is
path length under the SE(2) metric, with an admissible cost-to-go to the region (BIT*'s informed
set, by rejection sampling). Planners: RRT*, BIT*, RRT-Connect, KPIECE1, each with range =
derrt's step size where it has one; budgets "time" (wall clock from before setup) for all,
"samples" (its iterations) for RRT*. Every row counts the runner's collision checks (state
checks + motion checks, counted inside the validators) and the footprint placements they made.

``check_native`` answers validity queries (poses, motions) and interpolations with the runner's
own code, for tests that it agrees with derrt's checker, and for timing it.

Install OMPL's development files once (Debian / Ubuntu)::

    sudo apt-get install libompl-dev cmake g++
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derrt import Problem
from derrt.footprint_checker import FootprintChecker

SOURCE = Path(__file__).resolve().parent / "ompl_native"
BUILD = SOURCE / "build"
FORMAT = 1
PLANNERS = ("RRTstar", "BITstar", "RRTConnect", "KPIECE1")
#: Planners whose loop draws one sample per iteration: they also run at a sample budget.
PER_SAMPLE = ("RRTstar",)
#: How many goal states OMPL's planners draw from the goal region (GoalSampleableRegion.maxSampleCount).
GOAL_SAMPLES = 10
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
    exe = build_dir / "ompl_footprint"
    sources = [SOURCE / "footprint_runner.cpp", SOURCE / "CMakeLists.txt"]
    if exe.exists() and exe.stat().st_mtime >= max(f.stat().st_mtime for f in sources):
        return exe
    if shutil.which("cmake") is None:
        raise SystemExit(f"the native OMPL footprint runner needs cmake and OMPL's headers: {INSTALL}")
    build_dir.mkdir(parents=True, exist_ok=True)
    for cmd in (["cmake", "-S", str(SOURCE), "-B", str(build_dir), "-DCMAKE_BUILD_TYPE=Release"],
                ["cmake", "--build", str(build_dir), "--target", "ompl_footprint", "-j", "2"]):
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"building the native OMPL footprint runner failed ({' '.join(cmd)}):\n"
                             f"{done.stdout[-2000:]}{done.stderr[-2000:]}\nIs OMPL installed? {INSTALL}")
    return exe


def _obstacle_tokens(problem: Problem) -> str:
    w = problem.world
    (x0, _), (y0, _) = w.bounds.tolist()
    if w.grid is not None:
        ny, nx = w.grid.shape
        rows = "\n".join("".join("1" if v else "0" for v in row) for row in w.grid)
        return f"grid {ny} {nx} {float(w.cell_size)!r} {x0!r} {y0!r}\n{rows}"
    polygons = []
    for geom in w.obstacles:
        for poly in getattr(geom, "geoms", [geom]):
            rings = [poly.exterior, *poly.interiors]
            text = [f"rings {len(rings)}"]
            for ring in rings:
                xy = np.asarray(ring.coords)[:-1]          # shapely closes rings: drop the repeat
                text.append(f"{len(xy)} " + " ".join(f"{v!r}" for v in xy.ravel().tolist()))
            polygons.append("\n".join(text))
    return f"polygons {len(polygons)}\n" + "\n".join(polygons)


def instance_tokens(problem: Problem, step: float, goal_samples: int = GOAL_SAMPLES) -> str:
    """One problem in the runner's input format (see footprint_runner.cpp): bounds, start and goal poses,
    the goal region, the range, the grown footprint with its radius and margin, and the obstacles -- a grid
    world's cells as they are, polygons ring by ring."""
    if not problem.turns:
        raise ValueError("the footprint runner plans a polygon footprint in SE(2); this problem has none "
                         "(ompl_native.py plans points and discs)")
    (x0, x1), (y0, y1) = problem.world.bounds.tolist()
    fp = problem.footprint
    start, goal = problem.start.tolist(), problem.goal.tolist()
    grown = fp.grown
    head = (f"bounds {x0!r} {x1!r} {y0!r} {y1!r} start {' '.join(map(repr, start))} "
            f"goal {' '.join(map(repr, goal))} {float(problem.goal_radius)!r} "
            f"heading {float(problem.heading_tolerance)!r} goal_samples {int(goal_samples)} "
            f"range {float(step)!r}\n"
            f"footprint {len(grown)} {' '.join(repr(v) for v in grown.ravel().tolist())} "
            f"radius {float(fp.radius)!r} margin {float(fp.margin)!r}")
    return f"{head}\n{_obstacle_tokens(problem)}"


def write_input(path: Path, problems: list[Problem], steps: list[float], runs: list[Run]) -> None:
    """The runner's input file: every problem once, then the runs."""
    for r in runs:
        if r.planner not in PLANNERS:
            raise ValueError(f"unknown planner {r.planner!r}; the runner has {PLANNERS}")
        if r.budget not in ("time", "samples") or (r.budget == "samples" and r.planner not in PER_SAMPLE):
            raise ValueError(f"{r.planner} cannot run at a {r.budget!r} budget")
        if not 0 <= r.instance < len(problems):
            raise ValueError(f"run on instance {r.instance}, but there are {len(problems)}")
    parts = [f"derrt-ompl-footprint {FORMAT}", f"instances {len(problems)}"]
    parts += [instance_tokens(p, s) for p, s in zip(problems, steps, strict=True)]
    parts.append(f"runs {len(runs)}")
    parts += [f"{r.instance} {r.planner} {r.budget} {float(r.amount)!r} {int(r.seed)}" for r in runs]
    path.write_text("\n".join(parts) + "\n")


def read_output(path: Path) -> list[dict]:
    """The runner's rows: run index, solved, cost, time, iterations, first-solution time, the path's poses
    ((n, 3): x, y, yaw) and the collision checks (``state_checks``, ``motion_checks``, their sum
    ``collision_checks``, and ``poses_checked``: footprint placements)."""
    rows = []
    for line in path.read_text().splitlines():
        t = line.split()
        n = int(t[6])
        if len(t) != 10 + 3 * n:
            raise ValueError(f"{path}: a row with {len(t)} tokens, expected {10 + 3 * n}")
        poses = np.array(t[7:7 + 3 * n], dtype=float).reshape(n, 3)
        states, motions, placed = (int(v) for v in t[7 + 3 * n:])
        solved = int(t[1])
        rows.append({"run": int(t[0]), "solved": solved, "cost": float(t[2]) if solved else None,
                     "time_s": float(t[3]), "samples": None if int(t[4]) < 0 else int(t[4]),
                     "first_time_s": None if float(t[5]) < 0 else float(t[5]), "path": poses,
                     "state_checks": states, "motion_checks": motions, "collision_checks": states + motions,
                     "poses_checked": placed})
    return rows


def path_valid(problem: Problem, path: np.ndarray, checker: FootprintChecker | None = None) -> bool:
    """Whether ``path`` ((n, 3) poses) starts at the start, ends in the goal region (``problem.in_goal``)
    and every pose and motion along it passes derrt's own FootprintChecker."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or len(path) < 1:
        return False
    tol = 1e-9 * problem.world.diagonal
    turn = (path[0, 2] - problem.start[2] + np.pi) % (2 * np.pi) - np.pi
    if not (np.allclose(path[0, :2], problem.start[:2], rtol=0.0, atol=tol) and abs(turn) <= 1e-9):
        return False
    if not bool(problem.in_goal(path[-1])):
        return False
    checker = checker or FootprintChecker(problem.world, problem.footprint)
    if not checker.states_valid(path).all():
        return False
    return len(path) < 2 or bool(checker.motions_valid(path[:-1], path[1:]).all())


def run_native(problems: list[Problem], steps: list[float], runs: list[Run], jobs: int = 1,
               exe: Path | None = None) -> list[dict]:
    """Every run, in ``jobs`` runner processes at once (run i in process i % jobs); rows in run order (see
    :func:`read_output`), each with ``valid`` (its path passed derrt's checker and goal test) and ``solved``
    only if it did."""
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
                raise SystemExit(f"the native OMPL footprint runner failed (exit {proc.returncode})")
            got = read_output(out)
            if len(got) != len(mine):
                raise SystemExit(f"the native OMPL footprint runner returned {len(got)} rows for {len(mine)} runs")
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
    """A runner row in the benchmark scripts' row layout (planner named ``OMPL <name>``), with its checks."""
    return {"family": family, "instance": instance, "planner": f"OMPL {run.planner}", "budget": run.budget,
            "amount": run.amount, "solved": row["solved"], "cost": row["cost"], "time_s": row["time_s"],
            "samples": row["samples"], "first_time_s": row["first_time_s"], "valid": row["valid"],
            "collision_checks": row["collision_checks"], "state_checks": row["state_checks"],
            "motion_checks": row["motion_checks"], "poses_checked": row["poses_checked"]}


def write_check_input(path: Path, problem: Problem, poses=None, motions=None, interps=None,
                      repeat: int = 1) -> None:
    """A check-mode input on ``problem``: ``poses`` (n, 3), ``motions`` (m, 2, 3) (each from, to) and
    ``interps`` a pair ``(motions (k, 2, 3), fractions (k,))``; the runner answers them in that order,
    ``repeat`` times over (for timing)."""
    lines = []
    for p in np.zeros((0, 3)) if poses is None else np.asarray(poses, dtype=float).reshape(-1, 3):
        lines.append("pose " + " ".join(map(repr, p.tolist())))
    for a, b in np.zeros((0, 2, 3)) if motions is None else np.asarray(motions, dtype=float).reshape(-1, 2, 3):
        lines.append("motion " + " ".join(map(repr, a.tolist() + b.tolist())))
    if interps is not None:
        pairs, fractions = interps
        for (a, b), t in zip(np.asarray(pairs, dtype=float).reshape(-1, 2, 3), np.asarray(fractions, float),
                             strict=True):
            lines.append("interp " + " ".join(map(repr, a.tolist() + b.tolist() + [float(t)])))
    text = [f"derrt-ompl-footprint {FORMAT}", "instances 1", instance_tokens(problem, 1.0),
            f"check {int(repeat)} {len(lines)}", *lines]
    path.write_text("\n".join(text) + "\n")


def check_native(problem: Problem, poses=None, motions=None, interps=None, repeat: int = 1,
                 exe: Path | None = None) -> dict:
    """The runner's own answers for ``problem``: ``pose_valid`` (n,) and ``motion_valid`` (m,) bools (its
    StateValidityChecker and MotionValidator), ``interp`` (k, 3) (OMPL's ``SE2StateSpace::interpolate``), and
    for ``repeat`` passes over all the queries: ``time_s`` (the queries alone), ``state_checks``,
    ``motion_checks``, ``poses_checked``."""
    exe = exe or build()
    n = 0 if poses is None else len(np.asarray(poses).reshape(-1, 3))
    m = 0 if motions is None else len(np.asarray(motions).reshape(-1, 2, 3))
    with tempfile.TemporaryDirectory() as tmp:
        inp, out = Path(tmp) / "in.txt", Path(tmp) / "out.txt"
        write_check_input(inp, problem, poses, motions, interps, repeat)
        done = subprocess.run([str(exe), "check", str(inp), str(out)], capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"the native OMPL footprint runner failed (exit {done.returncode}): {done.stderr}")
        lines = out.read_text().splitlines()
    tail = lines[-1].split()
    stats = dict(zip(tail[::2], tail[1::2], strict=True))
    bits = np.array([line == "1" for line in lines[:n + m]], dtype=bool)
    interp = np.array([line.split() for line in lines[n + m:-1]], dtype=float).reshape(-1, 3)
    return {"pose_valid": bits[:n], "motion_valid": bits[n:], "interp": interp, "time_s": float(stats["time_s"]),
            "state_checks": int(stats["state_checks"]), "motion_checks": int(stats["motion_checks"]),
            "poses_checked": int(stats["poses"])}


if __name__ == "__main__":   # build it, and plan one office floor with each planner for 2 s
    import derrt

    sc = derrt.envs.floor("val", 0)
    rs = [Run(0, name, "time", 2.0, 1) for name in PLANNERS]
    for r, row in zip(rs, run_native([sc.problem], [sc.step_size], rs)):
        cost = "-" if row["cost"] is None else f"{row['cost']:.2f}"
        first = "-" if row["first_time_s"] is None else f"{1000 * row['first_time_s']:.1f} ms"
        print(f"{r.planner:12s} solved {row['solved']} valid {row['valid']} cost {cost} first {first} "
              f"checks {row['collision_checks']}")
