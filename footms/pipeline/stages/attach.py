"""Stage ``attach``: the personalized foot on the generic leg (thesis 2.3.4, 2.5.1).

:func:`attach_subject` builds the subject's foot and attaches it to the generic model
(:func:`footms.leg.attach.attach_foot`: bodies, the talocrural frame on the tibia, foot muscle
points on the personal bones, pre-scaled fibre/tendon lengths, AFM virtual markers); :func:`run`
writes ``<id>_attached.osim``, ``muscle_points.csv``, ``prescale.csv``, ``markers.csv``,
``attach.yaml`` and ``Geometry/`` (:func:`footms.leg.attach.write_attach_outputs`).

A gm26 subject (``foot.model: gm26``): the 26-bone foot on the leg (:func:`footms.leg.gm26_attach.attach_gm26`)
with the ``build_foot.gm26_markers`` protocol on the bones (the AFM shank markers too for ``afm``, when
``attach.afm_markers``); :func:`footms.leg.gm26_attach.write_gm26_attach_outputs` writes
``<id>_attached.osim``, ``<id>_constraints.yaml`` (arch rhythms and contacts for IK),
``<id>_attached_linearized.osim``, ``muscle_points.csv`` (with each point's bone), ``prescale.csv``,
``markers.csv``, ``attach.yaml`` and ``Geometry/``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np

from footms.foot.build import FootOptions, build_subject_foot
from footms.foot.gm26.markers import afm_points, protocol_markers
from footms.leg.attach import (AttachResult, attach_foot, default_mesh_folders, load_generic, proposed_afm_markers,
                               write_attach_outputs)
from footms.leg.gm26_attach import Gm26AttachResult, attach_gm26, write_gm26_attach_outputs
from footms.leg.muscle_points import TEMPLATE_FILE
from footms.pipeline.context import StageContext
from footms.pipeline.stages.build_foot import gm26_foot
from footms.pipeline.stage import StageOutput, foot_model
from footms.subject import Subject, load_subject

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "attach_subject", "attach_subject_gm26"]

IMPLEMENTATION = "footms.leg.attach.attach_foot"


def attach_subject(subject: Union[Subject, str, Path], generic=None, *, mesh_folders: Sequence = (),
                   propose: bool = True, foot_options: Optional[FootOptions] = None, **kwargs) -> AttachResult:
    """:func:`footms.leg.attach.attach_foot` for a subject (the foot built from its subject.yaml).

    Parameters
    ----------
    subject : Subject or path
        The subject (a folder is read with :func:`footms.subject.load_subject`).
    generic : Model, path or str, optional
        Generic model (default: the embedded Gait2392; any leg with Gait2392's foot, e.g.
        Rajagopal2016 with its wrapping).
    mesh_folders : sequence of path
        Extra folders searched for the generic meshes (before :func:`default_mesh_folders`).
    propose : bool
        Propose the AFM foot markers the landmark file lacks on the bone meshes.
    foot_options : FootOptions, optional
        Default: the subject's (:meth:`footms.subject.Subject.foot_options`).
    **kwargs
        Passed to :func:`footms.leg.attach.attach_foot` (``registration``, ``prescale``, ...).
    """
    sub = subject if isinstance(subject, Subject) else load_subject(subject)
    foot = build_subject_foot(sub, foot_options)
    gen = load_generic(generic)
    notes: list[str] = []
    proposals = proposed_afm_markers(sub, foot, notes) if propose else None
    res = attach_foot(foot, gen, proposals=proposals, mesh_folders=default_mesh_folders(sub, gen, mesh_folders),
                      source=str(sub.yaml_path), **kwargs)
    res.notes = notes + res.notes
    return res


def attach_subject_gm26(ctx: StageContext) -> Gm26AttachResult:
    """:func:`footms.leg.gm26_attach.attach_gm26` for the context's subject (``build_foot`` and ``attach``
    settings: marker protocol, registration, pre-scaling, limits)."""
    cfg, bf = ctx.section("attach"), ctx.section("build_foot")
    sub = ctx.subject
    foot = gm26_foot(ctx)
    protocol = ctx.option("gm26_markers") or bf["gm26_markers"]
    markers, notes = [], []
    if protocol != "none":
        pts, notes = afm_points(foot, sub.load_landmarks()) if protocol != "dense" else ({}, [])
        markers, more = protocol_markers(foot, protocol, pts)
        notes += more
    gen = load_generic(ctx.generic_model())
    res = attach_gm26(foot, gen, registration=cfg["registration"], prescale=cfg["prescale_muscles"],
                      markers=markers, shank_markers=protocol == "afm" and cfg["afm_markers"],
                      mesh_folders=default_mesh_folders(sub, gen, ctx.option("mesh_folders", ())),
                      source=str(sub.yaml_path), max_bone_distance=cfg["max_bone_distance_mm"] * 1e-3,
                      max_registration_residual=cfg["max_registration_residual_mm"] * 1e-3)
    res.notes = notes + res.notes
    return res


def _run_gm26(ctx: StageContext, out: Path) -> StageOutput:
    res = attach_subject_gm26(ctx)
    files = write_gm26_attach_outputs(res, out)
    foot, model = res.foot, res.model
    n_ind = len([c for c in model.independent_coordinate_names if c in foot.coordinate_names()])
    n_ind -= sum(h.hard for h in foot.heights)
    lines = [f"{foot.subject_id} ({foot.side}): {files['model']}",
             f"  26 bone bodies replace {res.generic_name}'s talus, calcn, toes; {len(foot.coordinate_names())} foot "
             f"coordinates, {n_ind} independent with the rhythms; talocrural joint on "
             f"{model.joint('talocrural' + foot.suffix).parent_body}"]
    bones = res.points_table()["bone"].value_counts()
    lines.append(f"  foot muscle path points: {len(res.points)} on {len(bones)} bones; see muscle_points.csv")
    if len(res.prescale):
        r = res.prescale["ratio"]
        lines.append(f"  pre-scaling ratio (new/generic muscle-tendon length): {r.min():.4f} .. {r.max():.4f}"
                     + ("" if ctx.section("attach")["prescale_muscles"] else " (not applied)"))
    lines.append(f"  markers: {len(res.markers)} on the foot bones, {len(res.shank_markers)} on the tibia")
    if "arch_fit" in files:
        f = files["arch_fit"]
        lines.append(f"  arch rhythms: {files['constraints'].name} (footms ik --constraints); as linearised "
                     f"couplers in {files['opensim_model'].name} (max error {np.degrees(f.max_coordinate_error):.2f} "
                     f"deg, height {1e3 * f.max_height_error:.2f} mm)")
    lines += [f"  note: {n}" for n in res.notes]
    return StageOutput(f"gm26 foot on {res.generic_name}: {len(res.points)} muscle points, {len(res.markers)} "
                       "foot markers", lines, res)


def inputs(ctx: StageContext) -> list[Path]:
    """The subject's foot inputs, the generic model and the muscle-point template."""
    return ctx.subject.input_files() + ctx.generic_files() + [Path(TEMPLATE_FILE)]


def applicable(ctx: StageContext) -> Optional[str]:
    """Always applies (five-segment or gm26 foot, :func:`footms.pipeline.stages.build_foot.foot_model`)."""
    return None


def run(ctx: StageContext, out: Path) -> StageOutput:
    """Attach the foot (``attach`` settings) and write the outputs into ``out``."""
    if foot_model(ctx) == "gm26":
        return _run_gm26(ctx, out)
    cfg = ctx.section("attach")
    res = attach_subject(ctx.subject, ctx.generic_model(), mesh_folders=ctx.option("mesh_folders", ()),
                         propose=cfg["propose_afm"] and cfg["afm_markers"], foot_options=ctx.foot_options(),
                         registration=cfg["registration"], prescale=cfg["prescale_muscles"],
                         markers=cfg["afm_markers"],
                         max_registration_residual=cfg["max_registration_residual_mm"] * 1e-3,
                         max_bone_distance=cfg["max_bone_distance_mm"] * 1e-3)
    files = write_attach_outputs(res, out)
    foot = res.foot
    lines = [f"{foot.subject_id} ({foot.side}): {files['model']}",
             f"  bodies: {', '.join(s.body for s in foot.segments.values())} (replace {res.generic_name}'s talus, "
             "calcn, toes)"]
    counts = res.points_table()["method"].value_counts().to_dict()
    lines.append(f"  foot muscle path points: {len(res.points)} ("
                 + ", ".join(f"{v} by {k}" for k, v in counts.items()) + "); see muscle_points.csv")
    if len(res.prescale):
        r = res.prescale["ratio"]
        lines.append(f"  pre-scaling ratio (new/generic muscle-tendon length): {r.min():.4f} .. {r.max():.4f}"
                     + ("" if cfg["prescale_muscles"] else " (not applied)"))
    lines.append(f"  AFM virtual markers: {len(res.markers)}")
    lines += [f"  note: {n}" for n in res.notes]
    return StageOutput(f"{len(res.points)} muscle points, {len(res.markers)} AFM markers", lines, res)
