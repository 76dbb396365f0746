"""Figures for papers (matplotlib, Agg backend): one function per figure."""
from __future__ import annotations

from pathlib import Path
import os
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

__all__ = ["save_figure", "plot_moment_arms"]


def save_figure(fig, path: str | Path, dpi: int = 150) -> Path:
    """Save a figure atomically (temporary file, then rename) and close it."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def plot_moment_arms(table: pd.DataFrame, path: str | Path, title: str = "",
                     normalize_by: float | None = None) -> Path:
    """Moment arm (mm, or normalized) of each muscle against the swept coordinate.

    ``table`` is the output of :func:`footms.analyses.moment_arms.sweep_moment_arms`.
    """
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.set_prop_cycle(color=plt.cm.tab20.colors)
    coord = str(table["coordinate"].iloc[0])
    xcol = "angle_deg" if table["angle_deg"].notna().all() else "value"
    for muscle, g in table.groupby("muscle", sort=False):
        y = g["moment_arm_m"] / normalize_by if normalize_by else g["moment_arm_m"] * 1000.0
        ax.plot(g[xcol], y, label=muscle, lw=1.6)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel(f"{coord} ({'deg' if xcol == 'angle_deg' else 'm'})")
    ax.set_ylabel("moment arm / tibia length" if normalize_by else "moment arm (mm)")
    ax.set_title(title or f"Moment arms about {coord}")
    ax.legend(fontsize=7, ncol=2, frameon=False, loc="best")
    ax.spines[["top", "right"]].set_visible(False)
    return save_figure(fig, path)
