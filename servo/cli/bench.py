"""``handservo bench [--only SECTION,...] [--json FILE] [--quick]``."""

from __future__ import annotations

import sys
from pathlib import Path

from ..bench import runner as bench
from ..outputs import check_output_file, check_output_folder


def register(sub) -> None:
    p = sub.add_parser("bench", help="measure speed and accuracy; print tables, write JSON")
    p.add_argument("--only", default=None,
                   help="comma-separated sections to run (default: all): "
                        + ", ".join(bench.SECTIONS) if bench.SECTIONS else "comma-separated sections")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")
    p.add_argument("--plots", default=None, metavar="DIR",
                   help="folder for the sections' plots, made if missing (default: beside --json, else none)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.json:
        check_output_file(args.json, "--json")
    if args.plots:  # refused before the work, not after it (its parent must exist; it is made)
        check_output_folder(args.plots, "--plots")
    only = [s.strip() for s in args.only.split(",") if s.strip()] if args.only else None
    results = bench.run_bench(only=only, quick=args.quick,
                              progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    print(bench.tables(results))
    if args.json:
        bench.write_json(results, args.json)
        print(f"wrote {args.json}")
    plots = args.plots or (str(Path(args.json).resolve().parent) if args.json else None)
    if plots:
        Path(plots).mkdir(exist_ok=True)
        for path in bench.write_plots(results, plots):
            print(f"wrote {path}")
    return 0
