"""``handservo demo``: the main job on built-in defaults."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the main job on built-in defaults")
    p.add_argument("--out", default="handservo-demo", help="output folder (default: handservo-demo)")
    p.set_defaults(func=run)


def run(args) -> int:
    raise NotImplementedError
