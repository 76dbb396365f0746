"""Figures for papers (matplotlib, Agg backend): one function per figure."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

# figures are written to files: the Agg backend, which matplotlib reads when it is first imported
# (here at first use: the command line imports heavy modules lazily, see footms.util.lazy)
os.environ.setdefault("MPLBACKEND", "Agg")
import pandas as pd  # noqa: E402

from footms.io.atomic import atomic_path  # noqa: E402
from footms.util import lazy  # noqa: E402

#: matplotlib.pyplot, imported when the first figure is drawn
plt = lazy.module("matplotlib.pyplot")

__all__ = ["save_figure", "lay_out", "png_options", "PNG_COMPRESSION", "plot_moment_arms", "plot_axes_planes", "plot_angle_boxes", "plot_group_curves",
           "plot_moment_arm_boxes", "plot_marker_errors", "GROUP_COLORS", "group_color",
           "plot_marker_error_bars", "plot_extrinsic_activations", "MUSCLE_LABELS", "plot_joint_powers"]


#: zlib level of the PNGs written (lossless; PIL's default 6 takes twice the time for files 10-20 % smaller)
PNG_COMPRESSION = 3


def png_options(path) -> dict:
    """``savefig`` keywords for ``path``: the :data:`PNG_COMPRESSION` level for a .png, none otherwise."""
    return {"pil_kwargs": {"compress_level": PNG_COMPRESSION}} if Path(path).suffix.lower() == ".png" else {}


def lay_out(fig, rect: tuple[float, float, float, float] | None = None):
    """Lay a figure out once, unless its function did (then keep that layout); returns ``fig``.

    A figure laid out already (``fig.tight_layout(...)``, or a layout engine such as
    ``layout="constrained"``) is kept as it is; any other gets one tight layout. Either way the
    figure is left so that saving it draws it once (``tight_layout`` leaves a placeholder layout
    engine, for which ``savefig`` draws the whole figure once more before drawing it into the file).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    rect : (4,) float, optional
        The part of the figure, in figure fractions (left, bottom, right, top), that the axes and
        their labels fill in the tight layout of a figure not laid out yet (default: all of it).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if fig.get_layout_engine() is None:
        fig.tight_layout(rect=rect if rect is not None else (0.0, 0.0, 1.0, 1.0))
    if type(fig.get_layout_engine()).__name__ == "PlaceHolderLayoutEngine":
        fig.set_layout_engine(None)
    return fig


def save_figure(fig, path: str | Path, dpi: int = 150, rect: tuple[float, float, float, float] | None = None,
                crop: bool = False) -> Path:
    """Lay a figure out once (:func:`lay_out`), save it atomically (temporary file, then rename), close it.

    The figure is drawn once, at its own size: its layout keeps every label inside. ``crop``
    (for a figure of one fixed-aspect panel, e.g. a footprint) instead trims the blank margins as
    ``bbox_inches="tight"`` does (no layout; two passes over the figure before it is drawn).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : path-like
        Destination (the format from its suffix, e.g. ``.png``); its folder must exist.
    dpi : int
        Resolution, dots per inch.
    rect : (4,) float, optional
        As :func:`lay_out`.
    crop : bool
        Trim the blank margins.

    Returns
    -------
    Path
    """
    path = Path(path)
    try:
        if not crop:  # cropping finds the bounds of every artist itself (bbox_inches="tight")
            lay_out(fig, rect)
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight" if crop else None,
                        **png_options(path))
    finally:
        plt.close(fig)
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


GROUP_COLORS = {"control": "#4d4d4d", "varus": "#1f77b4", "cp": "#1f77b4", "equinovarus": "#1f77b4",
                "cavovarus": "#2ca02c"}
_EXTRA = ["#d62728", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]


def axis_panel(ax) -> None:
    """Prepare a panel for axis directions drawn as unit lines: cross-hairs, equal aspect, no ticks."""
    ax.axhline(0, color="0.8", lw=0.7)
    ax.axvline(0, color="0.8", lw=0.7)
    ax.set_xlim(-1.1, 1.1)
    ax.set_ylim(-1.1, 1.1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def group_color(group, groups=()) -> str:
    """Colour of a group: fixed for control/varus/CP, else from a fixed cycle by its order in ``groups``."""
    g = str(group).lower()
    if g in GROUP_COLORS:
        return GROUP_COLORS[g]
    others = [str(x).lower() for x in groups if str(x).lower() not in GROUP_COLORS]
    return _EXTRA[others.index(g) % len(_EXTRA)] if g in others else _EXTRA[0]


_PLANE_VIEW = {  # plane -> (title, horizontal label, vertical label)
    "transverse": ("transverse (superior view)", "mediolateral", "anterior"),
    "frontal": ("frontal (anterior view)", "subject's left  <->  right", "superior"),
    "sagittal": ("sagittal (lateral view)", "anterior", "superior"),
}


def plot_axes_planes(table: pd.DataFrame, path, title: str = "", joints=None):
    """Thesis Figure 3.1: each joint axis (rows) projected on the three planes (columns).

    ``table`` has columns subject, group, joint and ``<plane>_deg``
    (:func:`footms.study.stats.axis_table_from_foot_yaml`); one line per
    subject, coloured by group; the angle is drawn from the reference axis of
    each view (ground for frontal and sagittal, mediolateral for transverse),
    anticlockwise positive.
    """
    joints = list(joints) if joints is not None else list(dict.fromkeys(table["joint"]))
    planes = ("transverse", "frontal", "sagittal")
    groups = list(dict.fromkeys(table["group"].astype(str)))
    fig, axs = plt.subplots(len(joints), 3, figsize=(9.0, 2.6 * len(joints)), squeeze=False)
    for r, j in enumerate(joints):
        sub = table[table["joint"] == j]
        for c, p in enumerate(planes):
            ax = axs[r][c]
            for _, row in sub.iterrows():
                t = np.radians(float(row[f"{p}_deg"]))
                ax.plot([-np.cos(t), np.cos(t)], [-np.sin(t), np.sin(t)], color=group_color(row["group"], groups),
                        lw=1.4, alpha=0.85)
            axis_panel(ax)
            view, hx, vy = _PLANE_VIEW[p]
            ax.text(0.03, 0.97, "\u2191 " + vy, transform=ax.transAxes, fontsize=6, color="0.45", va="top")
            if r == 0:
                ax.set_title(view, fontsize=9)
            if r == len(joints) - 1:
                ax.set_xlabel(hx + " \u2192", fontsize=7)
            if c == 0:
                ax.set_ylabel(j, fontsize=10)
    handles = [plt.Line2D([0], [0], color=group_color(g, groups), lw=2) for g in groups]
    fig.legend(handles, groups, loc="lower center", ncol=max(1, len(groups)), frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    return save_figure(fig, path)


def _boxes(ax, values_by_group, groups, positions):
    data = [np.asarray(values_by_group.get(g, []), float) for g in groups]
    bp = ax.boxplot([d if len(d) else [np.nan] for d in data], positions=positions, widths=0.6,
                    showfliers=False, patch_artist=True)
    for patch, g in zip(bp["boxes"], groups):
        patch.set_facecolor(group_color(g, groups))
        patch.set_alpha(0.25)
    for pos, d, g in zip(positions, data, groups):
        jitter = np.linspace(-0.12, 0.12, len(d)) if len(d) > 1 else np.zeros(len(d))
        ax.plot(pos + jitter, d, "o", ms=4, color=group_color(g, groups))


def plot_angle_boxes(long: pd.DataFrame, stats: pd.DataFrame | None, path, title: str = "",
                     alpha: float = 0.05):
    """Thesis Figure 3.2: box plots with individual points of every axis angle per group;
    a significant difference (Mann-Whitney p < alpha) is starred and its panel shaded."""
    joints = list(dict.fromkeys(long["joint"]))
    planes = ("transverse", "frontal", "sagittal")
    groups = list(dict.fromkeys(long["group"].astype(str)))
    fig, axs = plt.subplots(len(planes), len(joints), figsize=(2.3 * len(joints), 2.5 * len(planes)),
                            squeeze=False)
    for r, p in enumerate(planes):
        for c, j in enumerate(joints):
            ax = axs[r][c]
            q = f"{j} {p}"
            d = long[long["quantity"] == q]
            vals = {g: d.loc[d["group"].astype(str) == g, "value"].to_numpy() for g in groups}
            _boxes(ax, vals, groups, list(range(1, len(groups) + 1)))
            ax.set_xticks(range(1, len(groups) + 1))
            ax.set_xticklabels(groups, fontsize=7)
            ax.tick_params(labelsize=7)
            if stats is not None and len(stats) and "quantity" in stats:
                s = stats[stats["quantity"] == q]
                if len(s):
                    pmin = float(s["p"].min())
                    ax.set_title(f"{q}\np = {pmin:.3f}" + (" *" if pmin < alpha else ""), fontsize=8,
                                 color="#b2182b" if pmin < alpha else "black")
                    if pmin < alpha:
                        ax.set_facecolor("#fdecea")
            else:
                ax.set_title(q, fontsize=8)
            if c == 0:
                ax.set_ylabel("angle (deg)", fontsize=8)
            ax.spines[["top", "right"]].set_visible(False)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_moment_arm_boxes(summary: pd.DataFrame, stats: pd.DataFrame | None, path, joint: str,
                          title: str = "", alpha: float = 0.05):
    """Thesis Figures 3.3-3.5: normalized moment arm per muscle and group about one joint."""
    d = summary[summary["joint"] == joint]
    muscles = list(dict.fromkeys(d["muscle"]))
    groups = list(dict.fromkeys(d["group"].astype(str)))
    fig, ax = plt.subplots(figsize=(min(14.0, max(6.0, 0.6 * len(muscles) * len(groups))), 3.8))
    width = len(groups) + 1
    stars = []
    for k, m in enumerate(muscles):
        dm = d[d["muscle"] == m]
        vals = {g: dm.loc[dm["group"].astype(str) == g, "moment_arm"].to_numpy() for g in groups}
        pos = [k * width + i + 1 for i in range(len(groups))]
        _boxes(ax, vals, groups, pos)
        if stats is not None and len(stats) and "muscle" in stats:
            s = stats[(stats["muscle"] == m) & (stats["joint"] == joint)]
            if len(s) and float(s["p"].min()) < alpha:
                stars.append(pos[0] + 0.5 * (len(groups) - 1))
    lo, hi = ax.get_ylim()
    for x in stars:
        ax.text(x, hi, "*", ha="center", va="bottom", color="#b2182b", fontsize=14)
    ax.set_ylim(lo, hi + 0.08 * (hi - lo))
    ax.set_xticks([k * width + 0.5 * (len(groups) + 1) for k in range(len(muscles))])
    ax.set_xticklabels(muscles, rotation=45, ha="right", fontsize=8)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_ylabel("moment arm / tibia length")
    ax.set_title(title or f"Normalized moment arms about the {joint} joint")
    ax.spines[["top", "right"]].set_visible(False)
    return save_figure(fig, path)


def plot_group_curves(curves, path, ylabel: str = "", title: str = "", xlabel: str = "stride (%)"):
    """Stride-normalized curves (IK angles, ID moments, activations): one line per subject
    (already averaged over its trials), coloured by group, group mean thick.

    ``curves``: {panel title: [(subject, group, y (n,)), ...]}.
    """
    panels = list(curves)
    ncol = min(3, max(1, len(panels)))
    nrow = -(-len(panels) // ncol)
    fig, axs = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.0 * nrow), squeeze=False)
    groups = list(dict.fromkeys(str(g) for p in panels for _, g, _ in curves[p]))
    for k, p in enumerate(panels):
        ax = axs[k // ncol][k % ncol]
        by_group: dict[str, list] = {}
        for sid, g, y in curves[p]:
            y = np.asarray(y, float)
            x = np.linspace(0, 100, len(y))
            ax.plot(x, y, color=group_color(g, groups), lw=0.9, alpha=0.5)
            by_group.setdefault(str(g), []).append(y)
        for g, ys in by_group.items():
            n = min(len(y) for y in ys)
            ax.plot(np.linspace(0, 100, n), np.mean([y[:n] for y in ys], axis=0), color=group_color(g, groups),
                    lw=2.2, label=g)
        ax.set_title(p, fontsize=9)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.spines[["top", "right"]].set_visible(False)
    for k in range(len(panels), nrow * ncol):
        axs[k // ncol][k % ncol].axis("off")
    if panels:
        axs[0][0].legend(fontsize=7, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_marker_errors(errors: pd.DataFrame, path, title: str = ""):
    """Thesis Figure 3.7: RMS marker error per foot marker (mm), one point per subject, box per group."""
    markers = list(dict.fromkeys(errors["marker"]))
    groups = list(dict.fromkeys(errors["group"].astype(str)))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.7 * len(markers) * len(groups)), 3.6))
    width = len(groups) + 1
    for k, m in enumerate(markers):
        d = errors[errors["marker"] == m]
        vals = {g: d.loc[d["group"].astype(str) == g, "rms_mm"].to_numpy() for g in groups}
        _boxes(ax, vals, groups, [k * width + i + 1 for i in range(len(groups))])
    ax.set_xticks([k * width + 0.5 * (len(groups) + 1) for k in range(len(markers))])
    ax.set_xticklabels(markers, fontsize=8)
    ax.set_ylabel("RMS marker error (mm)")
    ax.set_ylim(bottom=0)
    handles = [plt.Line2D([0], [0], color=group_color(g, groups), marker="o", ls="") for g in groups]
    ax.legend(handles, groups, frameon=False, fontsize=8)
    ax.set_title(title or "IK marker errors of the foot markers")
    ax.spines[["top", "right"]].set_visible(False)
    return save_figure(fig, path)


def plot_marker_error_bars(errors: pd.DataFrame, path, title: str = "", color_by: str | None = "body"):
    """Thesis Figure 3.7 for one trial (or an average): a bar of the RMS error per marker (mm) with
    its maximum as a dot above it.

    ``errors`` has columns marker, rms_mm, max_mm (e.g.
    :func:`footms.datasets.synthetic_trials.marker_error_table`); bars are coloured by
    ``color_by`` (e.g. the marker's body) when that column is present.
    """
    markers = list(errors["marker"])
    x = np.arange(len(markers))
    fig, ax = plt.subplots(figsize=(max(5.0, 0.42 * len(markers) + 1.5), 3.6))
    cols = ["#7f7f7f"] * len(markers)
    handles = []
    if color_by and color_by in errors:
        cats = list(dict.fromkeys(errors[color_by].astype(str)))
        pal = dict(zip(cats, plt.cm.tab10.colors))
        cols = [pal[str(c)] for c in errors[color_by]]
        handles = [plt.Rectangle((0, 0), 1, 1, color=pal[c]) for c in cats]
    ax.bar(x, errors["rms_mm"], color=cols, width=0.7)
    ax.plot(x, errors["max_mm"], "v", color="black", ms=5)
    ax.set_xticks(x)
    ax.set_xticklabels(markers, rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("marker error (mm)")
    top = float(np.nanmax(np.r_[errors["max_mm"].to_numpy(float), errors["rms_mm"].to_numpy(float), 1e-3]))
    ax.set_ylim(0, 1.35 * top)
    proxies = [plt.Rectangle((0, 0), 1, 1, color="#7f7f7f"), plt.Line2D([0], [0], marker="v", color="black", ls="")]
    leg = ax.legend(proxies, ["RMS", "max"], frameon=False, fontsize=8, loc="upper left", ncol=2)
    if handles:
        ax.add_artist(leg)
        ax.legend(handles, cats, frameon=False, fontsize=7, loc="upper right", ncol=2)
    ax.set_title(title or "IK marker errors per marker (bar: RMS, triangle: max)")
    ax.spines[["top", "right"]].set_visible(False)
    return save_figure(fig, path)


#: display names of the Gait2392 lower-leg muscles (side suffix dropped)
MUSCLE_LABELS = {"tib_ant": "tibialis anterior", "ext_hal": "extensor hallucis longus",
                 "ext_dig": "extensor digitorum longus", "per_tert": "peroneus tertius", "soleus": "soleus",
                 "med_gas": "gastrocnemius medialis", "lat_gas": "gastrocnemius lateralis",
                 "tib_post": "tibialis posterior", "flex_dig": "flexor digitorum longus",
                 "flex_hal": "flexor hallucis longus", "per_long": "peroneus longus", "per_brev": "peroneus brevis"}
_MODEL_STYLES = [("#b2182b", "-", 1.8), ("#4d4d4d", "--", 1.4), ("#2166ac", ":", 1.4), ("#1b7837", "-.", 1.4)]


def _muscle_label(name: str) -> str:
    stem = name[:-2] if name.endswith(("_r", "_l")) else name
    return MUSCLE_LABELS.get(stem, name)


def plot_extrinsic_activations(curves, path, toe_off: float | None = None, xlabel: str = "stride (%)",
                               title: str = "", ncol: int = 4):
    """Thesis Figure 3.10: activation (0-1) of each extrinsic foot muscle over the stride, one panel
    per muscle, one line per model (e.g. personalized vs generic), toe-off as a vertical line.

    ``curves``: {muscle: [(model label, activation (n,)), ...]} in panel order; the x axis is
    0-100 % over the n samples. ``toe_off``: % of the stride (None: no line, e.g. stance only).
    """
    panels = list(curves)
    ncol = max(1, min(ncol, len(panels)))
    nrow = max(1, -(-len(panels) // ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(2.6 * ncol, 2.0 * nrow + 0.6), sharex=True, sharey=True,
                            squeeze=False)
    labels = list(dict.fromkeys(lab for p in panels for lab, _ in curves[p]))
    style = {lab: _MODEL_STYLES[k % len(_MODEL_STYLES)] for k, lab in enumerate(labels)}
    for k, p in enumerate(panels):
        ax = axs[k // ncol][k % ncol]
        if toe_off is not None:
            ax.axvspan(toe_off, 100.0, color="0.93", lw=0, zorder=0)
            ax.axvline(toe_off, color="0.45", lw=0.8, ls="--", zorder=1)
        for lab, y in curves[p]:
            y = np.asarray(y, float)
            c, ls, lw = style[lab]
            ax.plot(np.linspace(0.0, 100.0, len(y)), y, color=c, ls=ls, lw=lw, label=lab, zorder=2)
        ax.set_title(_muscle_label(p), fontsize=9)
        ax.set_xlim(0.0, 100.0)
        ax.set_ylim(0.0, 1.0)
        ax.set_xticks([0, 20, 40, 60, 80, 100])
        ax.tick_params(labelsize=7)
        ax.spines[["top", "right"]].set_visible(False)
        if k % ncol == 0:
            ax.set_ylabel("activation", fontsize=8)
        if k // ncol == nrow - 1 or k + ncol >= len(panels):
            ax.set_xlabel(xlabel, fontsize=8)
            ax.tick_params(labelbottom=True)
    for k in range(len(panels), nrow * ncol):
        axs[k // ncol][k % ncol].axis("off")
    handles = [plt.Line2D([0], [0], color=style[lab][0], ls=style[lab][1], lw=style[lab][2]) for lab in labels]
    names = list(labels)
    if toe_off is not None:
        handles.append(plt.Line2D([0], [0], color="0.45", lw=0.8, ls="--"))
        names.append(f"toe-off ({toe_off:.0f} %); swing shaded")
    fig.legend(handles, names, loc="lower center", ncol=len(names), frameon=False, fontsize=8)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97 if title else 1.0))
    if title:
        fig.suptitle(title, fontsize=10, y=0.995)
    return save_figure(fig, path)


def plot_joint_powers(time, powers, path: str | Path) -> Path:
    """The power of every joint over time (``footms power --ik --id``).

    Parameters
    ----------
    time : (N,) float
        s.
    powers : mapping of str to (N,) float
        Joint name -> power, W.
    path : path-like
        Destination .png.
    """
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, p in powers.items():
        ax.plot(time, p, label=j, lw=1.2)
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("joint power (W)")
    ax.legend(fontsize=7, ncol=3, frameon=False)
    ax.spines[["top", "right"]].set_visible(False)
    return save_figure(fig, path)
