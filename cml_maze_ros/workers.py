"""Where a sweep's work runs: in this process, on local worker processes, or on a cluster.

``Workers(jobs=N)`` spreads ``map(fn, items)`` over N local processes (1: this process);
``Workers(cluster=ADDRESS)`` runs each item as a task on an existing Dask distributed
cluster: ADDRESS is its scheduler (``tcp://HOST:PORT``) or a scheduler file. Results come
back in the order of the items whatever the number of workers or where each ran, so a
sweep writes the same rows; a worker that dies mid-sweep loses nothing (the scheduler runs
its tasks again on the others). The workers import the project as the caller does (the
same checkout or install on every worker machine, on their PYTHONPATH).

``cml-maze minigrid --all``, ``cml-maze bench`` and ``cml-maze reproduce`` take
``--cluster ADDRESS``; e.g. on one machine::

    dask scheduler --scheduler-file /tmp/sched.json &
    dask worker --scheduler-file /tmp/sched.json --nworkers 4 --nthreads 1 &
    cml-maze minigrid --all --seeds 0-999 --cluster /tmp/sched.json
"""
from __future__ import annotations

import os

CONNECT_TIMEOUT = 10.0


class ClusterError(RuntimeError):
    """The cluster cannot be reached or used; the message says which and why."""


def _client(address: str, timeout: float):
    try:
        from distributed import Client
    except ImportError as err:                      # pragma: no cover - pinned in requirements
        raise ClusterError(f'--cluster needs dask distributed: {err}') from None
    where = {'scheduler_file': address} if os.path.isfile(address) else {'address': address}
    try:
        return Client(**where, timeout=timeout)
    except (OSError, ValueError, TimeoutError) as err:
        raise ClusterError(f'cannot reach the Dask scheduler at {address!r}: '
                           f'{str(err).splitlines()[0] if str(err) else type(err).__name__}') \
            from None


class Workers:
    """``map`` / ``as_completed`` over local processes or a Dask cluster (module docstring)."""

    def __init__(self, jobs: int = 1, cluster: str | None = None,
                 timeout: float = CONNECT_TIMEOUT):
        if int(jobs) < 1:
            raise ValueError(f'jobs must be >= 1, got {jobs!r}')
        self.jobs, self.address = int(jobs), (str(cluster).strip() or None) if cluster else None
        self.client = _client(self.address, timeout) if self.address else None

    def __enter__(self):
        return self

    def __exit__(self, *_exc):
        self.close()

    def close(self):
        if self.client is not None:
            self.client.close()
            self.client = None

    def describe(self) -> str:
        if self.client is not None:
            n = len(self.client.scheduler_info().get('workers', {}))
            return f'Dask cluster at {self.address} ({n} workers)'
        return 'this process' if self.jobs == 1 else f'{self.jobs} local processes'

    def map(self, fn, items) -> list:
        """``[fn(x) for x in items]``, in the order of ``items``."""
        items = list(items)
        if self.client is not None:
            return self.client.gather(self.client.map(fn, items, pure=False))
        if self.jobs == 1 or len(items) <= 1:
            return [fn(x) for x in items]
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(min(self.jobs, len(items))) as pool:
            return list(pool.map(fn, items))

    def as_completed(self, fn, items):
        """``fn(x)`` for every item, each result as soon as it is there (any order)."""
        items = list(items)
        if self.client is not None:
            from distributed import as_completed
            futures = self.client.map(fn, items, pure=False)
            for _future, result in as_completed(futures, with_results=True):
                yield result
        elif self.jobs == 1:
            yield from map(fn, items)
        else:
            import multiprocessing as mp
            with mp.get_context('fork').Pool(self.jobs, maxtasksperchild=8) as pool:
                yield from pool.imap_unordered(fn, items)
