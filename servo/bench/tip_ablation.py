"""The fingertip ablation of the tracking bench: the visible tips' error from the paper's rule through
each addition the tracker makes, per sequence, and their distributions.

Configurations (:data:`CONFIGS`), each a :class:`handposture.tracker.HandTracker` on the same frames:

* ``paper``: the paper's rule for the abduction a single tip cue leaves free (farthest from the
  critical positions, with the prediction term), no attachment direction, no apparent size;
* ``+direction``: with the direction in which each finger leaves its tip
  (:mod:`handposture.finger_direction`);
* ``+size``: with the tips' apparent size too (:mod:`handposture.tip_size`): the tracker as it is.

The oracle with the true abduction, and the paper's rule on the true wrist and exact cues, are the
tracking table's ``q0* mm`` and ``rule mm``. Distributions are kept as histograms over
:data:`BIN_EDGES_MM` (bounded size whatever the sequence's length), and :func:`plot` draws their
cumulative distributions, the project's sequences and the other renderer's samples apart.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from handposture.accuracy import visible_tip_errors_mm
from handposture.tracker import HandTracker

#: (name, HandTracker options) in the order the additions are made; the last is the tracker itself.
CONFIGS: tuple[tuple[str, dict], ...] = (
    ("paper", {"finger_directions": False, "tip_size": False}),
    ("+direction", {"tip_size": False}),
    ("+size", {}),
)

#: Histogram bins of the visible-tip errors, mm (the last bin takes everything beyond).
BIN_EDGES_MM = np.concatenate([np.arange(0.0, 100.0, 2.0), [np.inf]])


def ablate(frames, truths, model, camera, tracked=None) -> dict:
    """Per configuration: median and 95th percentile (mm) and histogram of the visible tips' error;
    ``tracked``: the tracker's own records of these frames (the last configuration), if at hand."""
    out = {}
    for name, options in CONFIGS:
        records = tracked if (tracked is not None and not options) else None
        if records is None:
            tracker = HandTracker(model, camera, **options)
            records = [tracker.track(img, i, tr.time_s)
                       for i, (img, tr) in enumerate(zip(frames, truths, strict=True))]
        err = visible_tip_errors_mm(records, truths)
        out[name] = {"median_mm": float(np.median(err)) if err.size else None,
                     "p95_mm": float(np.percentile(err, 95)) if err.size else None,
                     "histogram": np.histogram(err, BIN_EDGES_MM)[0].astype(int).tolist()}
    return out


def table_rows(results: dict) -> list[str]:
    """One line per sequence: each configuration's median / p95 (mm)."""
    names = [n for n, _ in CONFIGS]
    head = f"{'sequence':<20}" + "".join(f"{n:>16}" for n in names)
    lines = ["fingertip ablation, visible tips, median / p95 mm (paper's rule, + attachment direction, "
             "+ apparent size = the tracker)", head]
    for seq, r in results.items():
        ab = r.get("tip_ablation")
        if not ab:
            continue
        cells = []
        for n in names:
            a = ab.get(n, {})
            cells.append("-".rjust(16) if a.get("median_mm") is None
                         else f"{a['median_mm']:.1f} / {a['p95_mm']:.1f}".rjust(16))
        lines.append(f"{seq:<20}" + "".join(cells))
    return lines


def plot(results: dict, path: str | Path) -> Path:
    """The cumulative distributions of the visible tips' error per configuration: the project's
    sequences (its renderer, its grasp demonstrations) and the other renderer's samples apart."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .runner import save_png

    groups = {"project renderer": [r for s, r in results.items() if not s.startswith("sample_")],
              "shared samples (another renderer)": [r for s, r in results.items() if s.startswith("sample_")]}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    x = BIN_EDGES_MM[1:-1]
    for ax, (title, rows) in zip(axes, groups.items(), strict=True):
        for name, _ in CONFIGS:
            counts = sum((np.asarray(r["tip_ablation"][name]["histogram"]) for r in rows
                          if r.get("tip_ablation")), np.zeros(len(BIN_EDGES_MM) - 1))
            if counts.sum():
                ax.plot(x, 100 * np.cumsum(counts)[:-1] / counts.sum(),
                        label=f"{name} (n {int(counts.sum())})")
        ax.set_title(title)
        ax.set_xlabel("visible tip error, mm")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(loc="lower right")
        else:
            ax.text(0.5, 0.5, "no sequence", ha="center", va="center", transform=ax.transAxes)
    axes[0].set_ylabel("% of visible tips within")
    fig.suptitle("fingertip ablation: the paper's rule and each addition")
    fig.tight_layout()
    return save_png(fig, path, dpi=110)
