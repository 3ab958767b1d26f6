"""The live loop's tracker in a process of its own, so that it never waits for the control thread.

Python runs one thread at a time (the interpreter lock). In one process the tracker's OpenCV calls,
a couple of hundred a frame, each give the interpreter away and must take it back; while the 100 Hz
control thread holds it, every return waits. Measured on the live bench's seed 0: a competing
millisecond of Python every 10 ms made the tracker 45 % slower (6.3 -> 9.2 ms a frame), and in the
live loop it took 11 ms a frame against 6.7 ms alone. In its own process it runs at its own speed on
its own core, and the main process keeps the capture and control threads.

:class:`TrackerProcess` has the tracker's interface (``track(image, frame, time_s, defer=True)`` and
``settle()``) and forwards each frame to a worker process:

* the frame goes through one of two shared-memory slots, used in turn, and a pipe carries
  ``(slot, frame, time_s)`` to the worker and the :class:`~handposture.track.TrackFrame` back;
* the worker tracks with ``defer=True``, sends the record, and only then does the deferred colour
  update (``settle``) on the same slot, before it reads the next command. The parent writes slot
  ``k`` only after the record of the frame in slot ``1 - k`` came back, which the worker sends after
  settling slot ``k``: a slot is never written while the worker reads it;
* the parent owns the slots and unlinks them; the worker only attaches (a spawned process shares the
  parent's resource tracker, which counts a name once);
* the worker ignores SIGINT (Ctrl-C reaches the whole process group; the parent ends the run and
  stops the worker) and ends when its pipe closes, so it never outlives the parent's run.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from multiprocessing.shared_memory import SharedMemory

import numpy as np

from ..errors import ServoError

#: How long the worker may take to start (a fresh interpreter imports NumPy, OpenCV and the
#: tracker), seconds.
START_TIMEOUT_S = 120.0

#: How long one frame may take before the worker is declared stuck, seconds.
FRAME_TIMEOUT_S = 30.0

#: OpenCV worker threads of the tracker, in its process or in the live loop's: one, so that the
#: tracker's image operations leave a core to the control and capture threads (on two cores,
#: OpenCV's pool took both and the control thread waited for the scheduler: several milliseconds of
#: jitter).
TRACKER_CV_THREADS = 1


class TrackerProcessError(ServoError):
    """The tracker's worker process failed to start, failed on a frame, or stopped answering."""


def _attach(names: list[str], shape: tuple, dtype: str) -> list:
    """The parent's frame slots as ``(shared memory, image view)`` pairs."""
    out = []
    for name in names:
        shm = SharedMemory(name=name)
        out.append((shm, np.ndarray(shape, dtype, buffer=shm.buf)))
    return out


def _detach(slots: list) -> None:
    """Close the worker's views of the parent's frame slots (the parent unlinks them)."""
    for shm, _ in slots:
        shm.close()


def _serve(conn, tracker, spin: bool = False) -> None:
    """The worker: track each frame of a slot, answer, then settle; until ``stop`` or a closed pipe.
    With ``spin`` it polls the pipe between frames instead of sleeping on it."""
    import cv2

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    cv2.setNumThreads(TRACKER_CV_THREADS)
    slots: list = []
    conn.send(("ready", None))
    try:
        while True:
            try:
                while spin and not conn.poll(0):
                    # Polling, but giving way to any other thread ready on this core (the parent's
                    # threads: one may hold the interpreter lock the control thread waits for).
                    os.sched_yield()
                message = conn.recv()
            except EOFError:
                return
            if message[0] == "stop":
                return
            if message[0] == "slots":
                _detach(slots)
                slots = _attach(*message[1:])
                continue
            _, slot, frame, time_s = message
            try:
                record = tracker.track(slots[slot][1], frame, time_s, defer=True)
            except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
                conn.send(("error", f"{type(exc).__name__}: {exc}"))
                continue
            conn.send(("ok", record))
            tracker.settle()
    finally:
        _detach(slots)


def _start_without_sigint(process) -> None:
    """Start ``process`` with SIGINT ignored from its birth (a spawned interpreter keeps an ignored
    SIGINT ignored; Ctrl-C while it imports would otherwise kill it with a traceback)."""
    if threading.current_thread() is not threading.main_thread():
        process.start()
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        process.start()
    finally:
        signal.signal(signal.SIGINT, old)


class TrackerProcess:
    """A tracker run in a worker process (see the module docstring); a context manager.

    Parameters
    ----------
    tracker:
        A picklable tracker (:class:`handposture.tracker.HandTracker`); the worker gets a copy, so the
        parent's object is left as it was.
    spin:
        The worker polls for the next frame instead of sleeping until it comes: it keeps a core busy,
        and in exchange a frame meets a process already running, its caches warm. Measured on the
        live bench (two rounds, six demonstrations each, interleaved with sleeping): tracker 6.1-8.0
        against 6.9-9.5 ms a frame, latency p50 lower on every seed by 0.7-2.0 ms, p99 9.6-15.2
        against 9.7-24.8 ms.
    """

    def __init__(self, tracker, spin: bool = False):
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=_serve, args=(child, tracker, spin), daemon=True,
                                    name="handservo-tracker")
        self._slots: list = []
        self._next = 0
        _start_without_sigint(self._process)
        child.close()
        self._reply(START_TIMEOUT_S, "start")

    def _send(self, message: tuple, doing: str) -> None:
        try:
            self._conn.send(message)
        except (BrokenPipeError, OSError):
            self._ended(doing)

    def _ended(self, doing: str):
        self._process.join(1.0)
        code = self._process.exitcode
        self.close()
        raise TrackerProcessError(f"the tracker process ended (exit code {code}) while asked to {doing}")

    def _reply(self, timeout_s: float, doing: str):
        if not self._conn.poll(timeout_s):
            self.close()
            raise TrackerProcessError(f"the tracker process did not {doing} within {timeout_s:g} s; "
                                      f"it was stopped")
        try:
            kind, value = self._conn.recv()
        except EOFError:
            self._ended(doing)
        if kind == "error":
            raise TrackerProcessError(f"the tracker failed on a frame: {value}")
        return value

    def _ensure_slots(self, image: np.ndarray) -> None:
        if self._slots and self._slots[0][1].shape == image.shape and self._slots[0][1].dtype == image.dtype:
            return
        self._free_slots()
        self._slots = []
        for _ in range(2):
            shm = SharedMemory(create=True, size=max(1, image.nbytes))
            self._slots.append((shm, np.ndarray(image.shape, image.dtype, buffer=shm.buf)))
        self._send(("slots", [s.name for s, _ in self._slots], image.shape, image.dtype.str), "take frames")

    def track(self, image_bgr: np.ndarray, frame: int, time_s: float, defer: bool = True):
        """The worker's ``track`` of this frame (its colour update is always deferred to the worker's
        own ``settle``, after the answer)."""
        image = np.asarray(image_bgr)
        self._ensure_slots(image)
        slot = self._next
        self._next = 1 - slot
        np.copyto(self._slots[slot][1], image)
        self._send(("track", slot, int(frame), float(time_s)), f"track frame {frame}")
        return self._reply(FRAME_TIMEOUT_S, f"track frame {frame}")

    def settle(self) -> None:
        """Nothing: the worker settles each frame itself, after answering."""

    def _free_slots(self) -> None:
        for shm, _ in self._slots:
            shm.close()
            shm.unlink()
        self._slots = []

    def close(self) -> None:
        """Stop the worker (politely, then for good) and free the frame slots."""
        if self._process.is_alive():
            try:
                self._conn.send(("stop",))
            except (BrokenPipeError, OSError):
                pass
            self._process.join(2.0)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(2.0)
        self._conn.close()
        self._free_slots()

    def __enter__(self) -> TrackerProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
