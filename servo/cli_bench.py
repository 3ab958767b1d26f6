"""``handservo bench [--only SECTION,...] [--json FILE] [--quick]``."""

from __future__ import annotations

import sys

from . import bench


def register(sub) -> None:
    p = sub.add_parser("bench", help="measure speed and accuracy; print tables, write JSON")
    p.add_argument("--only", default=None,
                   help="comma-separated sections to run (default: all): "
                        + ", ".join(bench.SECTIONS) if bench.SECTIONS else "comma-separated sections")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    p.set_defaults(func=run)


def run(args) -> int:
    only = [s.strip() for s in args.only.split(",") if s.strip()] if args.only else None
    results = bench.run_bench(only=only, quick=args.quick,
                              progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    print(bench.tables(results))
    if args.json:
        bench.write_json(results, args.json)
        print(f"wrote {args.json}")
    return 0
