"""``handservo trials --n N --features 2,3 [--workers K | --scheduler ADDRESS] [--json FILE]``."""

from __future__ import annotations

import json
import sys
import time

from tqdm import tqdm

from handposture.atomic import atomic_open
from robots.arm import load_arm

from ..control.qp import make_backend
from ..errors import UsageError
from ..experiments.executors import WORKER_TIMEOUT_S, trial_executor
from ..experiments.report import json_safe, summarize
from ..experiments.trial_store import TrialStore
from ..experiments.trials import VISION_MODES, TrialConfig, run_trials
from ..outputs import check_output_file
from ..teleop.mapping import load_setup

#: Default results file of ``handservo trials`` (in the current folder).
DEFAULT_RESULTS = "handservo-trials.jsonl"


def add_trial_options(p) -> None:
    """Options shared by ``trials`` and ``compare``."""
    p.add_argument("--random-imperfections", action="store_true",
                   help="draw each trial's robot camera imperfections (noise up to 1 px, up to 10 %% "
                        "drops, up to 40 ms latency, depth error within 20 %%)")
    p.add_argument("--features", default="2,3,4", help="comma-separated gripper point sets (default 2,3,4)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster (tcp://host:port) instead of local processes")
    p.add_argument("--worker-timeout", type=float, default=WORKER_TIMEOUT_S, metavar="SECONDS",
                   help=f"with --scheduler: seconds to wait for a worker (default {WORKER_TIMEOUT_S:g})")
    p.add_argument("--robot", default="panda", help="arm (panda or ur5)")
    p.add_argument("--controller", default="qp", choices=("qp", "ibvs"))
    p.add_argument("--solver", default="osqp", help="QP back end (osqp, daqp, any qpsolvers name)")
    p.add_argument("--setup", default=None, metavar="FILE", help="master-slave setup TOML")
    p.add_argument("--vision", default="tracker", choices=VISION_MODES,
                   help="tracker: render and track every demonstration (default); truth: ablation")


def trial_config(args) -> TrialConfig:
    features = tuple(f.strip() for f in args.features.split(",") if f.strip())
    if not features:
        raise UsageError("--features needs at least one point set, e.g. --features 2,3")
    repeated = sorted({f for f in features if features.count(f) > 1})
    if repeated:
        raise UsageError(f"--features {args.features}: point set {', '.join(repeated)} is given more than "
                         "once (it would count each seed twice); name each set once, e.g. --features 2,3")
    if args.n < 1:
        raise UsageError(f"--n must be at least 1, got {args.n}")
    cfg = TrialConfig(robot=args.robot, feature_sets=features, controller=args.controller,
                      random_imperfections=args.random_imperfections,
                      solver=args.solver, setup_path=args.setup, vision=args.vision)
    # Fail fast, before any worker starts, on a bad robot, point set, solver or setup file.
    arm = load_arm(cfg.robot)
    for fs in features:
        arm.point_set(fs)
    load_setup(cfg.setup_path)
    make_backend(cfg.solver)
    return cfg


#: Seconds between plain progress lines when stderr is not a terminal.
PROGRESS_INTERVAL_S = 5.0


def notify(line: str) -> None:
    """Print a line for people on stderr (waiting, progress)."""
    print(line, file=sys.stderr, flush=True)


def plain_progress(total: int, what: str, interval_s: float = PROGRESS_INTERVAL_S):
    """A progress callback printing ``WHAT: DONE of TOTAL done`` at most every ``interval_s`` (and at
    the end): for logs and pipes, where a progress bar would be invisible or garbage."""
    start = time.monotonic()
    last = [start]

    def update(done: int, _total: int) -> None:
        now = time.monotonic()
        if done == _total or now - last[0] >= interval_s:
            last[0] = now
            notify(f"{what}: {done} of {_total} done ({now - start:.0f} s)")

    return update


def progress_bar(total: int, what: str):
    """A tqdm bar on a terminal, else :func:`plain_progress` lines."""
    if not sys.stderr.isatty():
        return plain_progress(total, what)
    bar = tqdm(total=total, desc=what, unit="trial", file=sys.stderr)

    def update(done: int, _total: int) -> None:
        bar.n = done
        bar.refresh()
        if done == _total:
            bar.close()

    return update


def register(sub) -> None:
    p = sub.add_parser("trials", help="run simulated grasp trials (render, track, servo) and summarise")
    p.add_argument("--n", type=int, default=20, help="number of trials (seeds 0..n-1)")
    add_trial_options(p)
    p.add_argument("--json", default=None, metavar="FILE", help="write every trial's result as JSON")
    p.add_argument("--results", default=DEFAULT_RESULTS, metavar="FILE",
                   help="results file every finished trial is added to as it completes, so an interrupted "
                        f"sweep resumes there (default {DEFAULT_RESULTS})")
    p.add_argument("--no-results", action="store_true",
                   help="neither read nor write a results file (run every trial)")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = trial_config(args)
    if args.json:
        check_output_file(args.json, "--json")
    store = None if args.no_results else TrialStore(args.results, cfg)
    if store is not None:
        resumed = sum(not store.missing(seed, cfg.feature_sets) for seed in range(args.n))
        if resumed:
            notify(f"trials: {resumed} of {args.n} seeds already in {args.results}, not run again")
    with trial_executor(args.workers, args.scheduler, args.worker_timeout, notify) as executor:
        results = run_trials(range(args.n), cfg, executor=executor, progress=progress_bar(args.n, "trials"),
                             store=store)
    summary = summarize(results)
    print(f"{'points':>6} {'trials':>6} {'success':>8} {'95% CI':>15} {'failed':>6} {'feat px':>8} "
          f"{'orient deg':>10} {'pos mm':>7}")
    for fs, s in summary.items():
        lo, hi = s["success_rate_ci95"]
        print(f"{fs:>6} {s['trials']:>6} {s['success_rate']:>8.1%} {f'[{lo:.0%}, {hi:.0%}]':>15} "
              f"{s['failed']:>6} {s['feature_error_px_rms']:>8.2f} {s['orientation_error_deg_rms']:>10.2f} "
              f"{s['position_error_mm_rms']:>7.1f}")
        for reason, count in s["unsuccessful_by_reason"].items():
            print(f"{'':>8}{count} x {reason}")
    if args.json:
        with atomic_open(args.json) as handle:
            json.dump(json_safe({"summary": summary, "trials": [r.to_dict() for r in results]}), handle,
                      indent=1, allow_nan=False)
        print(f"wrote {args.json}")
    return 0
