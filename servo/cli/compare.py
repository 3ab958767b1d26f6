"""``handservo compare [--n N] --out DIR``: the comparison report of the feature sets."""

from __future__ import annotations

from ..experiments.compare import compare
from ..experiments.executors import trial_executor
from ..experiments.progress import notify, progress_bar
from ..experiments.trial_options import add_trial_options, trial_config


def register(sub) -> None:
    p = sub.add_parser("compare", help="compare 2- against 3-point (and 4) control on the same trials")
    p.add_argument("--n", type=int, default=20, help="trials per feature set (default 20)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for report.json, report.md, plots")
    add_trial_options(p)
    p.add_argument("--no-ablation", action="store_true",
                   help="skip re-running the trials with perfect tracking (the ablation table)")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = trial_config(args)
    with trial_executor(args.workers, args.scheduler, args.worker_timeout, notify) as executor:
        report = compare(args.n, cfg, args.out, executor=executor, progress=progress_bar(args.n, "trials"),
                         ablation=not args.no_ablation)
    for fs, s in report["feature_sets"].items():
        lo, hi = s["success_rate_ci95"]
        print(f"{fs} points: success {s['success_rate']:.0%} [{lo:.0%}, {hi:.0%}] over {s['trials']} "
              f"trials, feature error {s['feature_error_px_rms']:.2f} px, orientation "
              f"{s['orientation_error_deg_rms']:.2f} deg RMS")
    for fs, s in report.get("ablation_truth_vision", {}).get("feature_sets", {}).items():
        print(f"  with perfect tracking, {fs} points: success {s['success_rate']:.0%}, orientation "
              f"{s['orientation_error_deg_rms']:.2f} deg RMS")
    print(f"wrote {args.out}/report.md, report.json and {len(report['plots'])} plots")
    return 0
