"""Where grasp-trial sweeps run: this process, a local process pool, or a Dask cluster.

All three are ``concurrent.futures`` executors to :func:`servo.experiments.trials.run_trials` (Dask through
``Client.get_executor()``), so a sweep moves to a cluster without code changes.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor

from ..errors import ExecutorError

#: Address schemes of a Dask scheduler (``distributed.comm``'s network transports).
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")

#: Seconds a scheduler has to answer as one (connect and identify).
SCHEDULER_TIMEOUT_S = 10.0

#: Seconds a sweep waits for a scheduler's first worker (``--worker-timeout``).
WORKER_TIMEOUT_S = 60.0


def check_scheduler_address(address: str) -> None:
    """Refuse a scheduler address that is not ``SCHEME://HOST:PORT`` with a Dask network scheme.

    Raises
    ------
    ExecutorError
        Saying what is wrong with the address and what one looks like.
    """
    hint = "pass the scheduler's address, e.g. --scheduler tcp://127.0.0.1:8786"
    scheme, sep, rest = address.partition("://")
    if not sep:
        raise ExecutorError(f"--scheduler {address}: not an address (no scheme://); {hint}")
    if scheme not in SCHEDULER_SCHEMES:
        raise ExecutorError(f"--scheduler {address}: '{scheme}' is not a Dask scheduler scheme (one of "
                         f"{', '.join(SCHEDULER_SCHEMES)}); {hint}")
    host, colon, port = rest.rstrip("/").rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ExecutorError(f"--scheduler {address}: needs a host and a port number 1..65535; {hint}")


async def _identify(address: str, timeout_s: float) -> dict:
    """Connect (OSError after ``timeout_s``), then ask for the identity (TimeoutError after ``timeout_s``)."""
    from distributed.comm import connect

    comm = await connect(address, timeout=timeout_s)
    try:
        await comm.write({"op": "identity"})
        return await asyncio.wait_for(comm.read(), timeout_s)
    finally:
        comm.abort()


def probe_scheduler(address: str, timeout_s: float | None = None) -> dict:
    """Ask ``address`` who it is: connect within ``timeout_s``, then get an answer within ``timeout_s``
    (default :data:`SCHEDULER_TIMEOUT_S`).

    ``dask.distributed.Client(address, timeout=...)`` bounds the connection only: a server that
    accepts it but never speaks Dask's protocol (a web server, say) makes it wait for ever.

    Returns
    -------
    dict
        The scheduler's identity (``type``, ``workers``, ...).

    Raises
    ------
    ExecutorError
        Nothing answers, or what answers is not a Dask scheduler.
    """
    hint = "check the address and that a Dask scheduler (dask scheduler) is running there"
    timeout_s = SCHEDULER_TIMEOUT_S if timeout_s is None else timeout_s
    try:
        identity = asyncio.run(asyncio.wait_for(_identify(address, timeout_s), 2 * timeout_s + 1))
    except TimeoutError:
        raise ExecutorError(f"--scheduler {address}: a server accepts the connection but gives no answer as "
                         f"a Dask scheduler within {timeout_s:g} s (another kind of server?); "
                         f"{hint}") from None
    except (OSError, ValueError, TypeError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ExecutorError(f"--scheduler {address}: cannot reach the Dask scheduler ({reason}); "
                         f"{hint}") from None
    except Exception as exc:  # noqa: BLE001 - whatever a foreign server's bytes make the decoder raise
        raise ExecutorError(f"--scheduler {address}: the server there does not speak Dask's protocol "
                         f"({type(exc).__name__}); {hint}") from None
    if not isinstance(identity, dict) or identity.get("type") != "Scheduler":
        raise ExecutorError(f"--scheduler {address}: what answers is not a Dask scheduler; {hint}")
    return identity


def _dask_client(scheduler: str, worker_timeout_s: float, notify: Callable[[str], None] | None):
    """A client of ``scheduler`` with at least one worker (see :func:`trial_executor`)."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise ExecutorError("--scheduler needs Dask: pip install 'handservo[cluster]' "
                         "(dask[distributed])") from None
    check_scheduler_address(scheduler)
    identity = probe_scheduler(scheduler)
    try:
        client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ExecutorError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); check the address "
                         "and that the scheduler is running") from None
    if not identity.get("workers") and notify:
        notify(f"waiting up to {worker_timeout_s:g} s for a worker of the Dask scheduler at {scheduler}")
    try:
        client.wait_for_workers(1, timeout=worker_timeout_s)
    except (TimeoutError, OSError) as exc:  # WorkerStartTimeoutError is a TimeoutError
        client.close()
        raise ExecutorError(f"--scheduler {scheduler}: no worker joined within {worker_timeout_s:g} s "
                         f"({type(exc).__name__}); start workers (dask worker {scheduler}) or raise "
                         "--worker-timeout") from None
    except BaseException:
        client.close()
        raise
    return client


@contextlib.contextmanager
def trial_executor(workers: int = 1, scheduler: str | None = None,
                   worker_timeout_s: float = WORKER_TIMEOUT_S,
                   notify: Callable[[str], None] | None = None) -> Iterator[Executor | None]:
    """Yield the executor for ``workers`` local processes (``None`` for 1: run in this process) or,
    with ``scheduler`` (``tcp://host:port``), a Dask distributed client's executor.

    Parameters
    ----------
    workers:
        Local worker processes (ignored with ``scheduler``).
    scheduler:
        A Dask scheduler's address; it must answer as one within :data:`SCHEDULER_TIMEOUT_S` and have
        a worker within ``worker_timeout_s``.
    notify:
        Called with a line for people while waiting (for workers).

    Raises
    ------
    ExecutorError
        A non-positive worker count, Dask not installed, a scheduler that cannot be reached or does
        not answer as one, or no worker in time.
    """
    if scheduler:
        client = _dask_client(scheduler, worker_timeout_s, notify)
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    if workers < 1:
        raise ExecutorError(f"--workers must be at least 1, got {workers}")
    if workers == 1:
        yield None
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        yield pool
