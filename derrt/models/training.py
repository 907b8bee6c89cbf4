"""How each shipped model is trained: one recipe per name, run by ``derrt train NAME``.

A recipe collects traces from RRT* on the environment's *training* split only and
fits the model on them; the result is what ``derrt.models.pretrained(NAME)`` loads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..exceptions import InvalidInputError
from ..traces import collect_traces


@dataclass(frozen=True)
class Recipe:
    env: str
    n_traces: int      # the paper used 200 sequences for the narrow passage
    samples: int       # RRT* iterations per training instance (the paper: 10,000)
    description: str

    def build(self):
        from .hmm import HMMSteering

        return HMMSteering(n_states=3, seed=0)


RECIPES = {
    "narrow_passage_hmm": Recipe("narrow_passage", 200, 10_000,
                                 "3-state HMM, Landmarks observer, 200 RRT* traces of 10k iterations"),
}


def train(name: str, out: str | Path | None = None, *, n_traces: int | None = None,
          samples: int | None = None, n_jobs: int = -1, progress: bool = True, traces_out=None):
    """Retrain the shipped model ``name`` from scratch; save it to ``out`` (default: in the package)."""
    if name not in RECIPES:
        raise InvalidInputError(f"no training recipe {name!r}; recipes are {sorted(RECIPES)!r}")
    r = RECIPES[name]
    traces = collect_traces(r.env, n_traces or r.n_traces, split="train", samples=samples or r.samples,
                            seed=0, n_jobs=n_jobs, progress=progress)
    if traces_out:
        traces.save(traces_out)
    model = r.build().fit(traces)
    if out is None:
        out = Path(__file__).resolve().parent / "pretrained" / f"{name}.npz"
    model.save(out)
    return model, traces
