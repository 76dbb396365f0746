"""Stage ``axes``: joint axis orientations (projection angles on the three planes; thesis 2.5.2, Fig. 3.1).

Of the attached (and twisted) model (:func:`footms.analyses.structural.foot_joint_axes`) when the
attach stage is part of the run, else of the built foot (``foot.yaml``,
:func:`footms.study.stats.axis_table_from_foot_yaml`). Writes ``axes.csv`` (deg) and ``axes.png``.
``footms axes`` also draws the generic model's axes (option ``compare_generic``).

Options of the command (:attr:`StageContext.options`): ``frame`` (``model``, the default; ``foot``
or ``scan``, which need the foot's ``foot.yaml``: option ``foot_yaml``, else the build-foot output,
else the foot built now) and ``scan_orientation`` name the reference frame of the angles
(:mod:`footms.foot.angles`); ``functional`` (a kinematics YAML,
:func:`footms.analyses.functional_axes.read_kinematics`) adds ``functional_axes.csv`` and
``anatomical_vs_functional.csv`` (:func:`footms.analyses.structural.anatomical_vs_functional_subject`).
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Optional

import pandas as pd

from footms.analyses.structural import anatomical_vs_functional_subject, foot_joint_axes, plot_axes
from footms.foot.angles import foot_frames, frame_rotation
from footms.foot.build import build_subject_foot
from footms.io.tables import write_table
from footms.leg.attach import load_generic
from footms.pipeline.context import StageContext
from footms.pipeline.stages.build_foot import GM26_FIVE_SEGMENT_ONLY
from footms.pipeline.stage import StageOutput, foot_model
from footms.pipeline.stages.attach import attach_subject
from footms.plots.figures import plot_axes_planes
from footms.study.stats import axis_table_from_foot_yaml

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "stage_model", "subject_foot_frames", "structure_summary"]

IMPLEMENTATION = "footms.study.runner.axes"


def stage_model(ctx: StageContext, stage: str):
    """(model, source) a structural stage measures: the command's ``model`` option, else the
    upstream stage's model, else (a command run before attach) the foot attached now.

    Returns
    -------
    (Model, str)
        The model and where it came from.
    """
    path = ctx.option("model")
    path = Path(path) if path is not None else ctx.chosen_model_path(stage)
    if path is not None:
        return ctx.read_model(path), str(path)
    return (attach_subject(ctx.subject, ctx.generic_model()).model,
            "attached now (no attach/torsion output yet)")


def subject_foot_frames(ctx: StageContext) -> tuple[dict, str]:
    """The frames of the subject's built foot (:func:`footms.foot.angles.foot_frames`) and where they
    came from: the ``foot_yaml`` option, else the build-foot stage's ``foot.yaml``, else the foot
    built now from subject.yaml."""
    given = ctx.option("foot_yaml")
    cand = Path(given) if given is not None else ctx.stage_dir("build-foot") / "foot.yaml"
    if cand.is_file():
        return foot_frames(cand), str(cand)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return foot_frames(build_subject_foot(ctx.subject)), "the foot built now from subject.yaml"


def inputs(ctx: StageContext) -> list[Path]:
    """The model (torsion or attach stage), else the build-foot stage's foot.yaml; the command's
    kinematics file (option ``functional``) and foot.yaml (option ``foot_yaml``) when given."""
    extra = [Path(ctx.option(k)) for k in ("functional", "foot_yaml") if ctx.option(k) is not None]
    path = ctx.option("model") or ctx.chosen_model_path("axes")
    if path is not None:
        return [Path(path)] + extra
    if ctx.chosen.get("axes") == "build-foot":
        return [ctx.stage_dir("build-foot") / "foot.yaml"] + extra
    return extra


def applicable(ctx: StageContext) -> Optional[str]:
    """Applies to the five-segment foot; a gm26 subject (its foot is not on a leg yet) is skipped, saying so."""
    if foot_model(ctx) == "gm26":
        return GM26_FIVE_SEGMENT_ONLY
    return None


def run(ctx: StageContext, out: Path) -> StageOutput:
    """Write the axis table (and figure) of the model, or of the built foot, into ``out``."""
    cfg = ctx.section("axes")
    sid, side = ctx.subject_id, ctx.subject.side
    if ctx.chosen.get("axes") == "build-foot" and ctx.option("model") is None:
        table = axis_table_from_foot_yaml(ctx.stage_dir("build-foot") / "foot.yaml", joints=cfg["joints"],
                                          subject=sid, group=ctx.subject.group)
        write_table(table, out / "axes.csv")
        if cfg["png"]:
            plot_axes_planes(table, out / "axes.png", title=f"{sid}: joint axes")
        return StageOutput(f"{len(table)} joint axes of the foot", _lines(table, "foot.yaml"),
                           {"axes": table, "generic_axes": None, "model": "foot.yaml"})
    model, src = stage_model(ctx, "axes")
    frame, orient = ctx.axes_frame()
    R, frame_src, ff = None, "the model's talus frame", None
    if frame != "model":
        ff, frame_src = subject_foot_frames(ctx)
        R = frame_rotation(ff, frame, orient, str(ctx.subject.yaml_path))
    table = foot_joint_axes(model, side, None, frame, R)
    table = table[table["joint"].isin(cfg["joints"])].reset_index(drop=True)
    table.insert(0, "subject", sid)
    table.insert(1, "side", side)
    write_table(table, out / "axes.csv")
    tables, styles, generic = {sid: table}, None, None
    title = f"{sid} ({side}): joint axis orientations, deg"
    if ctx.option("compare_generic"):
        gen = load_generic(ctx.generic_model())
        name = f"{gen.name} (generic)"
        generic = tables[name] = foot_joint_axes(gen, side)  # the generic model has no scan: its own frame
        styles = {name: {"color": "0.5", "ls": "--", "lw": 1.2}}
        title += " (anticlockwise positive; left feet mirrored)"
    if cfg["png"]:
        plot_axes(tables, out / "axes.png", title=title, styles=styles)
    result = {"axes": table, "generic_axes": generic, "model": src,
              "frame": {"name": frame, "scan_orientation": orient, "from": frame_src}}
    lines = _lines(table, src, result["frame"])
    if ctx.option("functional") is not None:
        if ff is None:
            ff = subject_foot_frames(ctx)[0]
        fa, avf = anatomical_vs_functional_subject(ctx.subject, foot_joint_axes(model, side), ff,
                                                   ctx.option("functional"), frame, orient)
        write_table(pd.DataFrame([a.row() for a in fa.values()]), out / "functional_axes.csv")
        write_table(avf, out / "anatomical_vs_functional.csv")
        result.update(functional=fa, anatomical_vs_functional=avf)
        lines.append("anatomical vs functional (angle between the axis lines, deg):")
        for _, r in avf.iterrows():
            lines.append(f"  {r['joint']:11s} {r['method']:13s} transverse {r['transverse_deg']:+6.1f} frontal "
                         f"{r['frontal_deg']:+6.1f} sagittal {r['sagittal_deg']:+6.1f}  to functional "
                         f"{r['to_functional_deg']:5.1f} (functional dispersion {r['functional_dispersion_deg']:.1f})")
    up = ctx.chosen.get("axes") or "given"
    return StageOutput(f"{len(table)} joint axes of the {up} model", lines, result)


def structure_summary(subject, axes: dict, moment_arms: Optional[dict] = None) -> dict:
    """``structure.yaml`` of ``footms axes``: the axes (deg) of the model and of the generic model,
    and the tibia length (m) the moment arms are normalized by.

    Parameters
    ----------
    subject : Subject
    axes : dict
        The axes stage's result (``axes``, ``generic_axes``, ``model``).
    moment_arms : dict, optional
        The moment-arms stage's result (``tibia_length``, ``tibia_length_source``).
    """
    def deg(t):
        return {r["joint"]: {"transverse": float(r["transverse_deg"]), "frontal": float(r["frontal_deg"]),
                             "sagittal": float(r["sagittal_deg"])} for _, r in t.iterrows()}

    out = {"subject": subject.id, "side": subject.side, "model": axes["model"]}
    fr = axes.get("frame")
    if fr is not None:
        out["axes_frame"] = {"name": fr["name"], "from": fr["from"],
                             **({"scan_orientation": fr["scan_orientation"]} if fr["name"] == "scan" else {})}
    out["axes_deg"] = deg(axes["axes"])
    if axes.get("generic_axes") is not None:
        out["generic_axes_deg"] = deg(axes["generic_axes"])
    if axes.get("functional") is not None:
        t = axes["anatomical_vs_functional"]
        out["functional_axes"] = {
            j: {"method": a.method, "dispersion_deg": float(a.dispersion_deg), "n_axes": int(a.n_axes),
                "to_functional_deg": {r["method"]: float(r["to_functional_deg"])
                                      for _, r in t[(t["joint"] == j) & (t["method"] != "functional")].iterrows()}}
            for j, a in axes["functional"].items()}
    if moment_arms is not None:
        out["tibia_length_m"] = float(moment_arms["tibia_length"])
        out["tibia_length_source"] = moment_arms["tibia_length_source"]
    return out


def _lines(table, src: str, frame: Optional[dict] = None) -> list[str]:
    lines = [f"model: {src}"]
    if frame is not None:
        lines.append(f"axis angles in the {frame['name']} frame ({frame['from']}; README 'Axis angles')")
    lines += [f"{'joint':11s} {'transverse':>10s} {'frontal':>8s} {'sagittal':>8s}   (deg, anticlockwise +)"]
    for _, r in table.iterrows():
        lines.append(f"{r['joint']:11s} {r['transverse_deg']:10.1f} {r['frontal_deg']:8.1f} {r['sagittal_deg']:8.1f}")
    return lines
