"""
Independent tasks (recordings to read or analyse, joints to calibrate) run in parallel.

:class:`Runner` maps a function over its arguments in this process (one task, or
``jobs=1``), in a pool of local processes (the default: one per core), or on a Dask cluster
(``dask.distributed``) given its scheduler's address, for a fleet's nightly recordings.
The tasks are plain functions of picklable arguments that neither share state nor read a
clock, so every way gives the same results, in the order of the arguments. Workers on a
cluster must see the recordings' paths (a shared file system).

Progress goes to standard error through ``tqdm``, and only when it is a terminal.
"""
from __future__ import annotations

import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed

from ..core.validation import ParameterError

__all__ = ["Runner"]


class Runner:
    """
    Map functions over tasks: here, in local processes or on a Dask cluster.

    Parameters
    ----------
    jobs : int, optional
        Local processes (default: the machine's cores); 1 runs every task in this process.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); the tasks run on its workers.
    progress : bool, optional
        Show progress; ``None`` (default) when standard error is a terminal.

    """

    def __init__(self, jobs: int | None = None, scheduler: str | None = None,
                 progress: bool | None = None):
        if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int)
                                 or jobs < 1):
            raise ParameterError(f"--jobs must be an integer >= 1, got {jobs!r}")
        self.jobs = jobs or os.cpu_count() or 1
        self.scheduler = scheduler
        self.progress = progress
        self._client = None
        if scheduler:
            try:
                from distributed import Client
            except ImportError:
                raise ParameterError(
                    "--scheduler needs dask.distributed, which is not installed: pip install "
                    "distributed (or apt install python3-distributed)") from None
            try:
                self._client = Client(scheduler, timeout="10s", set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ParameterError(f"--scheduler {scheduler}: cannot reach the Dask "
                                     f"scheduler: {exc}") from None

    @property
    def remote(self) -> bool:
        """Return whether the tasks run on a Dask cluster (whose workers may not see this disk)."""
        return self._client is not None

    def close(self) -> None:
        """Let go of the Dask client, if any (the cluster keeps running)."""
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> "Runner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def map(self, fn, *iterables, label: str = "") -> list:
        """
        Return ``[fn(*args) for args in zip(*iterables)]``, computed in parallel.

        A task's exception is raised here: the first one in the order of the tasks.
        """
        tasks = list(zip(*iterables))
        bar = self._bar(len(tasks), label)
        try:
            if self._client is not None:
                return self._on_cluster(fn, tasks, bar)
            if self.jobs == 1 or len(tasks) <= 1:
                out = []
                for args in tasks:
                    out.append(fn(*args))
                    bar.update()
                return out
            with ProcessPoolExecutor(max_workers=min(self.jobs, len(tasks))) as pool:
                futures = [pool.submit(fn, *args) for args in tasks]
                for _ in as_completed(futures):
                    bar.update()
                return [f.result() for f in futures]
        finally:
            bar.close()

    def _on_cluster(self, fn, tasks, bar) -> list:
        futures = [self._client.submit(fn, *args, pure=False) for args in tasks]
        out = []
        for f in futures:  # in order: the bar moves as the first unfinished one finishes
            out.append(f.result())
            bar.update()
        return out

    def _bar(self, total: int, label: str):
        from tqdm import tqdm
        return tqdm(total=total, desc=label, unit="task", file=sys.stderr,
                    disable=None if self.progress is None else not self.progress, leave=False)
