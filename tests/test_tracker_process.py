"""The live loop's tracker in a worker process: the same records as in process, a failure named in
one line, a dead worker detected, and no shared memory left behind."""

from __future__ import annotations

import pickle
from multiprocessing.shared_memory import SharedMemory

import numpy as np
import pytest

from handposture.model import load_hand_model
from handposture.render import default_camera, render_sequence
from handposture.sequences import make_sequence
from handposture.tracker import HandTracker
from servo.live.tracker_process import TrackerProcess, TrackerProcessError


@pytest.fixture(scope="module")
def frames():
    model = load_hand_model()
    camera = default_camera()
    sequence = make_sequence("pinch", model, camera, 12, seed=3)
    return model, camera, [image for image, _ in render_sequence(sequence, model, camera, seed=3)]


def _records(tracker, images):
    out = []
    for i, im in enumerate(images):
        out.append(tracker.track(im, i, i / 30.0, defer=True))
        tracker.settle()
    return out


@pytest.mark.parametrize("spin", [False, True])
def test_worker_tracks_exactly_as_in_process(frames, spin):
    model, camera, images = frames
    expected = _records(HandTracker(model, camera), images)
    with TrackerProcess(HandTracker(model, camera), spin=spin) as worker:
        got = _records(worker, images)
    assert not worker._process.is_alive()
    assert sum(r.ok for r in expected) >= 10
    for a, b in zip(expected, got, strict=True):
        assert a.ok == b.ok
        assert pickle.dumps(a) == pickle.dumps(b)


def test_a_failing_frame_is_one_error_and_the_worker_goes_on(frames):
    model, camera, images = frames
    with TrackerProcess(HandTracker(model, camera)) as worker:
        with pytest.raises(TrackerProcessError, match=r"tracker failed on a frame: .*320x240.*calibration"):
            worker.track(np.zeros((240, 320, 3), np.uint8), 0, 0.0)
        assert worker.track(images[0], 0, 0.0).ok


def test_a_dead_worker_is_detected_and_its_memory_freed(frames):
    model, camera, images = frames
    worker = TrackerProcess(HandTracker(model, camera))
    worker.track(images[0], 0, 0.0)
    names = [shm.name for shm, _ in worker._slots]
    worker._process.kill()
    worker._process.join(5)
    with pytest.raises(TrackerProcessError, match="tracker process ended"):
        worker.track(images[1], 1, 1 / 30.0)
    assert not worker._process.is_alive()
    for name in names:
        with pytest.raises(FileNotFoundError):
            SharedMemory(name=name)
