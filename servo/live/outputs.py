"""Writing a live run's outputs atomically: posture track, servo log, summary (and plots).

Everything goes into a hidden temporary folder beside ``--out`` (:func:`handposture.atomic.make_temp_folder`)
renamed onto it only once every file is complete, so an interruption while writing leaves nothing
half-written. ``--out`` is checked before the run (:func:`check_out_folder`): an existing folder is
replaced only if it is empty or holds a previous live run's outputs.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from handposture.atomic import make_temp_folder, replace_folder, signals_deferred
from handposture.model import HandModel
from handposture.track import TrackWriter

from ..errors import OutputPathError
from ..experiments.report import json_safe
from ..outputs import check_output_folder
from .loop import LiveResult

TRACK_NAME = "track.jsonl"
LOG_NAME = "log.npz"
SUMMARY_NAME = "summary.json"


def check_out_folder(out: str | os.PathLike) -> Path:
    """Check that ``out`` can be written, before the run starts.

    Raises
    ------
    OutputPathError
        The parent folder is missing, ``out`` is a file, or a non-empty folder that is not a
        previous live output (no ``summary.json``).
    """
    out = check_output_folder(out, "--out")
    if out.is_dir() and any(out.iterdir()) and not (out / SUMMARY_NAME).is_file():
        raise OutputPathError(f"--out {out}: the folder is not empty and holds no earlier live run; "
                              "choose another folder")
    return out


def write_outputs(result: LiveResult, out: str | os.PathLike, model: HandModel, summary: dict,
                  robot: str, point_set: str) -> Path:
    """Write ``track.jsonl``, ``log.npz`` (when the arm moved) and ``summary.json`` to ``out``."""
    from ..control.log_file import ServoPlayback, save_playback

    out = check_out_folder(out)
    tmp = None
    try:
        with signals_deferred():  # created inside the try, signals held back (see handposture.atomic)
            tmp = make_temp_folder(out)
        with TrackWriter(tmp / TRACK_NAME, model) as writer:
            for frame in result.frames:
                writer.write(frame)
        if result.log is not None:
            save_playback(ServoPlayback.from_log(result.log, robot, point_set), tmp / LOG_NAME)
        with open(tmp / SUMMARY_NAME, "w", encoding="utf-8") as handle:
            json.dump(json_safe(summary), handle, indent=1, allow_nan=False)
        replace_folder(tmp, out)
    except BaseException:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


