"""Progress callbacks for :func:`servo.experiments.trials.run_trials` (``progress(done, total)``).

They write for people to a text stream, standard error by default; the command line passes them in,
library code never calls them by itself.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from tqdm import tqdm


def notify(line: str, stream: TextIO | None = None) -> None:
    """Write a line for people to ``stream`` (default: standard error), flushed (waiting, progress)."""
    print(line, file=sys.stderr if stream is None else stream, flush=True)


#: Seconds between plain progress lines when stderr is not a terminal.
PROGRESS_INTERVAL_S = 5.0


def plain_progress(total: int, what: str, interval_s: float = PROGRESS_INTERVAL_S,
                   stream: TextIO | None = None):
    """A progress callback printing ``WHAT: DONE of TOTAL done`` at most every ``interval_s`` (and at
    the end) to ``stream``: for logs and pipes, where a progress bar would be invisible or garbage."""
    start = time.monotonic()
    last = [start]

    def update(done: int, _total: int) -> None:
        now = time.monotonic()
        if done == _total or now - last[0] >= interval_s:
            last[0] = now
            notify(f"{what}: {done} of {_total} done ({now - start:.0f} s)", stream)

    return update


def progress_bar(total: int, what: str, stream: TextIO | None = None):
    """A tqdm bar when ``stream`` (default: standard error) is a terminal, else :func:`plain_progress`
    lines."""
    stream = sys.stderr if stream is None else stream
    if not stream.isatty():
        return plain_progress(total, what, stream=stream)
    bar = tqdm(total=total, desc=what, unit="trial", file=stream)

    def update(done: int, _total: int) -> None:
        bar.n = done
        bar.refresh()
        if done == _total:
            bar.close()

    return update
