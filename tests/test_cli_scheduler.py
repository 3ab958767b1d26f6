"""``trials --scheduler``: a server that is not a Dask scheduler, or one without workers, is refused."""

from __future__ import annotations

import http.server
import threading
import time

import pytest

from servo.cli import main
from servo.experiments import executors
from servo.experiments.progress import plain_progress

pytest.importorskip("dask.distributed")


def _one_error_line(capsys, *words) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if line.startswith("handservo trials: error:")]
    assert len(errors) == 1 and "Traceback" not in "\n".join(err), err
    for word in words:
        assert word in errors[0], errors[0]
    return errors[0]


def test_a_web_server_is_refused_within_the_timeout(monkeypatch, capsys):
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    monkeypatch.setattr(executors, "SCHEDULER_TIMEOUT_S", 2.0)
    try:
        start = time.monotonic()
        code = main(["trials", "--n", "1", "--vision", "truth",
                     "--scheduler", f"tcp://127.0.0.1:{server.server_address[1]}"])
        elapsed = time.monotonic() - start
    finally:
        server.shutdown()
        server.server_close()
    assert code == 2 and elapsed < 8
    _one_error_line(capsys, "no answer as a Dask scheduler within 2 s")


def test_a_scheduler_without_workers_times_out_with_a_message(capsys):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=True, dashboard_address=None) as cluster:
        start = time.monotonic()
        code = main(["trials", "--n", "1", "--vision", "truth", "--scheduler", cluster.scheduler_address,
                     "--worker-timeout", "1.5"])
        elapsed = time.monotonic() - start
    assert code == 2 and elapsed < 15
    err = capsys.readouterr().err
    assert "waiting up to 1.5 s for a worker" in err
    assert "no worker joined within 1.5 s" in err and "Traceback" not in err


def test_progress_is_plain_lines_when_stderr_is_not_a_terminal(capsys):
    update = plain_progress(3, "trials", interval_s=0.0)
    for done in range(1, 4):
        update(done, 3)
    assert capsys.readouterr().err.splitlines()[-1].startswith("trials: 3 of 3 done")
    quiet = plain_progress(3, "trials", interval_s=3600)
    quiet(1, 3)
    quiet(3, 3)
    assert [line.split(" (")[0] for line in capsys.readouterr().err.splitlines()] == ["trials: 3 of 3 done"]
