"""Thread priorities of the live loop: the control thread first, the capture thread last.

On two cores the tracker, the capture thread's decoding (and the decoder's own threads) and the
control thread compete for the processors; a control step that waits for the scheduler past its next
deadline is a missed deadline. As robot control loops do (ros2_control, for instance), the control
thread asks for the real-time policy ``SCHED_FIFO`` (Linux; it needs ``CAP_SYS_NICE`` or a suitable
``RLIMIT_RTPRIO``, otherwise the thread stays as it was and the run says so), and the capture thread
lowers its own niceness-based share (always allowed). Both act on the calling thread only (Linux
applies ``sched_setscheduler`` and ``setpriority`` to a thread id).
"""

from __future__ import annotations

import os
import threading

#: Real-time priority asked for the control thread (1..99; modest, below the kernel's own threads).
CONTROL_RT_PRIORITY = 20

#: Niceness added to the capture thread (0..19; higher yields more).
CAPTURE_NICENESS = 5


def make_realtime(priority: int = CONTROL_RT_PRIORITY) -> bool:
    """Give the calling thread ``SCHED_FIFO`` at ``priority``; whether it was granted."""
    setter = getattr(os, "sched_setscheduler", None)
    policy = getattr(os, "SCHED_FIFO", None)
    if setter is None or policy is None:
        return False
    try:
        setter(0, policy, os.sched_param(int(priority)))
    except (OSError, ValueError):
        return False
    return True


def lower_priority(niceness: int = CAPTURE_NICENESS) -> bool:
    """Raise the calling thread's niceness by ``niceness``; whether it was applied."""
    setter = getattr(os, "setpriority", None)
    if setter is None:  # not on this platform (Windows)
        return False
    tid = threading.get_native_id()
    try:
        setter(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + int(niceness)))
    except OSError:
        return False
    return True
