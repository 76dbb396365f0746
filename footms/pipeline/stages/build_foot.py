"""Stage ``build-foot``: the foot of a subject, five-segment (thesis 2.3.1-2.3.3) or gm26 (seed 000).

Five-segment: writes ``foot.yaml``, ``foot_report.csv``, ``foot.png``, ``Geometry/`` and ``foot.osim``
(:func:`footms.foot.report.write_foot_outputs`) from the subject's meshes and landmarks with the
``build_foot`` options (a value in subject.yaml wins; ``footms build-foot --inertia`` wins over both).

gm26 (``build_foot.model: gm26``, subject.yaml ``foot: {model: gm26}`` or ``footms build-foot --model
gm26``): the 26-bone Glasgow-Maastricht foot with its rhythms (:func:`footms.foot.gm26.template.subject_gm26`:
from the subject's bones, or by template scaling with subject.yaml ``foot.template``);
writes ``gm26.osim``, ``gm26_linearized.osim``, ``gm26_constraints.yaml``, ``gm26.yaml``,
``gm26_joints.csv`` and ``Geometry/`` (:func:`footms.foot.gm26.export.write_gm26_outputs`), with the
``build_foot.gm26_markers`` protocol on the bones.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from footms.foot.build import build_subject_foot
from footms.foot.gm26.build import gm26_options
from footms.foot.gm26.template import subject_gm26
from footms.foot.gm26.export import write_gm26_outputs
from footms.foot.gm26.markers import afm_points, protocol_markers
from footms.foot.report import write_foot_outputs
from footms.pipeline.context import StageContext
from footms.pipeline.stage import StageOutput, foot_model
from footms.subject import load_subject

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "foot_model", "GM26_FIVE_SEGMENT_ONLY", "gm26_foot"]

IMPLEMENTATION = "footms.foot.build.build_subject_foot"
#: why the stages of the five-segment foot's joints (axes, moment-arms) skip a gm26 subject
GM26_FIVE_SEGMENT_ONLY = ("the subject's foot is the 26-bone gm26 foot (foot.model): this stage reports the five-segment "
                          "foot's joint axes (talocrural, subtalar, Chopart, Lisfranc, MTP); `foot.model: five_segment` "
                          "runs it")


def inputs(ctx: StageContext) -> list[Path]:
    """subject.yaml, landmarks, meshes (:meth:`footms.subject.Subject.input_files`), and the kinematics
    file of ``axes.functional`` when a joint uses its functional axis."""
    fun = ctx.section("axes").get("functional")
    extra = [ctx.subject.resolve(fun)] if fun and ctx.subject.functional_axes is not None else []
    return ctx.subject.input_files() + extra


def applicable(ctx: StageContext) -> Optional[str]:
    """Always applies (subject.yaml requires meshes and landmarks)."""
    return None


def gm26_foot(ctx: StageContext):
    """The subject's gm26 foot (:func:`footms.foot.gm26.template.subject_gm26`: its own bones, or its
    ``foot.template`` subject warped onto it), with the stage's five-segment options."""
    sub = ctx.subject
    tpl = load_subject(sub.gm26_template) if sub.gm26_template is not None else None
    return subject_gm26(sub, gm26_options(sub, foot=ctx.foot_options()), tpl)


def _run_gm26(ctx: StageContext, out: Path) -> StageOutput:
    cfg = ctx.section("build_foot")
    protocol = ctx.option("gm26_markers") or cfg["gm26_markers"]
    root = ctx.option("gm26_root") or cfg["gm26_root"]
    foot = gm26_foot(ctx)
    markers, notes = [], []
    if protocol != "none":
        pts, notes = afm_points(foot, ctx.subject.load_landmarks()) if protocol != "dense" else ({}, [])
        markers, more = protocol_markers(foot, protocol, pts)
        notes += more
    res = write_gm26_outputs(foot, out, markers=markers, root=root)
    model = res["model_data"]
    n_ind = len(model.independent_coordinate_names) - sum(h.hard for h in foot.heights)
    lines = [f"{ctx.subject_id} ({foot.side}): 26-bone foot (gm26) written to {out}",
             f"  {len(foot.bones)} bones, {len(foot.joints)} joints; gm26.osim ({root} root): "
             f"{len(model.coordinates)} coordinates, {n_ind} independent with the rhythms "
             f"({', '.join(foot.rhythms.enabled())})"]
    for j in foot.joints.values():
        c = j.centre_model
        lines.append(f"  {j.name:16s} {j.type:9s} centre [{c[0]:+.4f} {c[1]:+.4f} {c[2]:+.4f}] m  "
                     f"{j.method.split(';')[0]}")
    if markers:
        lines.append(f"  {len(markers)} {protocol} markers on the bones")
    if "arch_fit" in res:
        f = res["arch_fit"]
        lines.append(f"  arch rhythms as couplers linearised at neutral (gm26_linearized.osim, for OpenSim): error "
                     f"over {f.samples} poses within {f.spread:.0%} of each range: max "
                     f"{np.degrees(f.max_coordinate_error):.2f} deg, RMS {np.degrees(f.rms_coordinate_error):.2f} deg, "
                     f"height {1e3 * f.max_height_error:.2f} mm")
    lines += [f"  note: {n}" for n in foot.notes + notes]
    return StageOutput(f"gm26 foot of {ctx.subject_id} ({foot.side})", lines, foot)


def run(ctx: StageContext, out: Path) -> StageOutput:
    """Build the foot (five-segment or gm26, :func:`foot_model`) and write its outputs into ``out``."""
    if foot_model(ctx) == "gm26":
        return _run_gm26(ctx, out)
    cfg = ctx.section("build_foot")
    foot = build_subject_foot(ctx.subject, ctx.foot_options())
    res = write_foot_outputs(foot, out, png=cfg["png"], osim=cfg["osim"], root=ctx.cohort)
    notes = "; ".join(str(s) for s in res.get("skipped", []))
    lines = [f"{ctx.subject_id} ({foot.side}): foot written to {out}"]
    for j in foot.joints.values():
        a, c = j.axis_model, j.jrc_model
        lines.append(f"  {j.joint_name:14s} JRC [{c[0]:+.4f} {c[1]:+.4f} {c[2]:+.4f}] m"
                     f"  axis [{a[0]:+.3f} {a[1]:+.3f} {a[2]:+.3f}]  (+ = {j.positive})")
    lines += [f"  note: {n}" for n in foot.notes] + [f"  skipped {s}" for s in res["skipped"]]
    return StageOutput(f"foot of {ctx.subject_id} ({foot.side})" + (f"; {notes}" if notes else ""), lines, foot)
