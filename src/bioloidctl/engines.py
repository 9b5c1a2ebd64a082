"""Where batches of independent jobs run (workspace chunks, simulations): this process, or a Dask
distributed cluster."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from .errors import BioloidError, MissingDependencyError


def dask_mapper(scheduler: str | None, workers: int = 2):
    """A mapper ``(fn(a, b), plan) → results`` (e.g. the ``map_chunks`` of
    :func:`~bioloidctl.kinematics.workspace.sweep`) running on Dask:
    the cluster at ``scheduler`` (``tcp://host:8786``), or a local cluster when ``None``.
    Results come back in plan order, so the numbers equal the local engine's."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise MissingDependencyError(
            "the dask engine needs dask.distributed: pip install 'bioloidctl[dask]' (or 'dask[distributed]')"
        ) from None
    cluster = None
    try:
        if scheduler:
            client = Client(scheduler, timeout="10s")
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=False, dashboard_address=None)
            client = Client(cluster)
    except (OSError, TimeoutError) as exc:
        raise BioloidError(f"cannot reach the Dask scheduler: {exc}", where=scheduler or "local cluster") from None

    def mapper(fn: Callable[[int, int], dict[str, Any]], plan: list[tuple[int, int]]) -> Iterator[dict[str, Any]]:
        try:
            futures = client.map(lambda ab: fn(*ab), plan, pure=False)
            for fut in futures:
                yield fut.result()
                fut.release()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()

    return mapper
