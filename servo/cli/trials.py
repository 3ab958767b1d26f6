"""``handservo trials --n N --features 2,3 [--workers K | --scheduler ADDRESS] [--json FILE]``."""

from __future__ import annotations

import json

from handposture.atomic import atomic_open

from ..experiments.executors import trial_executor
from ..experiments.progress import notify, progress_bar
from ..experiments.report import json_safe, summarize
from ..experiments.trial_options import add_trial_options, trial_config
from ..experiments.trial_store import TrialStore
from ..experiments.trials import run_trials
from ..outputs import check_output_file

#: Default results file of ``handservo trials`` (in the current folder).
DEFAULT_RESULTS = "handservo-trials.jsonl"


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
