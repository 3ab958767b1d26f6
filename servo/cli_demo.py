"""``handservo demo``: the main job on built-in defaults.

For now it renders a short synthetic glove sequence (the input of the later tracking and servoing
steps) into ``OUT/glove`` and says what it wrote. Running it again replaces that folder.
"""

from __future__ import annotations

from pathlib import Path

from .cli_render import render_to_folder

#: The default demonstration: a short random wandering of the hand.
DEMO_KIND = "wander"
DEMO_FRAMES = 60
DEMO_SEED = 0


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the main job on built-in defaults")
    p.add_argument("--out", default="handservo-demo", help="output folder (default: handservo-demo)")
    p.set_defaults(func=run)


def run(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = render_to_folder(str(out / "glove"), DEMO_KIND, DEMO_FRAMES, DEMO_SEED, overwrite=True)
    print(f"demo: rendered a {DEMO_FRAMES}-frame '{DEMO_KIND}' glove sequence (seed {DEMO_SEED})")
    print(written.describe())
    return 0
