"""What the benchmark scripts share: statistics, the shipped-model cache, the time split.

Every DeRRT* result is reported beside RRT*'s time per iteration and per valid move,
and with the learned steer's own time (``Stats.steer_time_s``) split out, measured in
the same run (docs/benchmarks.md).
"""

from __future__ import annotations

import math
import os
import statistics
from pathlib import Path

import numpy as np

from derrt.models import load, pretrained

#: The development maps: the eight 512 x 512 MovingAI mazes ``maze512-{4,8,16,32}-{0,1}.map``
#: (corridors 4-32 cells; movingai.com's benchmark sets), for validation only, never training.
#: They are not shipped: put them in ``benchmarks/dev_maps/`` or point ``DERRT_DEV_MAPS`` at them.
DEV_MAPS = Path(os.environ.get("DERRT_DEV_MAPS", Path(__file__).resolve().parent / "dev_maps"))

_models: dict = {}


def shipped(name: str):
    """The shipped model ``name`` (or the model file ``name``, ending in .npz), loaded once per process."""
    if name not in _models:
        _models[name] = load(name) if name.endswith(".npz") else pretrained(name)
    return _models[name]


def parallel(function, calls, n_jobs: int = -1, desc: str = "runs") -> list:
    """``[function(*args) for args in calls]`` over joblib's processes, in order, with a
    progress bar on stderr (a run of many minutes shows where it is)."""
    from joblib import Parallel, delayed
    from tqdm.auto import tqdm

    calls = list(calls)
    results = Parallel(n_jobs=n_jobs, return_as="generator")(delayed(function)(*args) for args in calls)
    return list(tqdm(results, total=len(calls), desc=desc, mininterval=2.0, leave=False))


def save_rows(path, rows: list[dict], ompl_log: str | None = None, seconds: float = 0.0) -> None:
    """Write a script's per-run rows as CSV, and with ``ompl_log`` (``--ompl-log FILE``) also as
    OMPL benchmark logs (benchmarks/ompl_log.py; ``seconds``: the time the runs took)."""
    import csv

    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))   # all rows' fields
        writer.writeheader()
        writer.writerows(rows)
    if ompl_log:
        from ompl_log import convert

        for log in convert(path, ompl_log, seconds):
            print(f"wrote {log}")


def stamp() -> str:
    """Where a report's numbers come from: the full command line, the commit (``+`` when the
    work tree had uncommitted changes), the date, and the machine's CPU count."""
    import datetime
    import os
    import shlex
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str:
        try:
            done = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=True)
            return done.stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return ""

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    if git("status", "--porcelain", "--untracked-files=no"):
        commit += "+"
    script = os.path.relpath(sys.argv[0], root) if sys.argv and sys.argv[0] else "python"
    command = shlex.join(["python", script, *sys.argv[1:]])
    return (f"`{command}` · commit {commit} · {datetime.date.today().isoformat()} · "
            f"{os.cpu_count()} CPUs")


def write_report(path, text: str | list[str], title: str | None = None) -> None:
    """Write a markdown report (a string or its lines) whose first line (after ``title``) is
    its :func:`stamp`, so every table says which command, commit and day produced it."""
    lines = text.rstrip("\n").split("\n") if isinstance(text, str) else list(text)
    head = ([f"# {title}", ""] if title else []) + [f"Produced by {stamp()}.", ""]
    Path(path).write_text("\n".join(head + lines) + "\n")


def add_run_options(parser) -> None:
    """The options every benchmark script takes: ``--ompl-log FILE`` (:func:`save_rows`) and
    ``--scheduler ADDRESS`` (:func:`use_scheduler`)."""
    parser.add_argument("--ompl-log", metavar="FILE",
                        help="also write the runs as OMPL benchmark logs, for ompl_benchmark_statistics.py and "
                             "Planner Arena (one log per experiment, see benchmarks/ompl_log.py; it also "
                             "converts a saved CSV)")
    parser.add_argument("--scheduler", default=None,
                        help="run on a Dask cluster: its scheduler's address (tcp://host:8786), or 'local' for a "
                             "LocalCluster here (pip install \"derrt[dask]\")")


def use_scheduler(address: str | None) -> None:
    """From now until the script exits, every :func:`parallel` call runs on the Dask cluster at
    ``address`` (derrt.cluster.scale_out); None: local processes."""
    if address is None:
        return
    import atexit
    from contextlib import ExitStack

    from derrt.cluster import scale_out

    stack = ExitStack()
    stack.enter_context(scale_out(address))
    atexit.register(stack.close)


def mean_ci(x: np.ndarray) -> tuple[float, float]:
    """Mean of the finite values and the half-width of its 95% t-interval (nan for fewer than 2)."""
    from scipy import stats

    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return (float(x.mean()) if len(x) else math.nan), math.nan
    return float(x.mean()), float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))


def fmt(m: float, h: float) -> str:
    """``mean ± half-width``; the mean alone when there is no interval, a dash when no value."""
    if math.isnan(m):
        return "—"
    return f"{m:.2f}" if math.isnan(h) else f"{m:.2f} ± {h:.2f}"


def wilson(k: int, n: int) -> tuple[float, float]:
    """The 95% Wilson interval of k successes in n trials."""
    z = 1.96
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def summary(x: np.ndarray, batches: int = 5) -> str:
    """Mean in %, ± the standard deviation over ``batches`` equal batches, and a 95% Wilson interval."""
    n, p = len(x), float(np.mean(x))
    sd = float(np.std([b.mean() for b in np.array_split(x, batches)], ddof=1)) \
        if n >= 2 * batches else float("nan")
    lo, hi = wilson(int(round(p * n)), n)
    return f"{100 * p:.2f}% (±{100 * sd:.2f}; 95% CI {100 * lo:.1f}–{100 * hi:.1f})"


def success_by_time(rows: list[dict], seconds: float) -> np.ndarray:
    """Per run: whether its first solution came within ``seconds`` of wall-clock time."""
    return np.array([r["first_solution_time"] != "" and float(r["first_solution_time"]) <= seconds for r in rows],
                    dtype=float)


def stopped_early(rows: list[dict], seconds: float) -> str:
    """A note on the unsolved runs that ran out of samples before ``seconds`` (counted as failures)."""
    n = sum(1 for r in rows if not r["solved"] and float(r["time_s"]) < seconds)
    return f" ({n} unsolved stopped early)" if n else ""


def time_row(stats) -> dict:
    """The timing fields of one run's :class:`derrt.Stats` for a CSV row."""
    return {"us_per_iteration": round(stats.time_s / stats.samples * 1e6, 2),
            "steer_us_per_iteration": round(stats.steer_time_s / stats.samples * 1e6, 2),
            "us_per_valid_move": round(stats.time_s / stats.valid_moves * 1e6, 2) if stats.valid_moves else ""}


def time_split(rows_by_planner: dict[str, list[dict]], baseline: str = "RRT*") -> list[str]:
    """A markdown table: per planner, the median µs per iteration, per valid move and in the
    steer, each against the baseline's time per iteration (all from the same run)."""
    med = {p: {f: statistics.median(float(r[f]) for r in rs if r[f] != "")
               for f in ("us_per_iteration", "us_per_valid_move", "steer_us_per_iteration")}
           for p, rs in rows_by_planner.items()}
    base = med[baseline]
    lines = ["| planner | µs / iteration | × RRT* | µs / valid move | × RRT* | steer µs / iteration | "
             "steer / RRT*'s iteration |", "|---|---:|---:|---:|---:|---:|---:|"]
    for p, m in med.items():
        it, valid = m["us_per_iteration"], m["us_per_valid_move"]
        lines.append(f"| {p} | {it:.0f} | {it / base['us_per_iteration']:.2f} | "
                     f"{valid:.0f} | {valid / base['us_per_valid_move']:.2f} | "
                     f"{m['steer_us_per_iteration']:.0f} | "
                     f"{m['steer_us_per_iteration'] / base['us_per_iteration']:.2f} |")
    return lines
