"""Stage ``moment-arms``: the extrinsic foot muscles' moment arms about the hindfoot joints, normalized
by tibia length (thesis 2.5.2, Figures 3.3-3.5).

:func:`footms.analyses.structural.normalized_moment_arms` over each joint's range (others at
default) on the torsion (else attach) model; tibia length (``moment_arms.tibia_length``) from the
tibia and fibula meshes when subject.yaml lists a whole tibia (:func:`footms.foot.shank.shank_measures`),
else the static trial's knee and malleoli markers (:func:`footms.analyses.structural.tibia_length`). Writes ``moment_arms.csv`` (curves, m
and normalized), ``moment_arms_summary.csv`` and ``moment_arms_<joint>.png``.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Optional, Sequence

from footms.analyses.structural import normalized_moment_arms, plot_normalized_moment_arms, tibia_length
from footms.foot.segments import side_suffix
from footms.io.errors import FootmsInputError
from footms.io.tables import write_table
from footms.leg.attach import foot_muscles
from footms.leg.muscle_points import EXTRINSIC_FOOT_MUSCLES
from footms.model import Model
from footms.pipeline.stage import StageOutput
from footms.pipeline.stages.axes import stage_model

if TYPE_CHECKING:  # annotations only: a command does not import the subject pipeline's context
    from footms.pipeline.context import StageContext

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "stage_muscles", "subject_tibia_length"]

IMPLEMENTATION = "footms.analyses.structural.normalized_moment_arms"


def inputs(ctx: StageContext) -> list[Path]:
    """The model (torsion or attach stage), the static trial and the tibia and fibula meshes."""
    st = ctx.static_file()
    path = ctx.option("model") or ctx.chosen_model_path("moment-arms")
    shank = [b.path for k in ("tibia", "fibula") for b in ctx.subject.bones.get(k, [])]
    return ([Path(path)] if path is not None else []) + ([st] if st is not None else []) + shank


def applicable(ctx: StageContext) -> Optional[str]:
    """Always applies (without a static trial the tibia length comes from the model)."""
    return None


def stage_muscles(model: Model, side: str, stems: Sequence[str]) -> list[str]:
    """The muscles of the ``moment_arms.muscles`` setting (stems, the side suffix added) in ``model``.

    With the default setting (Gait2392's Table 2.3 names) on a model attached to another generic leg
    (Rajagopal2016: ``tibant_r`` ...), that model's foot muscles
    (:func:`footms.leg.attach.foot_muscles`); otherwise a muscle the model lacks stops the stage.
    """
    sfx = side_suffix(side)
    wanted = [m + sfx for m in stems]
    missing = [m for m in wanted if m not in model.muscles]
    if not missing:
        return wanted
    if set(stems) == set(EXTRINSIC_FOOT_MUSCLES):
        return foot_muscles(model, side)
    raise FootmsInputError(
        f"moment_arms.muscles: model '{model.name}' has no muscle(s) {', '.join(missing)}; its foot muscles are "
        f"{', '.join(foot_muscles(model, side))}. Fix: name those (without the side suffix) in moment_arms.muscles.")


def subject_tibia_length(ctx: StageContext, model) -> tuple[float, str]:
    """(m, where it came from) of the tibia length (``moment_arms.tibia_length``: the shank bones,
    the static trial or the model).

    Raises
    ------
    FootmsInputError
        ``bones`` without a whole tibia mesh, ``static`` without a static trial.
    """
    how = ctx.section("moment_arms")["tibia_length"]
    sub = ctx.subject
    if how in ("auto", "bones"):
        sh = ctx.shank()
        if sh is not None and sh.tibia_length is not None:
            return float(sh.tibia_length), sh.tibia_length_how
        if how == "bones":
            why = "subject.yaml lists no tibia" if sh is None else sh.tibia_length_how
            raise FootmsInputError(f"{sub.yaml_path}: moment_arms.tibia_length is bones but {why}. Fix: add bones: "
                                   "{tibia: ..., fibula: ...} or set moment_arms.tibia_length: auto")
    trial = ctx.static_markers() if how in ("auto", "static") else None
    if how == "static" and trial is None:
        raise FootmsInputError(f"{sub.yaml_path}: moment_arms.tibia_length is static but there is no static trial. "
                               "Fix: add trials: {static: ...} or set moment_arms.tibia_length: auto")
    return tibia_length(model, sub.side, trial, ctx.torsion_names())


def run(ctx: StageContext, out: Path) -> StageOutput:
    """Sweep the ``moment_arms.joints`` and write the tables (and figures) into ``out``."""
    cfg = ctx.section("moment_arms")
    sub = ctx.subject
    model, _ = stage_model(ctx, "moment-arms")
    L, src = subject_tibia_length(ctx, model)
    muscles = stage_muscles(model, sub.side, cfg["muscles"])
    curves, summary = normalized_moment_arms(model, sub.side, L, joints=cfg["joints"], muscles=muscles,
                                             points=cfg["points"])
    summary.insert(0, "subject", ctx.subject_id)
    write_table(curves, out / "moment_arms.csv")
    write_table(summary, out / "moment_arms_summary.csv")
    if cfg["png"]:
        for jn in cfg["joints"]:
            if len(summary) and jn in set(summary["joint"]):
                plot_normalized_moment_arms(
                    curves, summary, jn, out / f"moment_arms_{jn}.png",
                    title=f"{ctx.subject_id}: normalized moment arms about the {jn} joint (tibia {L * 1e3:.0f} mm)")
    lines = [f"tibia length {L * 1e3:.1f} mm ({src})"]
    for jn, g in summary.groupby("joint", sort=False):
        lines.append(f"  {jn}: " + ", ".join(f"{m} {v:+.3f}" for m, v in zip(g["muscle"], g["neutral_normalized"])))
    return StageOutput(f"{len(summary)} moment arms, tibia length {L * 1e3:.1f} mm ({src})", lines,
                       {"curves": curves, "summary": summary, "tibia_length": L, "tibia_length_source": src})
