"""Thread priorities of the live loop (servo.live.priority): they act on the calling thread only."""

import os
import sys
import threading

import pytest

from servo.live.priority import lower_priority, make_realtime

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux thread priorities")


def _in_thread(fn):
    out = {}

    def run():
        tid = threading.get_native_id()
        before = (os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, tid))
        out["granted"] = fn()
        out["before"], out["after"] = before, (os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, tid))

    t = threading.Thread(target=run)
    t.start()
    t.join()
    return out


def test_the_capture_thread_yields_and_the_main_thread_is_untouched():
    main = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    out = _in_thread(lambda: lower_priority(5))
    assert out["granted"]
    assert out["after"][1] == min(19, out["before"][1] + 5)
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == main


def test_the_control_thread_gets_fifo_when_allowed_and_stays_as_it_was_otherwise():
    out = _in_thread(make_realtime)
    if out["granted"]:
        assert out["after"][0] == os.SCHED_FIFO
    else:
        assert out["after"][0] == out["before"][0]
    assert os.sched_getscheduler(0) != os.SCHED_FIFO  # the calling (main) thread is untouched
