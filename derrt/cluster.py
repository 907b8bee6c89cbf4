"""Scale-out: run derrt's parallel work (trace collection, benchmarks) on a Dask cluster.

Everything derrt fans out goes through joblib, so pointing joblib at Dask is enough:
inside ``with scale_out(address):`` every ``joblib.Parallel`` call -- in
:func:`derrt.traces.collect_traces`, ``derrt train`` and the benchmark scripts -- sends
its tasks to the cluster's workers instead of local processes. Each task is seeded
by its own instance number, so the results are the same wherever it runs.

    from derrt.cluster import scale_out
    with scale_out("tcp://scheduler:8786"):          # an existing cluster
        traces = derrt.traces.collect_traces("bug_trap", 1000)
    with scale_out("local", n_workers=4):            # a LocalCluster on this machine
        ...

Dask is an optional extra: ``pip install "derrt[dask]"``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from .exceptions import DerrtError, InvalidTypeError


@contextmanager
def scale_out(scheduler: str | None, *, connect_timeout: float = 20.0,
              **local_cluster) -> Iterator[object | None]:
    """Send joblib's work to the Dask scheduler at ``scheduler`` (``"tcp://host:port"``, given up
    after ``connect_timeout`` seconds), or to a new ``dask.distributed.LocalCluster`` for
    ``"local"`` (``local_cluster`` are its arguments); ``None`` leaves joblib's local
    processes. Yields the Dask client (or None)."""
    if scheduler is None:
        yield None
        return
    if not isinstance(scheduler, str):
        raise InvalidTypeError(f"scheduler must be an address such as 'tcp://host:8786' or 'local', "
                               f"got {scheduler!r}")
    try:
        import joblib
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise DerrtError("scale_out needs Dask's distributed scheduler: pip install \"derrt[dask]\"") from exc
    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(**{"dashboard_address": None, **local_cluster})
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=f"{connect_timeout}s")
        except OSError as exc:
            raise DerrtError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from exc
    try:
        with joblib.parallel_config(backend="dask"):
            yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
