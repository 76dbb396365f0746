"""Stage ``scale``: the generic body scaled to the subject, the personalized foot kept (thesis 2.5.1).

OpenSim's Scale Tool (:func:`footms.leg.scale.scale_subject`: measurements, mass, muscle lengths,
marker placement) on the torsion (else attach) model with the ``scale`` settings (side
placeholders ``{S}``/``{O}``/``{s}``/``{o}`` replaced) and the static trial. Writes
``<id>_scaled.osim`` and its tables (:func:`footms.leg.scale.write_scale_outputs`).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Optional

from footms.foot.gm26.markers import five_segment_markers_to_bones
from footms.foot.segments import side_suffix
from footms.io.yaml_io import read_yaml
from footms.leg.scale import read_marker_set, scale_setup_from_mapping, scale_subject, write_scale_outputs
from footms.pipeline.stage import StageOutput, foot_model

if TYPE_CHECKING:  # annotations only: a command does not import the subject pipeline's context
    from footms.pipeline.context import StageContext

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "scale_report_lines"]

IMPLEMENTATION = "footms.leg.scale.scale_subject"


#: the default MarkerPlacer coordinate tasks (five-segment foot)
FIVE_SEGMENT_HOLD = ("chopart_angle_{s}", "lisfranc_angle_{s}")
#: what a gm26 foot holds at 0 in the static pose instead (its Chopart joint's coordinates)
GM26_HOLD = tuple(f"{j}_{a}" for j in ("talonavicular", "calcaneocuboid") for a in ("flex", "add", "inv"))


def applicable(ctx: StageContext) -> Optional[str]:
    """Needs a static trial."""
    return None if ctx.static_file() is not None else "no static trial (subject.yaml trials.static)"


def inputs(ctx: StageContext) -> list[Path]:
    """The upstream model, the static trial and the marker set file (when given)."""
    ms = ctx.marker_set_file()
    gm26 = [ctx.stage_dir("build-foot") / "gm26.yaml"] if ms and foot_model(ctx) == "gm26" else []
    return [ctx.chosen_model_path("scale"), ctx.static_file()] + ([ms] if ms else []) + gm26


def run(ctx: StageContext, out: Path) -> StageOutput:
    """Scale the upstream model to the static trial; write ``<id>_scaled.osim`` into ``out``."""
    cfg = ctx.subst(ctx.section("scale"))
    sub = ctx.subject
    model = ctx.read_model(ctx.chosen_model_path("scale"))
    ms = ctx.marker_set_file()
    placer = cfg.get("placer")
    notes = []
    s = side_suffix(sub.side)
    five = set(FIVE_SEGMENT_HOLD) | {c.replace("_{s}", s) for c in FIVE_SEGMENT_HOLD}
    if foot_model(ctx) == "gm26" and placer and set(placer.get("coordinates") or {}) and \
            set(placer.get("coordinates") or {}) <= five:
        # the five-segment default (Chopart and Lisfranc held at 0): the gm26 foot holds its midfoot instead
        placer = {**placer, "coordinates": {c + s: {"weight": 1.0, "value": 0.0} for c in GM26_HOLD}}
        notes.append("  gm26 foot: the static pose holds " + ", ".join(c + s for c in GM26_HOLD) + " at 0 (weight 1) "
                     "instead of the five-segment Chopart and Lisfranc angles")
    mapping = {"name": sub.id, "mass": cfg.get("mass") or sub.body_mass, "scaler": cfg.get("scaler"),
               "placer": placer}
    for key in ("max_marker_rms_mm", "max_marker_scale_ratio"):  # plausibility gates (null: off)
        if key in cfg:
            mapping[key] = cfg[key]
    if cfg.get("exclude_bodies") is not None:
        mapping["exclude_bodies"] = cfg["exclude_bodies"]
    setup = scale_setup_from_mapping(mapping, base=ctx.subject_dir, where="config: scale")
    marker_set = read_marker_set(ms) if ms else None
    if marker_set and foot_model(ctx) == "gm26":  # a marker set made for the five-segment bodies
        doc = read_yaml(ctx.stage_dir("build-foot") / "gm26.yaml", "gm26.yaml of build-foot")
        marker_set, _ = five_segment_markers_to_bones(marker_set, doc, side_suffix(sub.side))
    res = scale_subject(setup, model=model, trial=ctx.static_markers(), mass=mapping["mass"],
                        marker_set=marker_set)
    write_scale_outputs(res, out / f"{sub.id}_scaled.osim")
    p = res.placement
    used = [m for m in res.measurements if m.used]
    return StageOutput(f"{len(used)} measurement(s), mass {res.mass_after:.2f} kg"
                       + (f"; static pose marker RMS {1e3 * p.rms:.2f} mm" if p is not None else ""), notes, res)


def scale_report_lines(result, written: dict) -> list[str]:
    """``footms scale``'s console report: each measurement's factor, excluded bodies, mass (kg), the
    static pose's marker errors (mm) and the files written."""
    lines = []
    for m in result.measurements:
        if m.used:
            lines.append(f"measurement {m.name}: factor {m.factor:.6f} ({len(m.pairs)} pair(s)) -> {', '.join(m.bodies)}")
        else:
            lines.append(f"measurement {m.name}: not used ({m.problem})")
    if result.excluded:
        lines.append("kept at factor 1: " + ", ".join(result.excluded))
    lines.append(f"mass: {result.mass_before:.4f} kg -> {result.mass_after:.4f} kg")
    p = result.placement
    if p is not None:
        lines.append(f"static pose at t = {p.time:g} s: marker error RMS {1000 * p.rms:.2f} mm, "
                     f"max {1000 * p.max:.2f} mm ({p.worst_marker}); moved {len(p.moved)} markers"
                     + (f"; deleted {len(p.deleted)} absent from the trial" if p.deleted else ""))
    return lines + [f"wrote {kind}: {path}" for kind, path in written.items()]
