"""Keeping the planning loop off BLAS thread pools.

The planner's matrices are tiny (a few candidates times a few features, one GRU
step): waking OpenBLAS's thread pool for them costs 10-20x the arithmetic, and far
more when other programs share the cores. So :func:`derrt.plan` runs with every BLAS
library limited to one thread (:func:`single_threaded`), deliberately: planning is
single-threaded, and parallelism comes from planning many problems in separate
processes (trace collection, the benchmarks). Training (PyTorch) keeps torch's own
thread setting; see docs/usage.md.

The libraries are found once per process (threadpoolctl scans the loaded shared
objects, about 5 ms); entering the limit afterwards costs about 20 µs a plan.
"""

from __future__ import annotations

from contextlib import AbstractContextManager

from threadpoolctl import ThreadpoolController

_controller: ThreadpoolController | None = None


def single_threaded() -> AbstractContextManager:
    """A context in which every loaded BLAS library uses one thread."""
    global _controller
    if _controller is None:
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")
