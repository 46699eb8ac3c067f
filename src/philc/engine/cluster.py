"""The Dask engine of a sweep: a client on an existing scheduler, or on a ``LocalCluster`` of
spawned one-thread worker processes that share the persistent compilation cache."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..compile_cache import worker_cache, worker_environment
from ..errors import InvalidArgumentError

__all__ = ["dask_client"]


def _probe(address: str) -> None:
    """Raise ConnectionRefusedError at once if nothing listens at a ``tcp://host:port``."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme not in ("tcp", "") or parts.hostname is None or parts.port is None:
        return  # another transport (tls, ucx, inproc): Dask's own connect decides
    try:
        socket.create_connection((parts.hostname, parts.port), timeout=5).close()
    except TimeoutError:
        return  # slow to answer is not refused: let Dask try


@contextmanager
def dask_client(address: str | None, workers: int, cache: Path | None = None) -> Iterator[Any]:
    """A Dask client on the scheduler at ``address``, or on a new ``LocalCluster`` of
    ``workers`` processes (one thread each, spawned: JAX is not fork-safe), closed on exit.

    The local workers get JAX's persistent compilation cache in ``cache`` (default: this
    process's, if it has one; set in the workers' environment, not in this process's) and run
    without Dask's statistical profiler and GIL monitor (runs are long CPU-bound tasks).
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover
        from ..errors import MissingDependencyError

        raise MissingDependencyError(
            "sweeps need Dask distributed: pip install 'philc[sweep]'"
        ) from exc
    if address is not None:
        try:
            _probe(address)  # a refused connection fails now, not after Dask's 10 s of retries
            client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise InvalidArgumentError(
                f"cannot reach the Dask scheduler at {address!r} ({type(exc).__name__}: {exc}); "
                f"start one with `dask scheduler` (and workers with `dask worker {address}`) or "
                f"leave --scheduler out for a local cluster"
            ) from None
        with client:
            yield client
        return
    import logging

    import dask

    # closing a cluster whose workers still hold JAX threads logs "still alive ... killing"
    logging.getLogger("distributed.nanny").setLevel(logging.ERROR)
    env = {}
    cache = cache if cache is not None else worker_cache(None)
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        env = worker_environment(cache)
    # the nanny hands its Dask configuration to the workers it spawns
    config = {
        "distributed.worker.multiprocessing-method": "spawn",
        "distributed.worker.profile.enabled": False,
        "distributed.admin.system-monitor.gil.enabled": False,
    }
    with (
        dask.config.set(config),  # for the whole life of the cluster: restarted workers too
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,  # no Bokeh dashboard: ~1 s of start-up nobody looks at
            env=env,  # set in each worker process, not in this one
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client
