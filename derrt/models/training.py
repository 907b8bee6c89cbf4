"""How each shipped model is trained: one recipe per name, run by ``derrt train NAME``.

A recipe collects traces from RRT* on the environment's *training* split only and
fits the model on them, rebuilding what ``derrt.models.pretrained(NAME)`` loads. :func:`train`
saves it where ``out`` says: the shipped file is replaced only when ``out`` names it
(:func:`shipped_path`).
For the roundabout the traces are what the robot drove in successful episodes of
a teacher that replans with RRT* knowing the agents' next 6 moves
(:func:`derrt.traces.collect_episode_traces`); ``n_traces`` counts those episodes
there, and ``max_samples`` is RRT*'s budget per replanning step (the traces' ``samples_per_step``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _validate
from ..exceptions import InvalidInputError
from ..seam import SteeringSettings
from ..traces import TraceSet, collect_traces


def _hmm():
    from .hmm import HMMSteering

    return HMMSteering(n_states=4, n_init=10, seed=0)


def _hmm_paper():
    from .hmm import HMMSteering

    return HMMSteering(n_states=3, seed=0)


def _passage_gru():
    from ..observers import Landmarks
    from .gru import GRUSteering

    return GRUSteering(Landmarks(offsets=True), seed=0)


def _bug_trap_gru():
    from ..observers import LocalPatch
    from .gru import GRUSteering

    return GRUSteering(LocalPatch(21, goal=True, cue=True), epochs=60, patience=8, seed=0)


def _bug_trap_gru_paper():
    from ..observers import LocalPatch
    from .gru import GRUSteering

    return GRUSteering(LocalPatch(21), epochs=60, patience=8, seed=0)


def _occupancy_gru():
    from ..observers import LocalPatch
    from .gru import GRUSteering

    return GRUSteering(LocalPatch(21, goal=True), epochs=60, patience=8, seed=0)


def _occupancy_cue_gru():
    from ..observers import LocalPatch
    from .gru import GRUSteering

    return GRUSteering(LocalPatch(21, goal=True, cue=True), epochs=60, patience=8, seed=0)


def _roundabout_gru():
    from .multiagent import AgentsGRUSteering

    return AgentsGRUSteering(epochs=200, patience=10, seed=0)


def _roundabout_hmm():
    from .multiagent import AgentsHMMSteering

    return AgentsHMMSteering(n_states=3, seed=0)


@dataclass(frozen=True)
class Recipe:
    env: str
    n_traces: int      # the paper: 200 sequences (narrow passage), 1,000 (bug trap)
    max_samples: int   # RRT* iterations per training instance (the paper: 10,000); roundabout: per step
    description: str
    build: Callable[[], object]
    #: the steering settings the model carries (``model.steering_``), chosen on the val
    #: split by the sweep named in ``tuned_by``; the step size is the training step
    steering: dict
    tuned_by: str
    #: whether ``train(..., maps=DIR)`` may retrain it on a user's map files (a model
    #: that sees only the occupancy raster and the way to the goal)
    maps: bool = False
    #: whether its model steers a body in SE(2): on map files it trains on pose queries for a
    #: footprint, with the cue as its teacher (:func:`train`'s ``footprint``)
    body: bool = False
    #: how its traces are collected, ``(n_traces, max_samples, n_jobs, progress) -> TraceSet``; None: RRT* on
    #: ``env``'s training instances (:func:`derrt.traces.collect_traces`)
    collect: Callable[[int, int, int, bool], TraceSet] | None = None
    #: what makes the teacher's traces of the collected (or loaded) ones, e.g.
    #: :func:`derrt.traces.shortcut_traces`; None: the RRT* paths as they are
    teacher: Callable[[TraceSet], TraceSet] | None = None

    def traces(self, n_traces: int, max_samples: int, n_jobs: int, progress: bool) -> TraceSet:
        """The recipe's training traces, collected afresh."""
        if self.collect is not None:
            return self.collect(n_traces, max_samples, n_jobs, progress)
        return collect_traces(self.env, n_traces, split="train", max_samples=max_samples, seed=0, n_jobs=n_jobs,
                              progress=progress)


def _episode_traces(n_episodes: int, max_samples: int, n_jobs: int, progress: bool) -> TraceSet:
    """Roundabout traces: what a teacher drove in ``n_episodes`` successful episodes (``max_samples`` per
    replanning step)."""
    from ..traces import collect_episode_traces

    return collect_episode_traces(n_episodes, agents=(1, 2, 3, 4), split="train", samples_per_step=max_samples,
                                  every=ROUNDABOUT_EVERY, seed=0, n_jobs=n_jobs, progress=progress)


#: The floors' teacher plans with their step (metres), and the learned steer steps alike.
FLOOR_STEP = 0.5   # derrt.envs.floors.STEP_SIZE


def _footprint_gru():
    from ..pose_observers import BodyView
    from .pose_gru import PoseGRUSteering

    return PoseGRUSteering(BodyView(), seed=0)


def _floor_traces(n_traces: int, max_samples: int, n_jobs: int, progress: bool) -> TraceSet:
    """Floor traces for a body: the cue's (:class:`derrt.CueSteer`, which follows the way in SE(2))
    solutions on the floors' training split, simplified, in steps of at most :data:`FLOOR_STEP`."""
    from ..envs import floor

    return _cue_traces("floor", floor, {}, n_traces, max_samples, n_jobs)


#: Start-goal distances (metres) of the pose queries a body's recipe draws on map files.
BODY_DISTANCE = (2.0, 12.0)


def _cue_traces(env: str, instances, source: dict, n_traces: int, max_samples: int, n_jobs: int) -> TraceSet:
    """The cue's solutions on ``instances("train", seed)`` for seeds 0, 1, ... until ``n_traces`` are
    solved (at most 4 x as many tried), simplified, in steps of at most :data:`FLOOR_STEP`."""
    from joblib import Parallel, delayed

    paths, seeds, tried, seed = [], [], 0, 0
    while len(paths) < n_traces and tried < 4 * n_traces:
        batch = list(range(seed, seed + max(2, 2 * (n_traces - len(paths)))))
        got = Parallel(n_jobs=n_jobs)(delayed(_cue_trace)(instances, s, max_samples) for s in batch)
        for s, path in zip(batch, got):
            if path is not None and len(paths) < n_traces:
                paths.append(path)
                seeds.append(s)
        tried += len(batch)
        seed += len(batch)
    if not paths:
        raise InvalidInputError(f"the cue solved none of {tried} training queries in {max_samples} samples: "
                                "raise the budget (--samples), or check that the body fits the maps' ways")
    meta = {"max_samples": max_samples, "teacher": "CueSteer, simplified", "tried": tried}
    return TraceSet(env, "train", paths, seeds, FLOOR_STEP, meta=meta, source=source)


def _cue_trace(instances, seed: int, max_samples: int):
    from ..rrtstar import plan
    from ..steering import CueSteer

    problem = instances("train", seed).problem
    result = plan(problem, steer=CueSteer(), max_samples=max_samples, seed=seed, step_size=FLOOR_STEP)
    if not result.solved:
        return None
    return _in_steps(problem.space, result.simplified(seed=seed).path, FLOOR_STEP)


def _in_steps(space, path, step: float):
    """``path`` with each motion cut into equal pieces of at most ``step``."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(int(math.ceil(space.distance(a, b) / step)), 1)
        out.append(space.interpolate(a, b, np.arange(1, n + 1) / n))
    return np.concatenate(out)


def _shortcut(traces: TraceSet) -> TraceSet:
    from ..traces import shortcut_traces

    return shortcut_traces(traces)


RECIPES = {
    "footprint_gru": Recipe("floor", 60, 12_000,
                            "GRU 32 over a body's steps in SE(2) (the body_view observer: the step in the "
                            "body's frame, the goal, the way to it, the clearance round the footprint), 60 "
                            "traces of the cue on the floors' training split (12k iterations, step 0.5 m), "
                            "every path simplified", _footprint_gru,
                            {"k": 32, "classic_weight": 0.1, "mode": "candidates", "clearance": False},
                            "k 8 / 16 / 32 x classic_weight 0 / 0.1 / 0.3 / 0.6 on floors val 0-9 at 6000 "
                            "samples (solved 2 / 4 / 5 of 10 at weight 0.1; the cue 3)",
                            maps=True, collect=_floor_traces, body=True),
    "narrow_passage_hmm": Recipe("narrow_passage", 200, 10_000,
                                 "4-state HMM (best of 10 EM starts), Landmarks observer, 200 RRT* traces "
                                 "of 10k iterations", _hmm,
                                 {"k": 80, "classic_weight": 0.2, "mode": "candidates"},
                                 "python benchmarks/narrow_passage.py --sweep hmm-states, then --sweep hmm"),
    "narrow_passage_hmm_paper": Recipe("narrow_passage", 200, 10_000,
                                       "the paper-faithful configuration: 3-state HMM, one EM start, the "
                                       "same traces", _hmm_paper,
                                       {"k": 80, "classic_weight": 0.2, "mode": "candidates"},
                                       "python benchmarks/narrow_passage.py --sweep hmm-paper"),
    "narrow_passage_gru": Recipe("narrow_passage", 200, 10_000,
                                 "GRU 2x32, Landmarks observer with offsets, the same 200 traces", _passage_gru,
                                 {"k": 80, "classic_weight": 0.0, "mode": "candidates"},
                                 "python benchmarks/narrow_passage.py --sweep gru"),
    "bug_trap_gru": Recipe("bug_trap", 1000, 10_000,
                           "CNN-GRU 2x32 over 21x21 patches that also sees the way to the goal and the way "
                           "out of the trap (the geodesic field's cue), 1,000 RRT* traces of 10k iterations, "
                           "every path shortcut", _bug_trap_gru,
                           {"k": 40, "classic_weight": 0.0, "mode": "candidates", "clearance": True},
                           "python benchmarks/bug_trap.py --sweep --ks 20,40 --weights 0,0.2 --clearance off,on",
                           teacher=_shortcut),
    "bug_trap_gru_paper": Recipe("bug_trap", 1000, 10_000,
                                 "the paper-faithful configuration: CNN-GRU 2x32 over 21x21 patches, the same "
                                 "traces", _bug_trap_gru_paper,
                                 {"k": 40, "classic_weight": 0.2, "mode": "candidates"},
                                 "python benchmarks/bug_trap.py --sweep --model bug_trap_gru_paper"),
    "occupancy_gru": Recipe("occupancy", 1000, 10_000,
                            "CNN-GRU 2x32 over 21x21 patches and the way to the goal, 1,000 RRT* traces of "
                            "10k iterations on procedural forests, rooms and mazes", _occupancy_gru,
                            {"k": 10, "classic_weight": 0.8, "mode": "candidates"},
                            "python benchmarks/maps.py --sweep", maps=True),
    "occupancy_cue_gru": Recipe("occupancy", 1000, 10_000,
                                "CNN-GRU 2x32 over 21x21 patches, the way to the goal and the way around the "
                                "obstacles (the geodesic field's cue), on the same RRT* traces with every path "
                                "shortcut and the queries whose start sees the goal dropped", _occupancy_cue_gru,
                                {"k": 20, "classic_weight": 0.0, "mode": "candidates"},
                                "python benchmarks/maps.py --sweep occupancy_cue_gru", maps=True,
                                teacher=_shortcut),
    "roundabout_gru": Recipe("roundabout", 200, 100,
                             "per-agent GRU 2x32, Agents observer, traces of 200 successful episodes of "
                             "RRT* with 6 steps of foresight (1-4 agents, one trace every 15 steps)",
                             _roundabout_gru, {"k": 10, "classic_weight": 0.2, "mode": "candidates"},
                             "python benchmarks/roundabout.py --sweep gru", collect=_episode_traces),
    "roundabout_hmm": Recipe("roundabout", 200, 100,
                             "per-agent 3-state HMM, Agents observer, the same traces", _roundabout_hmm,
                             {"k": 40, "classic_weight": 0.2, "mode": "candidates"},
                             "python benchmarks/roundabout.py --sweep hmm", collect=_episode_traces),
}

#: Time steps between two traces cut from one roundabout episode (about 3 per episode, as the paper's
#: 600 sequences from 200 maps).
ROUNDABOUT_EVERY = 15


def recipe_steering(name: str, model) -> SteeringSettings:
    """The settings recipe ``name`` gives its model: the val-chosen ones at the model's training step."""
    return SteeringSettings(**RECIPES[name].steering, step_size=model.step_size_)


def train(name: str, out: str | Path | None = None, *, n_traces: int | None = None,
          max_samples: int | None = None, n_jobs: int = -1, progress: bool = True, traces_out=None,
          traces_in=None, maps=None, resolution: float | None = None,
          distance: tuple[float, float] | None = None, footprint=None):
    """Retrain the shipped model ``name`` from scratch; save it to ``out`` if given.

    Returns ``(model, traces)``. Nothing is written unless ``out`` says where: the
    shipped file inside the package changes only when ``out`` names it
    (``derrt/models/pretrained/NAME.npz``).

    ``traces_in`` reuses a trace file saved by an earlier run (``traces_out``) instead
    of collecting the traces again; it must come from the recipe's environment's
    training split (or from map files, for a recipe that trains on them).

    ``maps`` (a folder of map files or a list of them; ``resolution`` as for
    :meth:`derrt.World.load`) trains the recipe's model on a user's own maps instead:
    RRT* traces on random start-goal queries there
    (:class:`~derrt.envs.map_files.MapQueries`, ``n_traces`` of them, the recipe's
    count by default; start and goal ``distance`` world units apart, the recipe's
    generator's range by default), the recipe's step and carried settings. Only recipes whose
    model reads nothing but the map take ``maps``. A body's recipe (``footprint_gru``) trains
    there on pose queries for ``footprint`` (a polygon; default the floors' 0.6 m x 0.4 m body;
    start and goal :data:`BODY_DISTANCE` metres apart by default), taught by the cue.

    The model records how it was trained in ``model.trained_on_`` (saved in its file): the
    recipe, the traces' environment, split and count, RRT*'s budget per trace, the map files
    (or None) and the trace file it was trained from (or None).
    """
    _validate.flag("progress", progress)
    if name not in RECIPES:
        raise InvalidInputError(f"no training recipe {name!r}; recipes are {sorted(RECIPES)!r}")
    r = RECIPES[name]
    if maps is not None or resolution is not None or distance is not None:
        if not r.maps:
            trainable = sorted(k for k, v in RECIPES.items() if v.maps)
            raise InvalidInputError(f"{name} cannot train on map files (it reads more than the map); "
                                    f"recipes that can: {trainable!r}")
        if maps is None:
            raise InvalidInputError("resolution and distance apply to training on map files: pass maps too")
    if footprint is not None and not (r.body and maps is not None):
        raise InvalidInputError(f"footprint= trains a body's recipe on your map files (footprint_gru with maps=); "
                                f"{name} {'draws its floors for the default body' if r.body else 'has no body'}")
    if traces_in is not None:
        traces = TraceSet.load(traces_in)
        allowed = [(r.env, "train")] + ([("maps", "train")] if r.maps else [])
        if (traces.env, traces.split) not in allowed:
            raise InvalidInputError(f"{traces_in} holds {traces.env}/{traces.split} traces; "
                                    f"{name} trains on {' or '.join(f'{e}/{s}' for e, s in allowed)}")
    elif maps is not None and r.body:
        from ..envs.floors import DEFAULT_FOOTPRINT
        from ..envs.floors import GOAL_RADIUS as BODY_GOAL_RADIUS
        from ..envs.map_files import MapQueries

        queries = MapQueries(maps, resolution=resolution, step_size=FLOOR_STEP, goal_radius=BODY_GOAL_RADIUS,
                             distance=distance or BODY_DISTANCE, footprint=footprint or DEFAULT_FOOTPRINT)
        traces = _cue_traces("maps", queries, queries.to_dict(), n_traces or r.n_traces,
                             max_samples or r.max_samples, n_jobs)
    elif maps is not None:
        from ..envs.map_files import MapQueries
        from ..envs.occupancy import DISTANCE, GOAL_RADIUS, STEP_SIZE

        # the procedural maps' step, goal radius and query range (the maps recipes train on them)
        queries = MapQueries(maps, resolution=resolution, step_size=STEP_SIZE, goal_radius=GOAL_RADIUS,
                             distance=distance or DISTANCE)
        _check_cells(name, r.build().observer, queries)
        traces = collect_traces(queries, n_traces or r.n_traces, split="train",
                                max_samples=max_samples or r.max_samples,
                                seed=0, n_jobs=n_jobs, progress=progress)
    else:
        traces = r.traces(n_traces or r.n_traces, max_samples or r.max_samples, n_jobs, progress)
    if traces_out:
        traces.save(traces_out)
    if r.teacher is not None:
        traces = r.teacher(traces)
    model = r.build()
    from .hmm import HMMSteering

    if not isinstance(model, HMMSteering):   # a GRU: its epochs show a bar (EM is quick and quiet)
        model.progress = progress
    model.fit(traces)
    model.steering_ = recipe_steering(name, model)
    model.recipe_ = name
    budget = {k: traces.meta[k] for k in ("max_samples", "samples_per_step", "samples") if k in traces.meta}
    model.trained_on_ = {"recipe": name, "traces": traces.env, "split": traces.split, "n_traces": len(traces),
                         **budget, "maps": traces.source.get("maps"),
                         "from_traces": None if traces_in is None else str(traces_in),
                         **({"teacher": traces.meta.get("teacher")} if r.teacher is not None else {})}
    if out is not None:
        model.save(out)
    return model, traces


def _check_cells(name: str, observer, queries) -> None:
    """Refuse maps drawn at another cell size than the raster the recipe's model watches: its
    steps and patches are learnt in those cells, and planning with it there is refused too."""
    from ..observers import RasterObserver

    if not isinstance(observer, RasterObserver):
        return
    res = observer.resolution
    for path in queries.paths:
        cell = queries.world(path).cell_size
        if cell is not None and not math.isclose(cell, res, rel_tol=1e-9):
            raise InvalidInputError(f"{path} has {cell:g} units per cell, and {name} watches the map at {res:g} "
                                    f"per cell: train with resolution={res:g} (CLI: --resolution {res:g}) to "
                                    f"work in the map's cells, and distances (--distance) in cells: the "
                                    f"map's units / {cell:g}")


def shipped_path(name: str) -> Path:
    """Where the package keeps the shipped model ``name`` (what ``out`` names to replace it)."""
    return Path(__file__).resolve().parent / "pretrained" / f"{name}.npz"
