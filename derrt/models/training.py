"""How each shipped model is trained: one recipe per name, run by ``derrt train NAME``.

A recipe collects traces from RRT* on the environment's *training* split only and
fits the model on them; the result is what ``derrt.models.pretrained(NAME)`` loads.
For the roundabout the traces are what the robot drove in successful episodes of
a teacher that replans with RRT* knowing the agents' next 6 moves
(:func:`derrt.traces.collect_episode_traces`); ``n_traces`` counts those episodes
(maps) there, and ``samples`` is RRT*'s budget per replanning.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import InvalidInputError
from ..traces import TraceSet, collect_traces
from .base import SteeringSettings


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

    return GRUSteering(LocalPatch(21, goal=True), epochs=60, patience=8, seed=0)


def _bug_trap_gru_paper():
    from ..observers import LocalPatch
    from .gru import GRUSteering

    return GRUSteering(LocalPatch(21), epochs=60, patience=8, seed=0)


def _occupancy_gru():
    from ..observers import LocalPatch
    from .gru import GRUSteering

    return GRUSteering(LocalPatch(21, goal=True), epochs=60, patience=8, seed=0)


def _roundabout_gru():
    from .multiagent import AgentsGRUSteering

    return AgentsGRUSteering(epochs=200, patience=10, seed=0)


def _roundabout_hmm():
    from .multiagent import AgentsHMMSteering

    return AgentsHMMSteering(3, seed=0)


@dataclass(frozen=True)
class Recipe:
    env: str
    n_traces: int      # the paper: 200 sequences (narrow passage), 1,000 (bug trap)
    samples: int       # RRT* iterations per training instance (the paper: 10,000)
    description: str
    build: Callable[[], object]
    #: the steering settings the model carries (``model.steering_``), chosen on the val
    #: split by the sweep named in ``tuned_by``; the step size is the training step
    steering: dict
    tuned_by: str
    #: whether ``train(..., maps=DIR)`` may retrain it on a user's map files (a model
    #: that sees only the occupancy raster and the way to the goal)
    maps: bool = False


RECIPES = {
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
                           "CNN-GRU 2x32 over 21x21 patches that also sees the way to the goal, 1,000 RRT* "
                           "traces of 10k iterations", _bug_trap_gru,
                           {"k": 40, "classic_weight": 0.0, "mode": "candidates"},
                           "python benchmarks/bug_trap.py --sweep"),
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
    "roundabout_gru": Recipe("roundabout", 200, 100,
                             "per-agent GRU 2x32, Agents observer, traces of 200 successful episodes of "
                             "RRT* with 6 steps of foresight (1-4 agents, one trace every 15 steps)",
                             _roundabout_gru, {"k": 10, "classic_weight": 0.2, "mode": "candidates"},
                             "python benchmarks/roundabout.py --sweep gru"),
    "roundabout_hmm": Recipe("roundabout", 200, 100,
                             "per-agent 3-state HMM, Agents observer, the same traces", _roundabout_hmm,
                             {"k": 40, "classic_weight": 0.2, "mode": "candidates"},
                             "python benchmarks/roundabout.py --sweep hmm"),
}

#: Time steps between two traces cut from one roundabout episode (about 3 per episode, as the paper's
#: 600 sequences from 200 maps).
ROUNDABOUT_EVERY = 15


def recipe_steering(name: str, model) -> SteeringSettings:
    """The settings recipe ``name`` gives its model: the val-chosen ones at the model's training step."""
    return SteeringSettings(**RECIPES[name].steering, step_size=model.step_size_)


def train(name: str, out: str | Path | None = None, *, n_traces: int | None = None,
          samples: int | None = None, n_jobs: int = -1, progress: bool = True, traces_out=None,
          traces_in=None, maps=None, resolution: float | None = None,
          distance: tuple[float, float] | None = None):
    """Retrain the shipped model ``name`` from scratch; save it to ``out`` (default: in the package).

    ``traces_in`` reuses a trace file saved by an earlier run (``traces_out``) instead
    of collecting the traces again; it must come from the recipe's environment's
    training split (or from map files, for a recipe that trains on them).

    ``maps`` (a folder of map files or a list of them; ``resolution`` as for
    :meth:`derrt.World.load`) trains the recipe's model on a user's own maps instead:
    RRT* traces on random start-goal queries there
    (:class:`~derrt.envs.map_files.MapQueries`, ``n_traces`` of them, the recipe's
    count by default; start and goal ``distance`` world units apart, the recipe's
    generator's range by default), the recipe's step and carried settings. Only recipes whose
    model reads nothing but the map take ``maps``, and ``out`` is then required:
    the shipped file stays the shipped model.
    """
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
        if out is None:
            raise InvalidInputError(f"training {name} on your own maps needs out=: where to save the model "
                                    "(the shipped file stays the shipped model)")
    if traces_in is not None:
        traces = TraceSet.load(traces_in)
        allowed = [(r.env, "train")] + ([("maps", "train")] if r.maps else [])
        if (traces.env, traces.split) not in allowed:
            raise InvalidInputError(f"{traces_in} holds {traces.env}/{traces.split} traces; "
                                    f"{name} trains on {' or '.join(f'{e}/{s}' for e, s in allowed)}")
    elif maps is not None:
        from ..envs.map_files import MapQueries
        from ..envs.occupancy import DISTANCE, GOAL_RADIUS, STEP_SIZE

        # the procedural maps' step, goal radius and query range (the maps recipes train on them)
        queries = MapQueries(maps, resolution=resolution, step_size=STEP_SIZE, goal_radius=GOAL_RADIUS,
                             distance=distance or DISTANCE)
        traces = collect_traces(queries, n_traces or r.n_traces, split="train", samples=samples or r.samples,
                                seed=0, n_jobs=n_jobs, progress=progress)
    elif r.env == "roundabout":
        from ..traces import collect_episode_traces

        traces = collect_episode_traces(n_traces or r.n_traces, agents=(1, 2, 3, 4), split="train",
                                        samples_per_step=samples or r.samples, every=ROUNDABOUT_EVERY,
                                        seed=0, n_jobs=n_jobs, progress=progress)
    else:
        traces = collect_traces(r.env, n_traces or r.n_traces, split="train", samples=samples or r.samples,
                                seed=0, n_jobs=n_jobs, progress=progress)
    if traces_out:
        traces.save(traces_out)
    model = r.build()
    if hasattr(model, "progress"):
        model.progress = progress
    model.fit(traces)
    model.steering_ = recipe_steering(name, model)
    if out is None:
        out = Path(__file__).resolve().parent / "pretrained" / f"{name}.npz"
    model.save(out)
    return model, traces
