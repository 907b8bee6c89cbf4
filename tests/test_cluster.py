"""Scale-out on Dask: the same traces and benchmark rows on a LocalCluster as in local processes."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from derrt.cluster import scale_out
from derrt.exceptions import DerrtError, InvalidTypeError
from derrt.traces import collect_traces

pytest.importorskip("dask.distributed")

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
#: Per-run fields that measure time: they differ between any two runs.
TIMING = ("first_solution_time", "time_s", "us_per_iteration", "steer_us_per_iteration", "us_per_valid_move")


@pytest.fixture(scope="module")
def benchmark_module():
    """benchmarks/narrow_passage.py, importable by name in the cluster's worker processes too."""
    saved = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(BENCHMARKS), saved]))
    sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location("narrow_passage", BENCHMARKS / "narrow_passage.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["narrow_passage"] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("narrow_passage", None)
    sys.path.remove(str(BENCHMARKS))
    if saved is None:
        os.environ.pop("PYTHONPATH")
    else:
        os.environ["PYTHONPATH"] = saved


@pytest.mark.slow   # a two-worker LocalCluster and local process pools: ~10 s
def test_traces_and_a_benchmark_are_the_same_on_a_local_cluster(benchmark_module):
    local_traces = collect_traces("narrow_passage", 3, "train", 400, seed=0, n_jobs=2, progress=False)
    local_rows = benchmark_module.run_all(["RRT*", "DeRRT*/GRU"], 3, 300, "val", 2)
    with scale_out("local", n_workers=2, threads_per_worker=1) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        traces = collect_traces("narrow_passage", 3, "train", 400, seed=0, n_jobs=2, progress=False)
        rows = benchmark_module.run_all(["RRT*", "DeRRT*/GRU"], 3, 300, "val", 2)
    assert traces.seeds == local_traces.seeds
    assert len(traces.paths) == len(local_traces.paths) == 3
    assert all(np.array_equal(a, b) for a, b in zip(traces.paths, local_traces.paths))
    strip = [{k: v for k, v in r.items() if k not in TIMING} for r in rows]
    assert strip == [{k: v for k, v in r.items() if k not in TIMING} for r in local_rows]


def test_scale_out_refuses_bad_schedulers():
    with scale_out(None) as client:
        assert client is None
    with pytest.raises(InvalidTypeError, match="scheduler must be an address"):
        with scale_out(8786):
            pass
    with pytest.raises(DerrtError, match="cannot reach the Dask scheduler"):
        with scale_out("tcp://127.0.0.1:9", connect_timeout=1.0):
            pass
