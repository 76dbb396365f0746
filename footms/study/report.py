"""A study's results: group tables, thesis figures and one self-contained HTML report.

:func:`study_results` collects every subject's derivatives (axis
orientations; normalized moment arms and stride curves when those stages
have run), runs the group statistics (:mod:`footms.study.stats`) and draws
the figures (:mod:`footms.plots.figures`) into
``<subjects_dir>/derivatives/footms/<study>/``:

* ``axes.csv`` (every subject's axes and projection angles),
  ``axes_stats.csv`` (Mann-Whitney U per joint and plane),
  ``moment_arms.csv`` / ``moment_arms_stats.csv`` when moment arms exist;
* ``figures/axes_planes.png`` (Figure 3.1), ``figures/axes_boxes.png``
  (Figure 3.2), ``figures/moment_arms_<coordinate>.png`` (Figures 3.3-3.5);
* ``report.html``: one file with the tables and the figures embedded (PNG as
  base64 data URIs), nothing else needed to view it.
"""
from __future__ import annotations

import base64
import html
import os
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Optional

import pandas as pd

from footms.io.atomic import atomic_write_text
from footms.study.config import Study
from footms.study.gm26_report import gm26_rom_results
from footms.study.gravity_report import collect_calibration, collect_shock, gravity_figures, shock_summary
from footms.subject import stage_folder
from footms import __version__
from footms.io.tables import write_table
from footms.plots import figures as fig
from footms.study.stats import (FOOT_COORDINATES,
    axis_quantities,
    collect_axes,
    collect_curves,
    collect_marker_errors,
    collect_moment_arms,
    collect_pgrf_methods,
    compare_groups)
from footms.subject import load_subject

__all__ = ["StudyResults", "study_results", "write_report", "html_report", "summary_lines"]


@dataclass
class StudyResults:
    """What a study's report is made of: the tables (statistics), figures and notes."""
    study: Study
    out_dir: Path
    subjects: pd.DataFrame
    axes: pd.DataFrame
    axes_stats: pd.DataFrame
    moment_arms: pd.DataFrame
    moment_arm_stats: pd.DataFrame
    figures: dict[str, Path] = field(default_factory=dict)
    tables: dict[str, Path] = field(default_factory=dict)
    runs: dict[str, object] = field(default_factory=dict)  # id -> RunReport
    notes: list[str] = field(default_factory=list)
    curves: dict[str, dict] = field(default_factory=dict)  # stage -> {panel: [(subject, group, y)]}
    marker_errors: pd.DataFrame = field(default_factory=pd.DataFrame)
    shock: pd.DataFrame = field(default_factory=pd.DataFrame)  # seed 004 Table 1 per group and gravity
    stance_calibration: pd.DataFrame = field(default_factory=pd.DataFrame)  # seed 004 fit per subject and joint
    pgrf_methods: pd.DataFrame = field(default_factory=pd.DataFrame)  # subject, trial, method, choice, shares
    gm26_rom: pd.DataFrame = field(default_factory=pd.DataFrame)  # seed 000 Table 4 over the gm26 subjects


def _subject_table(study: Study, runs: dict) -> pd.DataFrame:
    rows = []
    for s in study.subjects:
        sub = load_subject(s.folder)
        r = runs.get(s.id)
        status = ""
        if r is not None:
            status = ", ".join(f"{x.stage}: {x.status}" for x in r.results
                               if x.status in ("ran", "unchanged", "failed"))
        rows.append({"subject": s.id, "group": s.group or sub.group, "side": sub.side,
                     "height_m": sub.height, "body_mass_kg": sub.body_mass,
                     "notes": str(sub.raw.get("notes", "")), "stages": status})
    return pd.DataFrame(rows)


def study_results(study: Study, runs: Optional[dict] = None, figures: bool = True) -> StudyResults:
    """Collect, compare and draw (see module doc); files go to ``study.out_dir``."""
    runs = runs or {}
    out = study.out_dir
    (out / "figures").mkdir(parents=True, exist_ok=True)
    subjects = _subject_table(study, runs)
    groups = dict(zip(subjects["subject"], subjects["group"]))
    study.pipeline_config()  # the merged pipeline config must be valid (raises naming the key)
    deriv = study.derivatives
    st = study.section("statistics")
    g = study.section("groups")
    ref = g.get("reference") or "control"
    compare = g.get("compare")
    kw = dict(reference=ref, compare=compare, alternative=st.get("alternative", "two-sided"),
              method=st.get("method", "exact"), alpha=float(st.get("alpha", 0.05)))
    res = StudyResults(study, out, subjects, pd.DataFrame(), pd.DataFrame(), pd.DataFrame(), pd.DataFrame(),
                       runs=runs)
    res.tables["subjects"] = write_table(subjects, out / "subjects.csv")

    counts = subjects["group"].value_counts()
    tested = [ref] + list(compare if compare is not None else sorted(set(subjects["group"].dropna()) - {ref}))
    small = {grp: int(counts.get(grp, 0)) for grp in tested if counts.get(grp, 0) < 2}
    if small:
        res.notes.append("group tests need >= 2 subjects per group (Mann-Whitney U); "
                         + ", ".join(f"{grp}: {n}" for grp, n in small.items())
                         + ", so no U or p is computed: the tables compare the groups descriptively "
                         f"(medians, difference = group - {ref}).")
    sides = dict(zip(subjects["subject"], subjects["side"]))
    axes = collect_axes(deriv, groups, stage_folder("axes"), sides)
    if len(axes):
        res.axes = axes
        long = axis_quantities(axes)
        res.axes_stats = compare_groups(long, by=["quantity", "joint", "plane"], **kw)
        res.tables["axes"] = write_table(axes, out / "axes.csv")
        res.tables["axes_stats"] = write_table(res.axes_stats, out / "axes_stats.csv")
        if figures:
            res.figures["axes_planes"] = fig.plot_axes_planes(
                axes, out / "figures" / "axes_planes.png", title="Joint axis orientations (thesis Figure 3.1)")
            res.figures["axes_boxes"] = fig.plot_angle_boxes(
                long, res.axes_stats, out / "figures" / "axes_boxes.png",
                title="Axis angles per group (thesis Figure 3.2)", alpha=kw["alpha"])
    else:
        res.notes.append("no axis orientations yet (run the build-foot and axes stages)")

    ma = collect_moment_arms(deriv, groups, stage_folder("moment-arms"))
    if len(ma):
        res.moment_arms = ma
        res.moment_arm_stats = compare_groups(ma, value="moment_arm", by=["joint", "muscle"], **kw)
        res.tables["moment_arms"] = write_table(ma, out / "moment_arms.csv")
        res.tables["moment_arm_stats"] = write_table(res.moment_arm_stats, out / "moment_arms_stats.csv")
        if figures:
            for jn in dict.fromkeys(ma["joint"]):
                res.figures[f"moment_arms_{jn}"] = fig.plot_moment_arm_boxes(
                    ma, res.moment_arm_stats, out / "figures" / f"moment_arms_{jn}.png", jn,
                    title=f"Normalized moment arms about the {jn} joint (thesis Figures 3.3-3.5)",
                    alpha=kw["alpha"])
    else:
        res.notes.append("no moment arms yet (the moment-arms stage needs the attach stage)")

    mus = study.pipeline_config().section("moment_arms")["muscles"]
    curve_sets = (
        ("ik", "ik_stride_mean.csv", [f"{c}_{{s}}_deg" for c in FOOT_COORDINATES], "angle (deg)",
         "IK foot joint angles, mean of the trials per subject (thesis Figure 3.6)"),
        ("id", "id_stride_mean.csv", [f"{c}_{{s}}_moment_per_kg" for c in FOOT_COORDINATES], "moment (N m/kg)",
         "ID foot joint moments per body mass (thesis Appendix D)"),
        ("so", "so_stride_mean.csv", [f"{m}_{{s}}" for m in mus], "activation",
         "Static optimization activations of the extrinsic foot muscles (thesis Figure 3.8)"),
    )
    for name, file, cols, ylabel, title in curve_sets:
        curves = collect_curves(deriv, groups, sides, stage_folder(name), file, cols)
        if curves:
            res.curves[name] = curves
            if figures:
                res.figures[f"{name}_curves"] = fig.plot_group_curves(
                    curves, out / "figures" / f"{name}_curves.png", ylabel=ylabel, title=title)
        else:
            res.notes.append(f"no {name} curves yet (the {name} stage has not run)")
    pm = collect_pgrf_methods(deriv, groups, stage_folder("pgrf"))
    if len(pm):
        res.pgrf_methods = pm
        res.tables["pgrf_methods"] = write_table(pm, out / "pgrf_methods.csv")
    errs = collect_marker_errors(deriv, groups, sides, stage_folder("ik"))
    if len(errs):
        res.marker_errors = errs
        res.tables["marker_errors"] = write_table(errs, out / "foot_marker_errors.csv")
        if figures:
            res.figures["marker_errors"] = fig.plot_marker_errors(
                errs, out / "figures" / "foot_marker_errors.png",
                title="IK RMS errors of the AFM foot markers, mean of the trials (thesis Figure 3.7)")
    rom, rom_figs = gm26_rom_results(deriv, groups, out / "figures", figures, stage_folder("ik"))
    if len(rom):
        res.gm26_rom = rom
        res.tables["gm26_rom"] = write_table(rom, out / "gm26_rom.csv")
        res.figures.update(rom_figs)
    shock = collect_shock(deriv, groups, stage_folder("simulate"))
    if len(shock):
        res.shock = shock_summary(shock)
        res.tables["shock_transmission"] = write_table(shock, out / "shock_transmission.csv")
        res.tables["shock_transmission_summary"] = write_table(res.shock, out / "shock_transmission_summary.csv")
        if figures:
            res.figures.update(gravity_figures(deriv, groups, out / "figures", stage_folder("simulate")))
    cal = collect_calibration(deriv, groups, stage_folder("simulate"))
    if len(cal):
        res.stance_calibration = cal
        res.tables["stance_calibration"] = write_table(cal, out / "stance_calibration.csv")
    return res


def _img(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(Path(path).stem)}" src="data:image/png;base64,{data}">'


def _table(df: pd.DataFrame, significant: bool = False, digits: int = 3) -> str:
    if df is None or not len(df):
        return "<p><em>none</em></p>"
    d = df.copy()
    for c in d.columns:
        if pd.api.types.is_float_dtype(d[c]):
            d[c] = d[c].map(lambda v: "" if pd.isna(v) else f"{v:.{digits}g}" if abs(v) < 1e-3 and v != 0
                            else f"{v:.{digits}f}")
    rows = []
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in d.columns)
    for i, r in d.iterrows():
        cls = ' class="sig"' if significant and bool(df.loc[i].get("significant", False)) else ""
        rows.append(f"<tr{cls}>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in r) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1200px;
color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;font-size:.82em;margin:.5em 0}th,td{border:1px solid #ccc;padding:2px 6px;
text-align:right}th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
tr.sig td{background:#fdecea;font-weight:600}img{max-width:100%;border:1px solid #eee;margin:.5em 0}
.note{color:#555;font-size:.9em}code{background:#f5f5f5;padding:0 3px}
"""


def _frames(axes: pd.DataFrame) -> str:
    """Which reference frame(s) the subjects' axis angles are in (axes.csv ``frame``)."""
    if "frame" not in axes.columns:
        return "model (the frame each model was built in)"
    d = axes.drop_duplicates("subject")
    per = d.groupby(d["frame"].fillna("model"))["subject"].apply(list)
    if len(per) == 1:
        return f"{per.index[0]} for every subject"
    return "; ".join(f"{f}: {', '.join(v)}" for f, v in per.items())


def html_report(res: StudyResults, title: Optional[str] = None) -> str:
    """The report as one HTML string (figures embedded)."""
    study = res.study
    st = study.section("statistics")
    title = title or study.section("report").get("title") or f"footms study: {study.name}"
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             f"<style>{_CSS}</style></head><body>", f"<h1>{html.escape(title)}</h1>"]
    desc = study.data.get("description") or ""
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    parts.append(f"<p>{html.escape(desc)}</p><p class='note'>footms {__version__}; study file "
                 f"<code>{html.escape(str(study.path))}</code>; subjects in <code>{html.escape(str(study.subjects_dir))}"
                 f"</code>; generated {when}. Method: van den Heuvel (2023). Group comparison: Mann-Whitney U "
                 f"({html.escape(str(st.get('alternative', 'two-sided')))}, {html.escape(str(st.get('method', 'exact')))}"
                 f" p), significant when p &lt; {st.get('alpha', 0.05)} (highlighted).</p>")
    parts.append("<h2>Subjects</h2>" + _table(res.subjects))
    parts.append("<h2>Joint axis orientations</h2>")
    if len(res.axes_stats):
        cols = ["joint", "plane", "group", "n_reference", "median_reference", "iqr_reference", "n_group",
                "median_group", "iqr_group", "difference", "U", "p", "significant"]
        parts.append("<p>Angles (deg) of the axis projections on the anatomical planes: frontal and sagittal "
                     "= angle with the ground, transverse = angle with the mediolateral axis, anticlockwise "
                     "positive (a left foot mirrored to a right one). Reference frame (<code>axes.frame</code>): "
                     + html.escape(_frames(res.axes)) + ".</p>")
        if res.axes_stats["p"].isna().all():
            parts.append("<p class='note'>No group test: group tests need &gt;= 2 subjects per group. The "
                         "table compares the groups descriptively (median_group - median_reference).</p>")
        parts.append(_table(res.axes_stats[cols], significant=True))
        for k in ("axes_planes", "axes_boxes"):
            if k in res.figures:
                parts.append(_img(res.figures[k]))
        wide = res.axes.pivot_table(index=["subject", "group"], columns="joint",
                                    values=["transverse_deg", "frontal_deg", "sagittal_deg"]).round(2)
        wide.columns = [f"{j} {p.replace('_deg', '')}" for p, j in wide.columns]
        parts.append("<h3>Per subject</h3>" + _table(wide.reset_index(), digits=2))
    parts.append("<h2>Normalized moment arms</h2>")
    if len(res.moment_arm_stats):
        parts.append("<p>Moment arm at the neutral angle divided by tibia length (knee - malleoli markers).</p>")
        parts.append(_table(res.moment_arm_stats, significant=True))
        for k, p in res.figures.items():
            if k.startswith("moment_arms_"):
                parts.append(_img(p))
    else:
        parts.append("<p><em>not available yet</em></p>")
    for name, head in (("ik", "Gait: foot joint angles"), ("id", "Gait: foot joint moments"),
                       ("so", "Gait: muscle activations")):
        key = f"{name}_curves"
        if key in res.figures:
            n = {sid for v in res.curves[name].values() for sid, _, _ in v}
            parts.append(f"<h2>{head}</h2><p>One stride (Zeni et al. 2008 heel strikes), time-normalized, "
                         f"averaged over each subject's trials ({len(n)} subjects; thin: subjects, thick: group "
                         "mean).</p>" + _img(res.figures[key]))
    if len(res.pgrf_methods):
        cols = [c for c in res.pgrf_methods.columns if c not in ("force_error", "moment_error")]
        parts.append("<h2>Partial ground reaction forces</h2><p>The method that gave each trial's segment loads "
                     "(<code>pgrf.method</code>; auto: pressure with a pressure recording, else the contact split "
                     "on the model's bone meshes, else kinematic) and each segment's share of the normal impulse "
                     "(%).</p>" + _table(res.pgrf_methods[cols], digits=1))
    if len(res.marker_errors):
        parts.append("<h2>Foot marker errors</h2>")
        t = res.marker_errors.pivot_table(index="marker", columns="group", values="rms_mm", aggfunc="mean").round(2)
        parts.append("<p>RMS IK marker error (mm) per AFM foot marker, group means.</p>"
                     + _table(t.reset_index(), digits=2))
        if "marker_errors" in res.figures:
            parts.append(_img(res.figures["marker_errors"]))
    if len(res.gm26_rom):
        n = int(res.gm26_rom["subjects"].iloc[0])
        parts.append("<h2>gm26 foot: range of motion over stance (seed 000)</h2><p>The 26-bone foot's coordinates "
                     "from IK with the kinematic rhythms, relative to heel strike, resampled every 0.5 % of stance, "
                     f"mean over each subject's trials; over {n} subject(s): mean, largest and smallest RoM (deg), "
                     "largest and smallest angle (deg) and COV25 (% of stance where the SD over subjects / mean RoM "
                     "&lt; 0.25; needs &gt;= 2 subjects).</p>" + _table(res.gm26_rom, digits=2))
        if "gm26_rom" in res.figures:
            parts.append(_img(res.figures["gm26_rom"]))
    if len(res.shock):
        parts.append("<h2>Forward simulation under scaled gravity (seed 004)</h2><p>Stance from heel strike on "
                     "each subject's foot-leg model (plantar contact elements under the heel, MT1-5 heads and "
                     "hallux; joint resistances; the other limb held), simulated at each gravity level. Shock "
                     "transmission: each joint's peak reaction force as % of the floor's peak force, mean and SD "
                     "over the subjects of a group.</p>" + _table(res.shock, digits=1))
        if len(res.stance_calibration):
            parts.append("<p>Calibration at gravity 1.0 to each subject's IK from heel strike: fit RMS of the joint "
                         "angle before and after the fit (deg) and the fitted joint-resistance stiffness (N·m/rad) "
                         "and damping (N·m·s/rad), bounded to 0.2-5 x their starting values (a value at a bound "
                         "means the passive joint cannot follow the target closer).</p>"
                         + _table(res.stance_calibration, digits=2))
        for k in ("gravity_shock", "gravity_angles", "gravity_torques", "gravity_reactions"):
            if k in res.figures:
                parts.append(_img(res.figures[k]))
    if res.notes:
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in res.notes) + "</ul>")
    parts.append("<h2>Files</h2><ul>" + "".join(
        f"<li>{html.escape(k)}: <code>{html.escape(os.path.relpath(p, res.out_dir))}</code></li>"
        for k, p in {**res.tables, **res.figures}.items()) + "</ul>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(res: StudyResults, path: Optional[Path] = None) -> Path:
    """Write ``report.html`` (default ``<study out dir>/report.html``, or the study's ``report.out``)."""
    rep = res.study.section("report")
    if path is None:
        if rep.get("out"):
            p = Path(rep["out"])
            path = p if p.is_absolute() else res.study.path.parent / p
        else:
            path = res.out_dir / "report.html"
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, html_report(res))
    return path


def summary_lines(res: StudyResults, study: Study, seconds: float, report: Path) -> list[str]:
    """``footms study``'s closing lines: subjects, significant axis differences, notes, the report's path."""
    sig = res.axes_stats[res.axes_stats["significant"]] if len(res.axes_stats) else res.axes_stats
    lines = [f"study {study.name}: {len(study.subjects)} subjects, {len(sig)} significant axis difference(s)"
             + (f": {', '.join(sig['quantity'])}" if len(sig) else "") + f" ({seconds:.1f} s)"]
    return lines + [f"  note: {n}" for n in res.notes] + [f"report: {report}"]
