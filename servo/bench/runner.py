"""``handservo bench``: measured speed and accuracy, section by section.

Each section is a module exposing ``run(quick: bool, progress) -> dict`` (JSON-serialisable results)
and ``table(results: dict) -> str`` (a plain-text table for people). Ratios between timings measured
in the same run are reported next to absolute times, since the machines are shared and noisy.
"""

from __future__ import annotations

import importlib
import json
import platform
import time
from collections.abc import Callable

from handposture.atomic import atomic_open

from ..errors import BenchError

#: Section name -> module implementing it, in the order the sections run.
SECTIONS: dict[str, str] = {
    "tracking": "servo.bench.tracking",
    "robustness": "servo.bench.robustness",
    "servo": "servo.bench.servo",
    "render": "servo.bench.render",
    "trials": "servo.bench.trials",
    "live": "servo.bench.live",
}


def run_bench(only: list[str] | None = None, quick: bool = False,
              progress: Callable[[str], None] | None = None) -> dict:
    """Run the chosen sections (all by default) and return ``{"meta": ..., section: results}``."""
    names = list(SECTIONS) if not only else only
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        raise BenchError(f"unknown bench section(s) {unknown}; choose from {sorted(SECTIONS)}")
    results: dict = {"meta": {"python": platform.python_version(), "machine": platform.machine(),
                              "quick": quick, "started": time.strftime("%Y-%m-%dT%H:%M:%S")}}
    for name in names:
        if progress:
            progress(f"bench: running section '{name}'")
        module = importlib.import_module(SECTIONS[name])
        results[name] = module.run(quick=quick, progress=progress)
    return results


def format_rows(results: dict, cols: list[tuple[str, str, float, str]], name_width: int) -> list[str]:
    """The header and one line per entry of ``results`` ({name: {key: value}}) for columns
    ``(title, key, scale, format)``; a missing value is ``-``."""
    lines = [f"{'':<{name_width}}" + "".join(f"{c[0]:>9}" for c in cols)]
    for name, r in results.items():
        cells = []
        for _, key, scale, fmt in cols:
            v = r.get(key)
            cells.append(f"{'-':>9}" if v is None else f"{v * scale:>9{fmt}}")
        lines.append(f"{name:<{name_width}}" + "".join(cells))
    return lines


def tables(results: dict) -> str:
    """The plain-text tables of every section in ``results``."""
    parts = []
    for name, value in results.items():
        if name == "meta":
            continue
        module = importlib.import_module(SECTIONS[name])
        parts.append(f"== {name} ==\n{module.table(value)}")
    return "\n\n".join(parts)


def write_json(results: dict, path: str) -> None:
    """Write the results as JSON, atomically."""
    with atomic_open(path) as handle:
        json.dump(results, handle, indent=1)


def save_png(fig, path, dpi: int):
    """Write the matplotlib figure ``fig`` to ``path`` as PNG, atomically, close it and return the
    path (every section's ``plot``)."""
    from pathlib import Path

    import matplotlib.pyplot as plt

    from handposture.atomic import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    plt.close(fig)
    return Path(path)


def write_plots(results: dict, folder: str) -> list:
    """Each section's plot (a section module with a ``plot(results, path)``) as ``bench-SECTION.png``
    in ``folder``; returns the paths written."""
    from pathlib import Path

    written = []
    for name, value in results.items():
        module = importlib.import_module(SECTIONS[name]) if name in SECTIONS else None
        if module is not None and hasattr(module, "plot"):
            written.append(module.plot(value, Path(folder) / f"bench-{name}.png"))
    return written
