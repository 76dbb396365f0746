"""Figures of a split: partial forces over stance, the labelled footprint.

Part of :mod:`footms.analyses.pgrf` (units and frames: see there)."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from footms.io.pressure import PressureRecording

from footms.analyses.pgrf.base import AFM_MARKERS
from footms.analyses.pgrf.boundaries import unit_vector
from footms.analyses.pgrf.result import PartialGRF
from footms.plots.figures import plt, save_figure


# ====================================================================== plots
_COLORS = {"calcaneus": "#c0504d", "midfoot": "#f2a93b", "forefoot": "#4f81bd", "toes": "#6aa84f"}


def plot_partial_forces(result: PartialGRF, path, title: str = "") -> Path:
    """Normal force and the two shear components of each segment (and the total) over the stance."""
    n = result.plane.normal
    e1, e2 = result.plane.e1, result.plane.e2
    x = result.stance_fraction()
    st = (x >= -2) & (x <= 102)
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 7.0), sharex=True)
    comps = (("normal", n), ("shear along plane x", e1), ("shear along plane y", e2))
    for ax, (lab, d) in zip(axes, comps):
        for i, s in enumerate(result.segments):
            ax.plot(x[st], result.force[st, i] @ d, color=_COLORS[s], lw=1.6, label=s)
        ax.plot(x[st], result.total.force[st] @ d, color="k", lw=1.0, ls="--", label="total")
        ax.set_ylabel(f"{lab} (N)")
        ax.spines[["top", "right"]].set_visible(False)
    axes[0].legend(fontsize=8, frameon=False, ncol=5, loc="upper center")
    axes[-1].set_xlabel("stance (%)")
    axes[0].set_title(title or f"Partial GRF ({result.method} method)")
    return save_figure(fig, Path(path))


def plot_footprint(result: PartialGRF, path, pressure: Optional[PressureRecording] = None, title: str = "") -> Path:
    """The labelled footprint (pressure method) or the COP path by segment (others), with the boundaries."""
    from matplotlib.colors import ListedColormap

    fig, ax = plt.subplots(figsize=(5.5, 7.0))
    segs = result.segments
    cmap = ListedColormap([_COLORS[s] for s in segs])
    if result.labels is not None and pressure is not None:
        pk = pressure.peak()
        lab = np.ma.masked_where(pk <= 0, result.labels.astype(float))
        r, c = pressure.grid_shape
        dx, dy = pressure.sensor_size
        # plane coords: x = row direction, y = column direction; draw y horizontally, x up
        ax.imshow(lab, cmap=cmap, vmin=-0.5, vmax=3.5, origin="lower", interpolation="nearest",
                  extent=(0, c * dy * 1e3, 0, r * dx * 1e3), alpha=0.85)
        b = result.boundaries
        to_xy = (lambda a: (a[..., 1] * 1e3, a[..., 0] * 1e3))
    else:
        b = result.boundaries
        cop = result.plane.to2d(result.total.point)
        loaded = np.linalg.norm(result.total.force, axis=1) > 0
        seg = np.argmax(result.weights, axis=1)
        if b is not None and b.axis.ndim > 1:
            mid = int(np.flatnonzero(loaded)[len(np.flatnonzero(loaded)) // 2]) if loaded.any() else 0
            b = b.at(mid)
        # draw with the foot axis (of the mid-stance markers) pointing up
        up = b.axis if b is not None else np.array([1.0, 0.0])
        right = np.array([up[1], -up[0]])
        to_xy = (lambda a: ((a @ right) * 1e3, (a @ up) * 1e3))
        for i, s in enumerate(segs):
            m = loaded & (seg == i)
            X, Y = to_xy(cop[m])
            ax.scatter(X, Y, s=6, color=_COLORS[s], label=f"COP on {s}")
    if b is not None and b.axis.ndim == 1:
        for name, line in b.lines.items():
            X, Y = to_xy(line)
            ax.plot(X, Y, "k-", lw=1.5)
            d = np.linalg.norm(line[-1] - line[0])
            e0 = line[0] - 0.25 * d * unit_vector(line[1] - line[0])
            e1 = line[-1] + 0.25 * d * unit_vector(line[-1] - line[-2])
            for a_, b_ in ((e0, line[0]), (line[-1], e1)):
                X, Y = to_xy(np.stack([a_, b_]))
                ax.plot(X, Y, "k:", lw=1.0)
        for name in AFM_MARKERS + ("CUB", "MT12B", "MT25B"):
            if name in b.points:
                X, Y = to_xy(b.points[name])
                ax.plot(X, Y, "o", ms=4, mfc="white", mec="k")
                ax.annotate(name, (X, Y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    handles = [plt.Line2D([], [], marker="s", ls="", color=_COLORS[s], label=s) for s in segs]
    ax.legend(handles=handles, fontsize=8, frameon=False, loc="upper right")
    if result.labels is not None and pressure is not None:
        ax.set_xlabel("plate y (mm)")
        ax.set_ylabel("plate x (mm)")
    else:
        ax.set_xlabel("across the foot (mm)")
        ax.set_ylabel("along the foot axis, boundaries at mid-stance (mm)")
    ax.set_aspect("equal")
    ax.set_title(title or ("Labelled footprint (Appendix C)" if result.labels is not None
                           else f"COP by segment ({result.method} method)"))
    return save_figure(fig, Path(path), crop=True)  # one fixed-aspect panel: no blank margins
