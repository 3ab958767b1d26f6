"""Sweeps that survive faults: every finished trial is stored as it completes, a killed sweep resumes
where it stopped with the same results, and a Dask worker killed mid-sweep loses no seed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import pytest

from servo.experiments.trial_config import TrialConfig
from servo.experiments.trial_store import TrialStore, config_hash
from servo.experiments.trials import run_trials

FAST = TrialConfig(vision="truth", feature_sets=("2", "3"), settle_s=0.1)

#: Fields that measure time, not the trial's outcome.
TIMINGS = {"render_s", "track_s", "servo_s", "step_time_us_median"}


def _outcome(results) -> list[dict]:
    rows = [r.to_dict() if hasattr(r, "to_dict") else dict(r) for r in results]
    return [json.dumps({k: v for k, v in row.items() if k not in TIMINGS}, sort_keys=True, default=str)
            for row in rows]


def _counting_run_trial(monkeypatch):
    import servo.experiments.trials as trials

    ran = []
    real = trials.run_trial
    monkeypatch.setattr(trials, "run_trial", lambda seed, cfg: ran.append((seed, cfg.feature_sets))
                        or real(seed, cfg))
    return ran


def test_a_stored_seed_is_not_run_again_and_gives_the_same_results(tmp_path, monkeypatch):
    path = tmp_path / "results.jsonl"
    first = run_trials([0, 1], FAST, store=TrialStore(path, FAST))
    assert len(path.read_text().splitlines()) == 4
    ran = _counting_run_trial(monkeypatch)
    store = TrialStore(path, FAST)
    again = run_trials([0, 1, 2], FAST, store=store)
    assert ran == [(2, ("2", "3"))]
    assert _outcome(again[:4]) == _outcome(first)
    # Another feature set runs only what is missing; another configuration takes nothing.
    ran.clear()
    four = replace(FAST, feature_sets=("3", "4"))
    run_trials([0], four, store=TrialStore(path, four))
    assert ran == [(0, ("4",))]
    other = replace(FAST, noise_px=0.5)
    assert config_hash(other) != config_hash(FAST)
    assert TrialStore(path, other).missing(0, ("2", "3")) == ("2", "3")


def test_a_line_cut_short_is_dropped_and_runs_again(tmp_path):
    path = tmp_path / "results.jsonl"
    run_trials([0], FAST, store=TrialStore(path, FAST))
    text = path.read_text()
    path.write_text(text + text.splitlines()[0][:57] + "\nnot json\n" + '{"format": "x"}\n' + text[:40])
    store = TrialStore(path, FAST)
    assert store.missing(0, ("2", "3")) == ()
    assert path.read_text().endswith("\n")  # the torn tail is cut: the next line starts on its own
    store.add(run_trials([1], FAST))
    assert TrialStore(path, FAST).missing(1, ("2", "3")) == ()


def test_a_folder_or_a_missing_folder_is_refused(tmp_path):
    from servo.errors import TrialStoreError

    with pytest.raises(TrialStoreError, match="is a folder"):
        TrialStore(tmp_path, FAST)
    with pytest.raises(TrialStoreError, match="does not exist"):
        TrialStore(tmp_path / "nope" / "r.jsonl", FAST)


def _trials_cmd(results, json_path):
    return [sys.executable, "-m", "servo.cli", "trials", "--n", "8", "--vision", "truth",
            "--features", "2,3", "--results", str(results), "--json", str(json_path)]


def _wait_for_lines(path, count, proc, timeout_s=60.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and len(path.read_bytes().splitlines()) >= count:
            return True
        time.sleep(0.02)
    return False


def test_a_sweep_killed_mid_way_resumes_with_identical_results(tmp_path):
    whole = tmp_path / "whole.json"
    assert subprocess.run(_trials_cmd(tmp_path / "whole.jsonl", whole), capture_output=True,
                          timeout=120).returncode == 0
    results = tmp_path / "killed.jsonl"
    proc = subprocess.Popen(_trials_cmd(results, tmp_path / "unused.json"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        assert _wait_for_lines(results, 3, proc), "the sweep ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert not (tmp_path / "unused.json").exists()
    stored = len(results.read_bytes().splitlines())
    assert 3 <= stored < 16
    resumed = tmp_path / "resumed.json"
    run = subprocess.run(_trials_cmd(results, resumed), capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert f"already in {results}" in run.stderr
    assert len(results.read_text().splitlines()) == 16  # nothing stored twice
    a, b = json.loads(whole.read_text()), json.loads(resumed.read_text())
    assert _outcome(a["trials"]) == _outcome(b["trials"])
    assert a["summary"]["3"]["success_rate"] == b["summary"]["3"]["success_rate"]


def test_a_dask_worker_killed_mid_sweep_loses_no_seed(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    cfg = replace(FAST, feature_sets=("3",))
    seeds = list(range(8))
    serial = run_trials(seeds, cfg)
    killed = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        client.wait_for_workers(2, timeout=60)
        pids = client.run(os.getpid)

        def kill_one(done, total):
            if done == 1 and not killed:
                address, pid = sorted(pids.items())[0]
                killed.append(address)
                os.kill(pid, signal.SIGKILL)

        store = TrialStore(tmp_path / "r.jsonl", cfg)
        remote = run_trials(seeds, cfg, executor=client.get_executor(), progress=kill_one, store=store)
    assert killed
    assert [r.seed for r in remote] == seeds and not any(r.failed for r in remote)
    assert _outcome(remote) == _outcome(serial)
    assert all(not store.missing(seed, ("3",)) for seed in seeds)
