"""Where grasp-trial sweeps run: this process, a local process pool, or a Dask cluster.

All three are ``concurrent.futures`` executors to :func:`servo.trials.run_trials` (Dask through
``Client.get_executor()``), so a sweep moves to a cluster without code changes.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor

from .errors import UsageError

#: Address schemes of a Dask scheduler (``distributed.comm``'s network transports).
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def check_scheduler_address(address: str) -> None:
    """Refuse a scheduler address that is not ``SCHEME://HOST:PORT`` with a Dask network scheme.

    Raises
    ------
    UsageError
        Saying what is wrong with the address and what one looks like.
    """
    hint = "pass the scheduler's address, e.g. --scheduler tcp://127.0.0.1:8786"
    scheme, sep, rest = address.partition("://")
    if not sep:
        raise UsageError(f"--scheduler {address}: not an address (no scheme://); {hint}")
    if scheme not in SCHEDULER_SCHEMES:
        raise UsageError(f"--scheduler {address}: '{scheme}' is not a Dask scheduler scheme (one of "
                         f"{', '.join(SCHEDULER_SCHEMES)}); {hint}")
    host, colon, port = rest.rstrip("/").rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageError(f"--scheduler {address}: needs a host and a port number 1..65535; {hint}")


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
        check_scheduler_address(scheduler)
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError, ValueError) as exc:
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
