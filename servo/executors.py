"""Where grasp-trial sweeps run: this process, a local process pool, or a Dask cluster.

All three are ``concurrent.futures`` executors to :func:`servo.trials.run_trials` (Dask through
``Client.get_executor()``), so a sweep moves to a cluster without code changes.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor

from .errors import UsageError


@contextlib.contextmanager
def trial_executor(workers: int = 1, scheduler: str | None = None) -> Iterator[Executor | None]:
    """Yield the executor for ``workers`` local processes (``None`` for 1: run in this process) or,
    with ``scheduler`` (``tcp://host:port``), a Dask distributed client's executor.

    Raises
    ------
    UsageError
        A non-positive worker count, Dask not installed, or a scheduler that cannot be reached.
    """
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise UsageError("--scheduler needs Dask: pip install 'handservo[cluster]' "
                             "(dask[distributed])") from None
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); check the address "
                             "and that the scheduler is running") from None
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    if workers == 1:
        yield None
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        yield pool
