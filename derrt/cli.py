"""The ``derrt`` command line: ``derrt plan`` plans with RRT* or DeRRT* (``--model``) on a
demo world, a generated instance (``ENV:SPLIT:SEED``, e.g. ``narrow_passage:test:3``), a
JSON world file or a map file (MovingAI ``.map``, ROS ``.yaml``, ``.png``/``.pgm``/``.ppm``;
``--start``/``--goal`` say where); ``derrt train`` retrains a shipped model."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from .envs import DEMOS, ENVS, Roundabout, demo
from .exceptions import DerrtError, InvalidInputError
from .maps import SUFFIXES
from .problem import Problem
from .rrtstar import plan
from .world import World, load_world_file

MAP_SUFFIXES = tuple(x for x in SUFFIXES if x != ".json")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="derrt", description="Learned sampling-based motion planning.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan", help="plan with RRT* (or DeRRT* with --model) and draw the tree and path")
    p.add_argument("--world", default="forest",
                   help=f"a demo world ({', '.join(sorted(DEMOS))}), a generated instance ENV:SPLIT:SEED "
                        f"(ENV one of {', '.join(sorted(ENVS))}; e.g. narrow_passage:test:3), a JSON world file "
                        "or a map file (.map, .yaml, .png, .pgm, .ppm; give --start and --goal)")
    p.add_argument("--start", type=float, nargs=2, metavar=("X", "Y"), default=None,
                   help="the start (required for a map file; overrides a world's own)")
    p.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"), default=None,
                   help="the goal (required for a map file; overrides a world's own)")
    p.add_argument("--goal-radius", type=float, default=None,
                   help="radius of the goal region (default: the world's, else 1)")
    p.add_argument("--robot-radius", type=float, default=None,
                   help="radius of a disc robot (default: the world's, else 0, a point)")
    p.add_argument("--resolution", type=float, default=None,
                   help="a map file's world units per cell (default: the file's, else 1)")
    p.add_argument("--origin", type=float, nargs=2, metavar=("X", "Y"), default=None,
                   help="world coordinates of a map file's lower-left corner (default: the file's, else 0 0)")
    p.add_argument("--model", default=None,
                   help="plan with DeRRT*: a shipped model's name (e.g. narrow_passage_gru) or a model file; "
                        "its carried settings apply unless --k/--classic-weight/--mode/--step-size are given")
    p.add_argument("--k", type=int, default=None, help="DeRRT* candidates per expansion (default: the model's)")
    p.add_argument("--classic-weight", type=float, default=None,
                   help="DeRRT* weight of the classic steer in the mixture (default: the model's)")
    p.add_argument("--mode", choices=("candidates", "proposal"), default=None,
                   help="DeRRT* steer mode (default: the model's)")
    p.add_argument("--samples", type=int, default=3000, help="planner iterations (default 3000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--step-size", type=float, default=None,
                   help="steering range (default: the model's, else the instance's or the world's)")
    p.add_argument("--goal-bias", type=float, default=0.05)
    p.add_argument("--collision", choices=("auto", "geos", "vector", "fcl"), default="auto",
                   help="collision backend (default auto: GEOS)")
    p.add_argument("--informed", action="store_true",
                   help="Informed RRT*: once a path exists, sample only where it can be improved")
    p.add_argument("--out", default=None, help="write a picture of the tree and path here (PNG)")
    t = sub.add_parser("train", help="retrain a shipped model from scratch, or on your own maps")
    t.add_argument("name", help="the model's name, e.g. narrow_passage_hmm")
    t.add_argument("--out", default=None, help="where to save it (default: inside the package)")
    t.add_argument("--maps", default=None,
                   help="train on your own map files instead (a folder of .map/.yaml/.png/.pgm/.ppm/.json; "
                        "occupancy_gru only; needs --out)")
    t.add_argument("--resolution", type=float, default=None,
                   help="with --maps: world units per map cell (default: 1, or what a ROS YAML says)")
    t.add_argument("--distance", type=float, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="with --maps: how far apart the training queries' start and goal are, in world units "
                        "(default 30 100, as the procedural maps)")
    t.add_argument("--traces", type=int, default=None, help="training traces (default: the recipe's)")
    t.add_argument("--samples", type=int, default=None, help="RRT* iterations per trace (default: the recipe's)")
    t.add_argument("--jobs", type=int, default=-1, help="parallel processes (joblib; default all cores)")
    t.add_argument("--save-traces", default=None, help="also save the traces (.npz)")
    t.add_argument("--from-traces", default=None, help="train on these saved traces instead of collecting them")
    t.add_argument("--scheduler", default=None,
                   help="collect the traces on a Dask cluster: its scheduler's address (tcp://host:8786), or "
                        "'local' for a LocalCluster here (needs pip install \"derrt[dask]\")")
    args = parser.parse_args(argv)
    try:
        if args.command == "train":
            return _train(args)
        return _plan(args)
    except DerrtError as exc:
        print(f"derrt: error: {exc}", file=sys.stderr)
        return 2


def _train(args: argparse.Namespace) -> int:
    import time

    from .cluster import scale_out
    from .models.training import train

    t0 = time.perf_counter()
    with scale_out(args.scheduler):
        model, traces = train(args.name, args.out, n_traces=args.traces, samples=args.samples,
                              n_jobs=args.jobs, traces_out=args.save_traces, traces_in=args.from_traces,
                              maps=args.maps, resolution=args.resolution,
                              distance=None if args.distance is None else tuple(args.distance))
    if hasattr(model, "monitor_"):
        hist = model.monitor_.history
        fit = f"EM: {len(hist)} iterations, log-likelihood {hist[-1]:.2f}"
    else:
        fit = f"{len(model.history_)} epochs, best validation log-density {-model.best_val_nll_:.3f} per step"
    where = f" on {len(traces.source['maps'])} map files" if traces.env == "maps" else ""
    print(f"trained {args.name} on {len(traces)} traces{where} ({sum(len(p) for p in traces.paths)} points) in "
          f"{time.perf_counter() - t0:.1f}s; {fit}")
    return 0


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
        problem = Problem(world, args.start, args.goal)
    elif args.resolution is not None or args.origin is not None:
        raise InvalidInputError("--resolution and --origin apply to map files (.map, .yaml, .png, .pgm, .ppm)")
    changes = {"start": args.start, "goal": args.goal, "goal_radius": args.goal_radius,
               "robot_radius": args.robot_radius}
    if any(v is not None for v in changes.values()):
        kept = {k: getattr(problem, k) if v is None else v for k, v in changes.items()}
        problem = Problem(problem.world, kept.pop("start"), kept.pop("goal"), **kept,
                          landmarks=problem.landmarks, agents=problem.agents)
    return problem, step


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
        scenario = ENVS[env](split, int(seed))
        if isinstance(scenario, Roundabout):   # the agents where they are at t = 0, as discs
            return scenario.snapshot(0), scenario.step_size
        return scenario.problem, scenario.step_size
    if Path(spec).suffix.lower() in MAP_SUFFIXES:
        return None, None
    data = load_world_file(spec)
    return Problem.from_dict(data), data.get("step_size")


def _load_model(spec: str):
    from .models import load, pretrained

    if spec in pretrained():
        return pretrained(spec)
    if Path(spec).is_file():
        return load(spec)
    raise InvalidInputError(f"--model {spec!r} is neither a shipped model ({', '.join(pretrained())}) nor a file")


def _plan(args: argparse.Namespace) -> int:
    problem, step = _world(args)
    settings = {"k": args.k, "classic_weight": args.classic_weight, "mode": args.mode}
    if args.model is None:
        if any(v is not None for v in settings.values()):
            raise InvalidInputError("--k, --classic-weight and --mode configure DeRRT*: give --model too")
        step = args.step_size if args.step_size is not None else step
        result = plan(problem, max_samples=args.samples, seed=args.seed, step_size=step,
                      goal_bias=args.goal_bias, collision=args.collision, informed=args.informed)
    else:   # the model's carried step size unless --step-size is given
        result = plan(problem, model=_load_model(args.model), max_samples=args.samples, seed=args.seed,
                      step_size=args.step_size, goal_bias=args.goal_bias, collision=args.collision,
                      informed=args.informed, **settings)
    s = result.stats
    cost = f"{result.cost:.3f}" if result.solved else "inf"
    print(f"status={result.status.name} cost={cost} samples={s.samples} nodes={s.nodes} "
          f"valid_moves={s.valid_moves} rejected_moves={s.rejected_moves} "
          f"collision_checks={s.collision_checks} time={s.time_s:.3f}s setup_time={s.setup_time_s:.3f}s "
          f"first_solution_sample={s.first_solution_sample}"
          + (f" steer_time={s.steer_time_s:.3f}s" if args.model else ""))
    if args.out:
        from .viz import plot

        try:
            plot(result, problem, path=args.out)
        except (OSError, ValueError) as exc:
            print(f"derrt: error: cannot write {args.out!r}: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
