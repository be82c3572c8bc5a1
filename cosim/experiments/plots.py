"""The figures: the overview and one plot per metric (matplotlib, Agg)."""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cosim.experiments.definition import METRICS, PLOT_METRICS, Experiment, condition_label
from cosim.experiments.inference import describe
from cosim.experiments.stats import finite_floats, level_name, same_level

# --- plots ---------------------------------------------------------------------------------


def _groups(exp: Experiment) -> tuple[str, list[Any], list[dict[str, Any]]]:
    """The contrast factor (colours) and the other factors' combinations (x positions)."""
    f = exp.contrast
    others = [k for k in exp.factors if k != f]
    xs = [
        dict(zip(others, c, strict=True))
        for c in itertools.product(*[exp.factors[k] for k in others])
    ]
    return f, list(exp.factors[f]), xs or [{}]


def _panel(ax: Any, exp: Experiment, rows: Sequence[Mapping[str, Any]], metric: str) -> None:
    f, levels, xs = _groups(exp)
    width = 0.8 / len(levels)
    colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
    rng = random.Random(0)
    for li, lev in enumerate(levels):
        means, los, his, pos = [], [], [], []
        for xi, sel in enumerate(xs):
            vals = [
                r.get(metric)
                for r in rows
                if same_level(r.get(f), lev)
                and all(same_level(r.get(k), v) for k, v in sel.items())
            ]
            s = describe(vals)
            x = xi + (li - (len(levels) - 1) / 2) * width
            pos.append(x)
            means.append(s["mean"])
            lo = s["mean"] - s["ci_lo"] if math.isfinite(s["ci_lo"]) else 0.0
            hi = s["ci_hi"] - s["mean"] if math.isfinite(s["ci_hi"]) else 0.0
            los.append(lo)
            his.append(hi)
            pts = finite_floats(vals)
            ax.scatter(
                [x + width * 0.25 + rng.random() * width * 0.2 for _ in pts],
                pts,
                s=10,
                color=colors[li % len(colors)],
                alpha=0.45,
                zorder=3,
            )
        ax.errorbar(
            pos,
            means,
            yerr=[los, his],
            fmt="o",
            markersize=7,
            capsize=4,
            elinewidth=1.5,
            color=colors[li % len(colors)],
            label=f"{f}={level_name(lev)}",
            zorder=4,
        )
    ax.set_xlim(-0.6, len(xs) - 0.4)
    ax.set_xticks(range(len(xs)))
    ax.set_xticklabels([condition_label(s) if s else "all" for s in xs], fontsize=8)
    ax.set_title(METRICS.get(metric, metric), fontsize=9)
    ax.grid(axis="y", alpha=0.3)


def plot_overview(exp: Experiment, rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """The report's figure: the key metrics per condition, mean with its 95 % bootstrap interval and every trial."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    for ax, m in zip(axes.flat, PLOT_METRICS, strict=True):
        _panel(ax, exp, rows, m)
    axes.flat[0].legend(fontsize=8)
    n = len(rows)
    fig.suptitle(
        f"{exp.name}: {len(exp.conditions())} conditions, {n} trials "
        "(large marker: mean with its 95 % bootstrap interval, small dots: the trials)",
        fontsize=11,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_metrics(exp: Experiment, rows: Sequence[Mapping[str, Any]], folder: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for m in METRICS:
        fig, ax = plt.subplots(figsize=(6, 4))
        _panel(ax, exp, rows, m)
        ax.legend(fontsize=8)
        fig.tight_layout()
        p = folder / f"{m}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        out.append(p)
    return out
