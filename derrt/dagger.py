"""DAgger for the roundabout's students: label the states the student reaches, not the teacher's.

A per-agent model trained on the teacher's episodes (:func:`derrt.traces.collect_episode_traces`)
has only seen the states the teacher drives through. Planning on its own, it soon
stands where the teacher never stood -- closer to an agent, later, off the teacher's
line -- and there it has no example of what to do. DAgger (Ross, Gordon, Bagnell,
2011) closes that gap: roll the student out, let the teacher take over from the
states it visits, and add what the teacher drove from there to the training set;
retrain on everything gathered so far; repeat.

- :func:`dagger_traces` -- one round's new traces: the student's episodes on
  ``split`` instances, the teacher (:class:`derrt.agents.ForesightPlanner`) resuming
  each one every ``every`` steps and a few steps before a collision, a trace where
  the teacher then succeeds;
- :func:`dagger` -- the rounds: fit, roll out, aggregate, refit, with a callback after
  each round (the benchmark reports each round's model on val there).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import _validate
from .collision import make_checker
from .exceptions import InvalidInputError
from .traces import TraceSet, _stopping, check_episode_settings, resample_path

#: Steps before a student's collision from which the teacher also takes over (0: the
#: state it made the fatal move from): where the student went wrong is what its
#: training lacked most.
BEFORE_COLLISION = (0, 2, 5)


def _takeover_times(steps: int, collided: bool, every: int) -> list[int]:
    """The time steps of a student episode of ``steps`` steps from which the teacher resumes."""
    last = steps - 1 if collided else steps          # a collision's final position is not a state to resume
    times = set(range(0, last, every))
    if collided:
        times |= {last - b for b in BEFORE_COLLISION if last - b >= 0}
    return sorted(times)


_students: dict[str, object] = {}


def _student(model_file: str):
    """The student saved in ``model_file``, loaded once per worker process (models hold
    weak references and do not pickle; a file travels to the workers instead)."""
    if model_file not in _students:
        from .models.io import load

        _students.clear()
        _students[model_file] = load(model_file)
    return _students[model_file]


def _student_episode(model_file: str, n_agents: int, split: str, seed: int, samples_per_step: int, every: int,
                     horizon: int, foresight: int, k, classic_weight) -> tuple[str, list[tuple[int, np.ndarray]]]:
    """The student's outcome on one instance and the (t0, trace) pairs the teacher drove from its states."""
    from .agents import ForesightPlanner, simulate
    from .envs.roundabout import roundabout

    scenario = roundabout(n_agents, split, seed)
    student = simulate(scenario, _student(model_file), samples_per_step=samples_per_step, seed=seed, k=k,
                       classic_weight=classic_weight)
    p = scenario.problem
    checker = make_checker(p.world, p.robot_radius)
    teacher = ForesightPlanner(foresight)
    out = []
    for t0 in _takeover_times(student.steps, student.outcome == "collision", every):
        taken = simulate(scenario, samples_per_step=samples_per_step, seed=seed, planner=teacher,
                         start_time=t0, position=student.path[t0])
        if not taken.success:
            continue
        trace = resample_path(taken.path, scenario.step_size, checker.motion_valid)[:horizon + 1]
        if len(trace) >= 3:
            out.append((t0, trace))
    return student.outcome, out


def dagger_traces(model, n_episodes: int, agents=(1, 2, 3, 4), split: str = "train", *, seed: int = 0,
                  samples_per_step: int = 100, every: int = 10, horizon: int = 8, foresight: int = 6,
                  k: int | None = None, classic_weight: float | None = None, n_jobs: int = -1,
                  progress: bool = True) -> TraceSet:
    """One DAgger round's traces: the teacher's paths from the states ``model`` reaches.

    The student (``model`` with its carried steer settings, or ``k`` / ``classic_weight``)
    plays ``n_episodes`` roundabout instances ``seed, seed + 1, ...`` of ``split``,
    instance i with ``agents[i % len(agents)]`` agents. From its position at every
    ``every``-th step (and 0, 2 and 5 steps before the move that collided) the teacher -- RRT* among
    the agents' next ``foresight`` moves -- drives on; where it reaches the goal, the
    path it drove from that state, resampled and cut to ``horizon`` steps, is a trace
    paired with the snapshot at that time (the traces of
    :func:`derrt.traces.collect_episode_traces`, on the student's states). ``meta``
    counts the student's successes.
    """
    agents = check_episode_settings(n_episodes, agents, samples_per_step, every, horizon, seed, n_jobs, progress)
    _validate.integer("foresight", foresight, minimum=1)
    from joblib import Parallel, delayed
    from tqdm.auto import tqdm

    from .envs.roundabout import STEP_SIZE

    seeds = list(range(seed, seed + n_episodes))
    paths, trace_seeds, n_agents, t0s, successes = [], [], [], [], 0
    with tempfile.TemporaryDirectory(prefix="derrt-dagger-") as folder:
        model_file = str(Path(folder) / "student.npz")
        model.save(model_file)
        results = Parallel(n_jobs=n_jobs, return_as="generator")(
            delayed(_student_episode)(model_file, agents[s % len(agents)], split, s, samples_per_step, every,
                                      horizon, foresight, k, classic_weight) for s in seeds)
        with _stopping(results), tqdm(total=n_episodes, desc=f"DAgger roundabout/{split}", unit="episode",
                                      disable=not progress) as bar:
            for (outcome, cut), s in zip(results, seeds):
                successes += outcome == "success"
                bar.update(1)
                for t0, trace in cut:
                    paths.append(trace)
                    trace_seeds.append(s)
                    n_agents.append(agents[s % len(agents)])
                    t0s.append(t0)
    meta = {"samples_per_step": samples_per_step, "episodes": n_episodes, "student_successes": successes,
            "foresight": foresight, "dagger": True}
    return TraceSet("roundabout", split, paths, trace_seeds, float(STEP_SIZE), meta,
                    columns={"n_agents": n_agents, "t0": t0s})


def aggregate(a: TraceSet, b: TraceSet) -> TraceSet:
    """Two roundabout trace sets of one split and step as one (DAgger's growing data set)."""
    if (a.env, a.split, a.step_size) != (b.env, b.split, b.step_size):
        raise InvalidInputError(f"cannot aggregate {a.env}/{a.split} traces at step {a.step_size} with "
                                f"{b.env}/{b.split} traces at step {b.step_size}")
    for t in (a, b):
        missing = [c for c in ("n_agents", "t0") if len(t.columns.get(c, ())) != len(t)]
        if missing:
            raise InvalidInputError(f"cannot aggregate roundabout traces without their columns {missing}")
    columns = {c: list(a.columns[c]) + list(b.columns[c]) for c in ("n_agents", "t0")}
    meta = {"rounds": a.meta.get("rounds", 0) + 1, "base": a.meta.get("base", a.meta),
            "dagger_traces": a.meta.get("dagger_traces", 0) + len(b),
            "student_successes_last": f"{b.meta.get('student_successes', '?')}/{b.meta.get('episodes', '?')}"}
    return TraceSet(a.env, a.split, list(a.paths) + list(b.paths), list(a.seeds) + list(b.seeds), a.step_size,
                    meta, columns=columns)


def dagger(build: Callable[[], object], traces: TraceSet, rounds: int, episodes: int, *, seed: int = 100_000,
           on_round: Callable[[int, object, TraceSet], None] | None = None, n_jobs: int = -1,
           progress: bool = True, **settings) -> tuple[object, TraceSet]:
    """``rounds`` rounds of DAgger from the teacher's ``traces``; the last model and all traces.

    Round 0 fits ``build()`` on ``traces``; round r >= 1 rolls the round-(r - 1) model
    out on ``episodes`` new train instances (seeds from ``seed + (r - 1) * episodes``),
    adds :func:`dagger_traces` to the set and fits a fresh ``build()`` on all of it.
    ``on_round(r, model, traces)`` runs after every fit, round 0 included.
    ``settings`` go to :func:`dagger_traces` (``k``, ``classic_weight``, ``every``, ...).
    """
    rounds = _validate.integer("rounds", rounds, minimum=0)
    episodes = _validate.integer("episodes", episodes, minimum=1)
    if traces.env != "roundabout":
        raise InvalidInputError(f"DAgger here needs roundabout traces, got {traces.env!r} traces")
    model = build().fit(traces)
    if on_round is not None:
        on_round(0, model, traces)
    for r in range(1, rounds + 1):
        new = dagger_traces(model, episodes, seed=seed + (r - 1) * episodes, n_jobs=n_jobs, progress=progress,
                            **settings)
        traces = aggregate(traces, new)
        model = build().fit(traces)
        if on_round is not None:
            on_round(r, model, traces)
    return model, traces
