"""Figure plumbing shared by play.py and the analyses: matplotlib without a display, one way to save, and the
median-and-quartiles band of episode traces."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np


def pyplot():
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")  # files only, no display needed
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def save(fig, path: Path, dpi: int = 120) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


def band(ax, t, values, alive, label, color):
    """Median over episodes (columns) and the interquartile band, masked where an episode is over."""
    v = np.where(alive, values, np.nan)
    with warnings.catch_warnings():  # all-NaN time steps (every episode over) give NaN, drawn as a gap
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(v, axis=1)
        lo, hi = np.nanpercentile(v, 25, axis=1), np.nanpercentile(v, 75, axis=1)
    ax.plot(t, med, color=color, label=label)
    ax.fill_between(t, lo, hi, color=color, alpha=0.2, linewidth=0)
