"""The ``derrt`` command line: ``derrt plan`` plans with RRT* or DeRRT* (``--model``) on a
demo world, a generated instance (``ENV:SPLIT:SEED``, e.g. ``narrow_passage:test:3``), a
JSON world file or a map file (MovingAI ``.map``, ROS ``.yaml``, ``.png``/``.pgm``/``.ppm``;
``--start``/``--goal`` say where); ``derrt train`` retrains a shipped model; ``derrt sample-maps``
copies the shipped sample maps to try them on.

Every flag is checked before any work starts, and errors name the flag. The exit status
says how it went (:data:`EXIT_CODES`): scripts can tell a found path (0) from bad input
(2), a plan that found no path in its budget (3) and an interrupted run (130, 143).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import sys
import textwrap
import threading
import time
from pathlib import Path

from .envs import DEMOS, ENVS, Roundabout, demo
from .envs.splits import SPLITS
from .exceptions import DerrtError, InvalidInputError
from .footprint import Footprint
from .maps import SAMPLE_FILES, SAMPLE_MAPS, SUFFIXES, read_map, read_world_file, sample_maps
from .models.training import RECIPES, shipped_path
from .problem import GOAL_FRACTION, HEADING_TOLERANCE, Problem, Status
from .rrtstar import plan
from .world import World

MAP_SUFFIXES = tuple(x for x in SUFFIXES if x != ".json")
#: The cue steer's default step on a map, in cells (where it was measured against RRT*).
CUE_STEP_CELLS = 4.0
EXIT_OK, EXIT_ERROR, EXIT_NO_SOLUTION, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 2, 3, 130, 143
#: What each exit status means (the help's epilogs).
EXIT_CODES = {
    EXIT_OK: "done: derrt plan found a path to the goal (status=EXACT); derrt train saved the model",
    EXIT_ERROR: "bad input, named in the message: a flag's value, a missing file, a start or goal inside an "
                "obstacle, a file that is not a derrt model, ...",
    EXIT_NO_SOLUTION: "derrt plan: no path reached the goal within --samples or --time-limit "
                      "(status=APPROXIMATE; the picture shows the path that ends nearest the goal)",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C)",
    EXIT_TERMINATED: "terminated (SIGTERM)",
}
#: Seconds between two "still planning" lines on stderr.
PROGRESS_EVERY = 2.0


class Terminated(BaseException):
    """SIGTERM, raised in the main thread as Ctrl-C raises KeyboardInterrupt, so both unwind the same way."""


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()   # only it may set handlers
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if main_thread else None
    try:
        if args.command == "train":
            return _train(args)
        if args.command == "sample-maps":
            return _sample_maps(args)
        return _plan(args)
    except DerrtError as exc:
        print(f"derrt: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        return _stopped("interrupted", EXIT_INTERRUPTED)
    except Terminated:
        return _stopped("terminated", EXIT_TERMINATED)
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def _parser() -> argparse.ArgumentParser:
    raw = argparse.RawDescriptionHelpFormatter   # keeps the epilogs' tables
    parser = argparse.ArgumentParser(prog="derrt", description="Learned sampling-based motion planning.",
                                     epilog=_exit_codes(*EXIT_CODES), formatter_class=raw)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan", help="plan with RRT* (or DeRRT* with --model) and draw the tree and path",
                       description="Plan with RRT* (or DeRRT* with --model), print the result's status and\n"
                                   "statistics, and draw the tree and path with --out.",
                       epilog=_exit_codes(*EXIT_CODES), formatter_class=raw)
    p.add_argument("--world", default="forest",
                   help=f"a demo world ({', '.join(sorted(DEMOS))}), a generated instance ENV:SPLIT:SEED "
                        f"(ENV one of {', '.join(sorted(ENVS))}; e.g. narrow_passage:test:3), a JSON world file "
                        f"or a map file ({', '.join(MAP_SUFFIXES)}; give --start and --goal)")
    p.add_argument("--start", type=float, nargs="+", metavar=("X", "Y [YAW]"), default=None,
                   help="the start (required for a map file; overrides a world's own); with --footprint a "
                        "pose X Y YAW (radians)")
    p.add_argument("--goal", type=float, nargs="+", metavar=("X", "Y [YAW]"), default=None,
                   help="the goal (required for a map file; overrides a world's own); with --footprint a "
                        "pose X Y YAW (radians)")
    p.add_argument("--footprint", default=None, metavar="[[X,Y],...]",
                   help="the robot's body as nav2 writes it: a polygon in the robot's frame (metres, x "
                        "forward), e.g. \"[[0.3,0.2],[0.3,-0.2],[-0.3,-0.2],[-0.3,0.2]]\"; plans in SE(2)")
    p.add_argument("--heading-tolerance", type=float, default=None, metavar="RADIANS",
                   help=f"how far the goal's heading may be missed, with --footprint (default "
                        f"{HEADING_TOLERANCE:.3f}, 15 degrees)")
    p.add_argument("--goal-radius", type=float, default=None,
                   help=f"radius of the goal region (default: the world's own, else "
                        f"{GOAL_FRACTION * 100:g}%% of the map's diagonal)")
    p.add_argument("--robot-radius", type=float, default=None,
                   help="radius of a disc robot (default: the world's, else 0, a point)")
    p.add_argument("--resolution", type=float, default=None,
                   help="a map file's world units per cell (default: the file's, else 1)")
    p.add_argument("--origin", type=float, nargs=2, metavar=("X", "Y"), default=None,
                   help="world coordinates of a map file's lower-left corner (default: the file's, else 0 0)")
    p.add_argument("--model", default=None,
                   help="plan with DeRRT*: a shipped model's name (e.g. narrow_passage_gru) or a model file; "
                        "its carried settings apply unless --k/--classic-weight/--mode/--step-size are given")
    p.add_argument("--steer", choices=("auto", "classic", "cue"), default="auto",
                   help="RRT*'s steer without --model: 'cue' pulls it along the way around the obstacles "
                        "(derrt.CueSteer: the geodesic distance-to-goal field, computed within the plan's time; "
                        f"on a grid, step {CUE_STEP_CELLS:g} cells unless --step-size), 'classic' is plain RRT*; "
                        "'auto' (default) is 'cue' on a map file, 'classic' on any other world")
    p.add_argument("--k", type=int, default=None, help="DeRRT* candidates per expansion (default: the model's)")
    p.add_argument("--classic-weight", type=float, default=None,
                   help="DeRRT* weight of the classic steer in the mixture, 0-1 (default: the model's)")
    p.add_argument("--mode", choices=("candidates", "proposal"), default=None,
                   help="DeRRT* steer mode (default: the model's)")
    p.add_argument("--samples", type=int, default=3000, help="planner iterations (default 3000)")
    p.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                   help="stop after this many seconds, even before --samples iterations; the planner's setup "
                        "(collision checker, the model's root state) included, loading the model is not "
                        "(default: no limit)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--step-size", type=float, default=None,
                   help="steering range (default: the model's, else the instance's or the world's)")
    p.add_argument("--goal-bias", type=float, default=0.05,
                   help="probability that an iteration samples the goal instead of a uniform point, 0-1 "
                        "(default 0.05)")
    p.add_argument("--collision", choices=("auto", "geos", "grid", "vector", "fcl"), default="auto",
                   help="collision backend (default auto: the grid's cells for a point robot on a map, else GEOS)")
    p.add_argument("--informed", action="store_true",
                   help="Informed RRT*: once a path exists, sample only where it can be improved")
    p.add_argument("--no-simplify", dest="simplify", action="store_false",
                   help="keep the path as the tree has it (default: shortcut and smooth it, every new motion "
                        "re-checked, and print and draw that path beside the tree)")
    p.add_argument("--out", default=None,
                   help="write a picture of the tree and path here (.png, or .svg, .pdf, ...; its folder "
                        "must exist)")
    t = sub.add_parser("train", help="retrain a shipped model from scratch, or on your own maps",
                       description=f"Retrain a shipped model from its recipe (or, for {_map_recipes(' or ')},\n"
                                   "on your own maps with --maps) and save it to --out.",
                       epilog=_recipes() + "\n\n" + _exit_codes(EXIT_OK, EXIT_ERROR, EXIT_INTERRUPTED,
                                                                  EXIT_TERMINATED),
                       formatter_class=raw)
    t.add_argument("name", help="the recipe: one of the names listed below, e.g. narrow_passage_hmm")
    t.add_argument("--out", default=None,
                   help="where to save the model (default ./NAME.npz; required with --maps). The shipped "
                        "model is replaced only if --out names its file inside the package")
    t.add_argument("--maps", default=None,
                   help=f"train on your own map files instead (a folder of {'/'.join(SUFFIXES)}; "
                        f"{_map_recipes(' and ')} only; needs --out)")
    t.add_argument("--resolution", type=float, default=None,
                   help="with --maps: world units per map cell (default: 1, or what a ROS YAML says)")
    t.add_argument("--distance", type=float, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="with --maps: how far apart the training queries' start and goal are, in world units "
                        "(default 30 100, as the procedural maps; footprint_gru: 2 12, metres)")
    t.add_argument("--footprint", default=None, metavar="[[X,Y],...]",
                   help="with --maps and footprint_gru: the robot's body (nav2's polygon, metres) to train for "
                        "(default the floors' 0.6 m x 0.4 m rectangle)")
    t.add_argument("--traces", type=int, default=None,
                   help="training traces (default: the recipe's); for the roundabout, successful teacher episodes")
    t.add_argument("--samples", type=int, default=None,
                   help="RRT* iterations per trace (default: the recipe's); the roundabout: per replanning step")
    t.add_argument("--jobs", type=int, default=-1,
                   help="parallel processes (joblib; default -1: all cores, -2: all but one, ...)")
    t.add_argument("--save-traces", default=None, help="also save the traces (.npz)")
    t.add_argument("--from-traces", default=None, help="train on these saved traces instead of collecting them")
    t.add_argument("--scheduler", default=None,
                   help="collect the traces on a Dask cluster: its scheduler's address (tcp://host:8786), or "
                        "'local' for a LocalCluster here (needs pip install \"derrt[dask]\")")
    m = sub.add_parser("sample-maps", help="copy the shipped sample maps into a folder, to try derrt on",
                       description="The shipped sample maps: " + ", ".join(sample_maps()) + " (a 64 x 64 MovingAI "
                                   "map; a ROS map of a 10 m x 10 m office at 0.05 m per cell, its image "
                                   "office.pgm beside it). Without a folder, print their paths.")
    m.add_argument("folder", nargs="?", default=None,
                   help="copy them here (created if missing; a different file of the same name is not replaced)")
    return parser


def _map_recipes(joined: str) -> str:
    """The recipes that train on map files, for the help."""
    return joined.join(name for name, r in RECIPES.items() if r.maps)


def _exit_codes(*codes: int) -> str:
    lines = ["exit status:"]
    for code in codes:
        lines.extend(textwrap.wrap(EXIT_CODES[code], 88, initial_indent=f"  {code:<5}", subsequent_indent=" " * 7))
    return "\n".join(lines)


def _recipes() -> str:
    """The recipes ``derrt train`` knows, one entry each, for its help."""
    lines = ["recipes:"]
    for name, r in RECIPES.items():   # in their order: a description may refer to the one before
        lines.extend(textwrap.wrap(r.description, 96, initial_indent=f"  {name:<26}",
                                   subsequent_indent=" " * 28))
    return "\n".join(lines)


# -- checks that name the flag -----------------------------------------------------------------------------


def _check(flag: str, value: float | None, low: float | None = None, high: float | None = None,
           strict: bool = False) -> None:
    """Refuse ``value`` (None: not given) unless it is a finite number in range, naming ``flag``."""
    if value is None:
        return
    if not math.isfinite(value):
        raise InvalidInputError(f"{flag} must be a finite number, got {value}")
    if high is not None and not low <= value <= high:
        raise InvalidInputError(f"{flag} must be in [{low:g}, {high:g}], got {value:g}")
    if low is not None and (value < low or (strict and value == low)):
        raise InvalidInputError(f"{flag} must be {'>' if strict else '>='} {low:g}, got {value:g}")


def _check_plan_flags(args: argparse.Namespace) -> None:
    _check("--samples", args.samples, 1)
    _check("--seed", args.seed, 0)
    _check("--time-limit", args.time_limit, 0, strict=True)
    _check("--step-size", args.step_size, 0, strict=True)
    _check("--goal-bias", args.goal_bias, 0, 1)
    _check("--goal-radius", args.goal_radius, 0)
    _check("--robot-radius", args.robot_radius, 0)
    _check("--resolution", args.resolution, 0, strict=True)
    _check("--k", args.k, 1)
    _check("--classic-weight", args.classic_weight, 0, 1)
    _check("--heading-tolerance", args.heading_tolerance, 0, strict=True)
    for flag in ("start", "goal", "origin"):
        for v in getattr(args, flag) or ():
            _check(f"--{flag}", v)
    for flag in ("start", "goal"):
        given = getattr(args, flag)
        if given is not None and len(given) not in (2, 3):
            raise InvalidInputError(f"--{flag} takes X Y, or a pose X Y YAW with --footprint; got {len(given)} "
                                    "numbers")
    if args.out:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        _check_out("--out", args.out, sorted(FigureCanvasAgg.get_supported_filetypes()))


def _check_out(flag: str, path: str, suffixes: list[str] | None = None) -> None:
    """Refuse an output path that cannot be written, before any work is done."""
    p = Path(path)
    folder = p.parent
    if p.is_dir():
        raise InvalidInputError(f"{flag} {path} is a folder: give a file name in it")
    if not folder.is_dir():
        problem = "is a file, not a folder" if folder.exists() else "does not exist"
        raise InvalidInputError(f"{flag} {path}: the folder {str(folder)!r} {problem}")
    if not os.access(folder, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise InvalidInputError(f"{flag} {path}: no permission to write there")
    if suffixes is not None and p.suffix.lower().lstrip(".") not in suffixes:
        kind = f"a {p.suffix!r} file" if p.suffix else "a file without a suffix"
        raise InvalidInputError(f"{flag} {path}: cannot draw {kind}; use .png (or "
                                f"{', '.join('.' + s for s in suffixes if s != 'png')})")


# -- derrt plan ---------------------------------------------------------------------------------------------


def _plan(args: argparse.Namespace) -> int:
    _check_plan_flags(args)
    problem, step = _world(args)
    settings = {"k": args.k, "classic_weight": args.classic_weight, "mode": args.mode}
    common = {"max_samples": args.samples, "seed": args.seed, "goal_bias": args.goal_bias,
              "collision": args.collision, "informed": args.informed, "time_limit": args.time_limit}
    if args.model is None:
        if any(v is not None for v in settings.values()):
            raise InvalidInputError("--k, --classic-weight and --mode configure DeRRT*: give --model too")
        steer = None
        if _steer_kind(args) == "cue":
            from .steering import CueSteer

            steer = CueSteer()
            if step is None and problem.world.grid is not None:   # where it was measured: a few cells
                step = CUE_STEP_CELLS * problem.world.cell_size
        step = args.step_size if args.step_size is not None else step
        with _Progress(args) as progress:
            result = plan(problem, step_size=step, on_progress=progress.update, steer=steer, **common)
    else:   # the model's carried step size unless --step-size is given
        if args.steer != "auto":
            raise InvalidInputError(f"--steer {args.steer} picks RRT*'s steer; a --model steers instead "
                                    "(occupancy_cue_gru reads the same field as the cue): give one of them")
        model = _load_model(args.model)   # a map in other units than the model's cells: plan() converts
        with _Progress(args) as progress:
            result = plan(problem, model=model, step_size=args.step_size, on_progress=progress.update,
                          **common, **settings)
    s = result.stats
    cost = f"{result.cost:.3f}" if result.solved else "inf"
    print(f"status={result.status.name} cost={cost} samples={s.samples} nodes={s.nodes} "
          f"valid_moves={s.valid_moves} rejected_moves={s.rejected_moves} "
          f"collision_checks={s.collision_checks} time={s.time_s:.3f}s setup_time={s.setup_time_s:.3f}s "
          f"first_solution_sample={s.first_solution_sample} first_solution_time="
          + ("None" if s.first_solution_time is None else f"{s.first_solution_time:.3f}s")
          + (f" steer_time={s.steer_time_s:.3f}s" if args.model else f" steer={_steer_kind(args)}")
          + (f" field_time={s.field_time_s:.3f}s" if s.field_time_s else ""), flush=True)
    if result.status in (Status.INVALID_START, Status.INVALID_GOAL):
        raise InvalidInputError(_in_collision(problem, result.status, args.collision))
    if args.simplify and result.solved and len(result.path) > 2:
        t0, states = time.perf_counter(), len(result.path)
        result = result.simplified(seed=args.seed)
        print(f"simplified_cost={result.cost:.3f} simplified_states={len(result.path)} tree_path_states={states} "
              f"simplify_time={time.perf_counter() - t0:.3f}s", flush=True)
    if args.out:
        from .viz import plot

        try:
            plot(result, problem, path=args.out)
        except (OSError, ValueError) as exc:
            raise InvalidInputError(f"--out {args.out}: cannot write the picture: {exc}") from exc
        print(f"wrote {args.out}")
    if not result.solved:
        stopped = " before --time-limit ran out" if s.samples < args.samples else f" in {s.samples} samples"
        print(f"derrt: no path reached the goal{stopped} (exit status {EXIT_NO_SOLUTION}); raise --samples"
              + (" or --time-limit" if args.time_limit is not None else ""), file=sys.stderr)
        return EXIT_NO_SOLUTION
    return EXIT_OK


def _in_collision(problem: Problem, status: Status, backend: str) -> str:
    """Which of start and goal is in collision, where, and whether the robot's radius is why."""
    from .collision import make_checker

    which, point = ("start", problem.start) if status is Status.INVALID_START else ("goal", problem.goal)
    where = ", ".join(f"{v:g}" for v in point)
    if problem.turns:
        region = "" if which == "start" else (f" (nor anywhere within {problem.goal_radius:g} of it, turned by up "
                                              f"to {problem.heading_tolerance:g} rad)")
        return (f"the footprint does not fit at the {which} pose ({where}){region}: it meets an obstacle, or "
                f"comes within its margin {problem.footprint.margin:g}; move or turn it (--{which} X Y YAW)"
                + ("" if which == "start" else ", or grow --goal-radius / --heading-tolerance"))
    # the goal is its ball: it is invalid only when no state in the ball is free
    ball = "" if which == "start" else f" and so is all of its ball (radius {problem.goal_radius:g})"
    grow = "" if which == "start" else " or grow --goal-radius"
    if problem.robot_radius > 0 and make_checker(problem.world, 0.0, backend).state_valid(point):
        return (f"the {which} ({where}) is within the robot radius {problem.robot_radius:g} of an obstacle{ball}: "
                f"move it (--{which} X Y){grow} or shrink --robot-radius")
    return f"the {which} ({where}) is inside an obstacle{ball}: move it (--{which} X Y){grow}"


class _Progress:
    """A "still planning" line on stderr every :data:`PROGRESS_EVERY` seconds of a long plan (the
    samples so far and the best cost, from ``plan(on_progress=)``), rewritten in place on a terminal."""

    def __init__(self, args: argparse.Namespace, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.limit = f", at most {args.time_limit:g} s" if args.time_limit is not None else ""
        self.max_samples = args.samples
        self.samples, self.cost = 0, math.inf
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.width = 0

    def __enter__(self) -> _Progress:
        self.started = time.perf_counter()
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.done.set()
        self.thread.join()
        if self.width:   # clear the line on a terminal
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()

    def update(self, samples: int, cost: float) -> None:
        """``plan()``'s progress hook: read by the printing thread (two plain assignments)."""
        self.samples, self.cost = samples, cost

    def _run(self) -> None:
        tty = self.stream.isatty()
        while not self.done.wait(PROGRESS_EVERY):
            best = f"best cost {self.cost:.3f}" if math.isfinite(self.cost) else "no path yet"
            line = (f"derrt: planning, {time.perf_counter() - self.started:.0f} s so far, {self.samples:,} of "
                    f"{self.max_samples:,} samples{self.limit}, {best}")
            if tty:
                self.stream.write("\r" + line.ljust(self.width))
                self.width = max(self.width, len(line))
            else:
                self.stream.write(line + "\n")
            self.stream.flush()


def _steer_kind(args: argparse.Namespace) -> str:
    """'cue' or 'classic': ``--steer``, with 'auto' the cue on a map file (the better of the two
    there: docs/benchmarks.md) and plain RRT* elsewhere."""
    if args.steer != "auto":
        return args.steer
    return "cue" if Path(args.world).suffix.lower() in MAP_SUFFIXES else "classic"


def _world(args: argparse.Namespace) -> tuple[Problem, float | None]:
    """The problem and its step size named by ``--world`` (``--start``, ``--goal`` and the
    radii override a world's own; a map file needs ``--start`` and ``--goal``)."""
    problem, step = _named_world(args)
    if problem is None:   # a map file: the world alone
        missing = [f"--{n}" for n in ("start", "goal") if getattr(args, n) is None]
        if missing:
            raise InvalidInputError(f"a map file gives no start and goal: pass {' and '.join(missing)}")
        world = World.load(args.world, resolution=args.resolution,
                           origin=None if args.origin is None else tuple(args.origin))
        problem = _problem(world, args.start, args.goal, footprint=args.footprint,
                           heading_tolerance=args.heading_tolerance)
    elif args.resolution is not None or args.origin is not None:
        raise InvalidInputError(f"--resolution and --origin apply to map files ({', '.join(MAP_SUFFIXES)})")
    changes = {"start": args.start, "goal": args.goal, "goal_radius": args.goal_radius,
               "robot_radius": args.robot_radius, "footprint": args.footprint,
               "heading_tolerance": args.heading_tolerance}
    if any(v is not None for v in changes.values()):
        kept = {k: getattr(problem, k) if v is None else v for k, v in changes.items()}
        if args.footprint is None and not problem.turns:   # a disc lives on as robot_radius
            kept["footprint"] = None
        elif args.footprint is not None and args.robot_radius is None:   # the body replaces the world's disc
            kept["robot_radius"] = 0.0
        try:
            disc = args.footprint is not None and Footprint.parse(args.footprint).is_disc
        except DerrtError as exc:
            raise InvalidInputError(f"--footprint: {exc}") from None
        if disc and args.heading_tolerance is None:   # a disc has no heading to keep the world's tolerance for
            kept["heading_tolerance"] = None
        problem = _problem(problem.world, kept.pop("start"), kept.pop("goal"), **kept,
                           landmarks=problem.landmarks, agents=problem.agents)
    return problem, step


#: The flag that sets each of Problem's arguments.
PROBLEM_FLAGS = {"start": "--start", "goal": "--goal", "goal_radius": "--goal-radius",
                 "robot_radius": "--robot-radius", "footprint": "--footprint",
                 "heading_tolerance": "--heading-tolerance"}


def _problem(world: World, start, goal, **kwargs) -> Problem:
    """``Problem(...)``, its errors prefixed by the flag of the argument they name (the library's
    messages start with it: "start [100.0, 5.0] is outside the world bounds ...")."""
    try:
        return Problem(world, start, goal, **kwargs)
    except InvalidInputError as exc:
        flag = PROBLEM_FLAGS.get(str(exc).split(" ", 1)[0])
        if flag is None:
            raise
        raise InvalidInputError(f"{flag}: {exc}") from None


def _named_world(args: argparse.Namespace) -> tuple[Problem | None, float | None]:
    """A demo, generated instance or JSON world with its step size; (None, None) for a map file."""
    spec = args.world
    if spec in DEMOS:
        scenario = demo(spec)
        return scenario.problem, scenario.step_size
    env, _, rest = spec.partition(":")
    if env in ENVS:
        split, _, seed = rest.partition(":")
        if not re.fullmatch(r"[0-9]+", seed):
            raise InvalidInputError(f"a generated instance is ENV:SPLIT:SEED (e.g. {env}:test:3), got {spec!r}")
        try:
            scenario = ENVS[env](split, int(seed))
        except InvalidInputError as exc:   # e.g. an unknown split
            raise InvalidInputError(f"--world {spec}: {exc}") from None
        if isinstance(scenario, Roundabout):   # the agents where they are at t = 0, as discs
            return scenario.snapshot(0), scenario.step_size
        return scenario.problem, scenario.step_size
    if Path(spec).suffix.lower() in MAP_SUFFIXES:
        return None, None
    if not Path(spec).is_file():
        raise InvalidInputError(_unknown_world(spec))
    try:
        data = read_world_file(spec)
    except InvalidInputError as exc:
        if Path(spec).suffix.lower() == ".json":
            raise
        raise InvalidInputError(f"--world {spec}: not a map file by its suffix ({', '.join(MAP_SUFFIXES)}), so "
                                f"read as a JSON world file: {exc}") from None
    return Problem.from_dict(data), data.get("step_size")


def _unknown_world(spec: str) -> str:
    if Path(spec).suffix.lower() == ".json":
        return f"--world {spec}: no such file"
    return (f"--world {spec!r} is no world derrt knows. Give a built-in world ({', '.join(sorted(DEMOS))}); "
            f"a generated instance ENV:SPLIT:SEED (ENV one of {', '.join(sorted(ENVS))}, SPLIT one of "
            f"{', '.join(SPLITS)}, and default for bug_trap; e.g. narrow_passage:test:3); a JSON world file "
            f"(.json); or a map file ({', '.join(MAP_SUFFIXES)}; with --start and --goal)")


def _load_model(spec: str):
    from .models import load, pretrained

    if spec in pretrained():
        return pretrained(spec)
    if not Path(spec).is_file():
        raise InvalidInputError(f"--model {spec!r} is neither a shipped model ({', '.join(pretrained())}) "
                                "nor a file")
    try:
        return load(spec)
    except InvalidInputError as exc:   # its messages start with the path: "--model PATH is not ..."
        raise InvalidInputError(f"--model {exc}") from None


# -- derrt train --------------------------------------------------------------------------------------------


def _train(args: argparse.Namespace) -> int:
    from .cluster import scale_out
    from .models.training import train

    if args.maps is None and (args.resolution is not None or args.distance is not None or args.footprint):
        raise InvalidInputError("--resolution and --distance apply to --maps, as does --footprint")
    if args.footprint is not None and args.name in RECIPES and not RECIPES[args.name].body:
        bodies = ", ".join(k for k, v in RECIPES.items() if v.body)
        raise InvalidInputError(f"--footprint: {args.name} steers no body; recipes that do: {bodies}")
    if args.maps is not None and args.name in RECIPES and not RECIPES[args.name].maps:
        trainable = ", ".join(k for k, v in RECIPES.items() if v.maps)
        raise InvalidInputError(f"--maps: {args.name} cannot train on map files (it reads more than the map); "
                                f"recipes that can: {trainable}")
    if args.from_traces is not None and not args.from_traces.strip():
        raise InvalidInputError("--from-traces needs a trace file, got an empty path")
    _check("--traces", args.traces, 1)
    _check("--samples", args.samples, 1)
    _check("--resolution", args.resolution, 0, strict=True)
    if args.jobs == 0:
        raise InvalidInputError("--jobs must be >= 1, or negative to count back from all cores (-1: all), got 0")
    if args.distance is not None:
        low, high = args.distance
        _check("--distance", low, 0)
        _check("--distance", high)
        if not low < high:
            raise InvalidInputError(f"--distance LOW HIGH needs LOW < HIGH, got {low:g} {high:g}")
    if args.maps is not None and args.out is None:
        raise InvalidInputError(f"training {args.name} on your own maps needs --out FILE: where to save the "
                                f"model (the shipped {args.name} stays as it is)")
    if args.maps is not None and not Path(args.maps).exists():
        raise InvalidInputError(f"--maps {args.maps}: no such folder or file")
    if args.maps is not None and args.name in RECIPES:
        _check_map_cells(args.name, Path(args.maps), args.resolution)
    out = Path(args.out if args.out is not None else f"{args.name}.npz")
    _check_out("--out", str(out))
    saved = args.save_traces
    if saved:
        saved = saved if saved.endswith(".npz") else saved + ".npz"   # where numpy writes them
        _check_out("--save-traces", saved)
    t0 = time.perf_counter()
    with _resource_tracker_quiet(), scale_out(args.scheduler):
        try:
            model, traces = train(args.name, out, n_traces=args.traces, max_samples=args.samples,
                                  n_jobs=args.jobs, traces_out=saved, traces_in=args.from_traces,
                                  maps=args.maps, resolution=args.resolution,
                                  distance=None if args.distance is None else tuple(args.distance),
                                  footprint=args.footprint)
        except InvalidInputError as exc:   # the trace file's messages start with its path
            said = str(exc)
            if args.from_traces is None or not said.startswith((f"{args.from_traces}:", f"{args.from_traces} ")):
                raise
            raise InvalidInputError(f"--from-traces {exc}") from None
    from .models import HMMSteering

    if isinstance(model, HMMSteering):   # fitted by EM; the GRUs by gradient steps with early stopping
        hist = model.monitor_.history
        fit = f"EM: {len(hist)} iterations, log-likelihood {hist[-1]:.2f}"
    else:
        fit = f"{len(model.history_)} epochs, best validation log-density {-model.best_val_nll_:.3f} per step"
    maps = traces.source.get("maps")
    where = f" on {len(maps)} map files" if maps else ""
    print(f"trained {args.name} on {len(traces)} traces{where} ({sum(len(p) for p in traces.paths)} points) in "
          f"{time.perf_counter() - t0:.1f}s; {fit}")
    if saved:
        print(f"saved the traces to {saved}")
    replaced = args.name in RECIPES and out.resolve() == shipped_path(args.name)
    print(f"wrote {out}" + (f" (replacing the shipped {args.name})" if replaced else ""))
    return EXIT_OK


def _check_map_cells(name: str, maps: Path, resolution: float | None) -> None:
    """Refuse maps drawn at another cell size than the recipe's model watches, before anything else about
    them: a ROS map in metres also fails the default ``--distance``, and ``--resolution`` fixes both."""
    watches = getattr(RECIPES[name].build().observer, "resolution", None)
    if watches is None:
        return
    fix = (f"{name} watches the map at {watches:g} unit per cell: pass --resolution {watches:g} to read each "
           "cell as one unit")
    if resolution is not None:
        if not math.isclose(resolution, watches, rel_tol=1e-9):
            raise InvalidInputError(f"--resolution {resolution:g}: {fix}")
        return
    paths = sorted(maps.iterdir()) if maps.is_dir() else [maps]
    for path in (p for p in paths if p.suffix.lower() in (".yaml", ".yml")):   # the only files with a cell size
        try:
            cell = read_map(path).resolution
        except InvalidInputError:   # named by the queries' own checks
            continue
        if not math.isclose(cell, watches, rel_tol=1e-9):
            raise InvalidInputError(f"--maps: {path} has {cell:g} units per cell, and {fix} (--distance is then "
                                    f"in cells: the map's units / {cell:g})")


# -- derrt sample-maps ------------------------------------------------------------------------------------


def _sample_maps(args: argparse.Namespace) -> int:
    if args.folder is None:
        for path in sample_maps().values():
            print(path)
        return EXIT_OK
    folder = Path(args.folder)
    if folder.exists() and not folder.is_dir():
        raise InvalidInputError(f"sample-maps {args.folder}: a file, not a folder")
    clashes = [folder / n for n in SAMPLE_FILES
               if (folder / n).exists() and (folder / n).read_bytes() != (SAMPLE_MAPS / n).read_bytes()]
    if clashes:
        raise InvalidInputError(f"sample-maps {args.folder}: a different {', '.join(map(str, clashes))} is there "
                                "already: move it or pick another folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name in SAMPLE_FILES:
            (folder / name).write_bytes((SAMPLE_MAPS / name).read_bytes())
    except OSError as exc:
        raise InvalidInputError(f"sample-maps {args.folder}: cannot write there: {exc}") from exc
    print(f"copied {', '.join(SAMPLE_FILES)} to {folder}")
    return EXIT_OK


# -- stopping cleanly -------------------------------------------------------------------------------------


@contextlib.contextmanager
def _resource_tracker_quiet():
    """Keep joblib's resource tracker from warning after an interrupted run.

    The tracker is a process of its own that outlives the workers; when they are killed it
    tries to remove their shared-memory files, finds them gone already and warns
    ("resource_tracker: ...: FileNotFoundError"), after derrt's own last line. Its warnings
    (those and its notices of files left to clean up) mean nothing to a user, so the
    processes started inside this block, which inherit the environment, ignore warnings
    whose message starts with "resource_tracker:"; every other warning still shows. The
    environment is restored on the way out."""
    quiet = "ignore:resource_tracker:UserWarning"
    before = os.environ.get("PYTHONWARNINGS")
    os.environ["PYTHONWARNINGS"] = f"{before},{quiet}" if before else quiet
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("PYTHONWARNINGS", None)
        else:
            os.environ["PYTHONWARNINGS"] = before


def _raise_terminated(signum, frame) -> None:
    raise Terminated


def _stopped(what: str, code: int) -> int:
    """After Ctrl-C or SIGTERM: stop the worker processes, say so in one line, exit with ``code``."""
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:   # a second Ctrl-C or SIGTERM must not interrupt the clean-up
        previous = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        _stop_workers()
    except Exception as exc:   # best effort: the pool may be half torn down already
        print(f"derrt: could not stop the worker processes: {exc}", file=sys.stderr)
    finally:
        if main_thread:
            for s, handler in previous.items():
                signal.signal(s, handler)
    print(f"derrt: {what}", file=sys.stderr)
    return code


def _stop_workers() -> None:
    """Kill joblib's pool of worker processes, if this run started one.

    joblib keeps its (loky) workers alive between calls to reuse them; an interrupted
    collection aborts its own tasks, but idle workers would linger until the interpreter's
    exit handlers run, and not at all if the exit is abrupt. ``get_reusable_executor()``
    would start a pool if none exists, so the module's current one is read instead.
    """
    loky = sys.modules.get("joblib.externals.loky.reusable_executor")
    if loky is not None and not hasattr(loky, "_executor"):   # a joblib that keeps its pool elsewhere
        print("derrt: warning: cannot find joblib's worker processes to stop them; some may linger",
              file=sys.stderr)
    executor = getattr(loky, "_executor", None)
    if executor is not None:
        executor.shutdown(wait=True, kill_workers=True)


if __name__ == "__main__":
    sys.exit(main())
