"""Stage ``ik``: inverse kinematics of each walking trial on the scaled model (thesis 2.5.3).

:func:`footms.analyses.ik.run_ik` with the ``ik`` settings (marker weights, coordinate tasks,
time range, gap filling; side placeholders replaced): ``<stem>_ik.mot`` (degrees, OpenSim's
format) and the marker errors per trial (:func:`footms.analyses.ik.write_ik_outputs`), and
``ik_stride_mean.csv``: the coordinates over the first full stride of each trial, averaged
(deg or m; :mod:`footms.pipeline.strides`).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Optional

import numpy as np

from footms.analyses.ik import run_ik, write_ik_outputs
from footms.engine import KinematicModel
from footms.io.errors import FootmsInputError
from footms.io.setup_xml import ik_setup_from_mapping, read_ik_setup
from footms.io.trials import load_trial
from footms.pipeline.stage import StageOutput
from footms.pipeline.strides import trial_stride_curve, write_stride_mean

if TYPE_CHECKING:  # annotations only: a command does not import the subject pipeline's context
    from footms.pipeline.context import StageContext

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "ik_trial", "ik_gate_limits", "ik_report_lines", "ik_setup_model"]

IMPLEMENTATION = "footms.analyses.ik.run_ik"


def applicable(ctx: StageContext) -> Optional[str]:
    """Needs walking trials."""
    return None if ctx.subject.trial_files("walking") else "no walking trials (subject.yaml trials.walking)"


def inputs(ctx: StageContext) -> list[Path]:
    """The scaled model and the trials' marker files (with ``gait.events: force_plate`` also their GRF)."""
    files = [ctx.model_path("scale")] + ctx.subject.trial_files("walking")
    if ctx.section("gait")["events"] == "force_plate":  # the stride curves then come from the GRF
        files += [f for wt in ctx.walking_trials() for f in wt.files() if f not in files]
    return files


def ik_trial(model, markers, setup=None, settings: Optional[dict] = None, kinematic_model=None):
    """IK of one trial: the stage's step, also used by ``footms foot-so``.

    Parameters
    ----------
    model : Model
    markers : MarkerTrial
        Marker trajectories (ground, m).
    setup : IKSetup, optional
        Marker weights, coordinate tasks, time range.
    settings : dict, optional
        The ``ik`` section (``on_missing_marker``, ``gap_fill``, the gate limits of
        :func:`ik_gate_limits`); None: as ``setup`` says.
    kinematic_model : KinematicModel, optional
        Reused between trials of one model.

    Returns
    -------
    footms.analyses.ik.IKResult
        Coordinates (rad, m) per frame and the marker errors (m).
    """
    if settings is None:
        return run_ik(model, markers, setup, kinematic_model=kinematic_model)
    gap = settings.get("gap_fill") or {}
    return run_ik(model, markers, setup, on_missing_marker=settings["on_missing_marker"],
                  gap_fill_frames=int(gap.get("max_frames", 0)), gap_fill_method=gap.get("method"),
                  kinematic_model=kinematic_model, **ik_gate_limits(settings))


def ik_gate_limits(settings: Mapping) -> dict:
    """The plausibility-gate limits of :func:`footms.analyses.ik.run_ik` from the ``ik`` section
    (``max_marker_rms_mm``, ``max_unconverged_percent``, ``max_marker_scale_ratio``; null: off, as
    ``inf``; a key not given: the gate's default)."""
    out = {}
    for key, arg, scale in (("max_marker_rms_mm", "max_marker_rms", 1e-3),
                            ("max_unconverged_percent", "max_unconverged_fraction", 1e-2),
                            ("max_marker_scale_ratio", "max_marker_scale_ratio", 1.0)):
        if key in settings:
            v = settings[key]
            out[arg] = math.inf if v is None else float(v) * scale
    return out


def run(ctx: StageContext, out: Path) -> StageOutput:
    """IK of every walking trial into ``out``."""
    cfg = ctx.subst(ctx.section("ik"))
    model = ctx.read_model(ctx.model_path("scale"))
    ikcfg = {k: cfg[k] for k in ("markers", "coordinates", "accuracy") if cfg.get(k) not in (None, {})}
    if cfg.get("time_range"):
        ikcfg["time_range"] = cfg["time_range"]
    setup = ik_setup_from_mapping(ikcfg, base=ctx.subject_dir, where="config: ik") if ikcfg else None
    km = KinematicModel(model)
    rms, curves = [], []
    for wt in ctx.walking_trials():
        loaded = load_trial(wt.markers)
        res = ik_trial(model, loaded.markers, setup, cfg, km)
        res.name = wt.markers.stem
        write_ik_outputs(out, res)
        rms.append(float(np.mean(res.marker_error_rms)))
        curve = trial_stride_curve(ctx, loaded, res.time, res.q, wt=wt)
        if curve is not None:
            curves.append(curve)
    rot = [model.coordinate(c).motion_type == "rotational" for c in model.coordinate_names]
    write_stride_mean(out / "ik_stride_mean.csv", curves, ["stride_pct"] + [
        f"{c}_{'deg' if r else 'm'}" for c, r in zip(model.coordinate_names, rot)], degrees=rot)
    return StageOutput(f"{len(rms)} trial(s), marker RMS {1e3 * np.mean(rms):.2f} mm, {len(curves)} stride(s)",
                       [], {"marker_rms": rms})


def ik_report_lines(result, paths: dict) -> list[str]:
    """``footms ik``'s console report: frames, speed, marker errors (mm) and the files written."""
    worst = int(result.marker_error_max.argmax())
    return [f"IK: {result.n_frames} frames {result.time[0]:g}-{result.time[-1]:g} s in "
            f"{result.seconds:.3g} s ({result.frames_per_second:.0f} frames/s); marker RMS error "
            f"mean {1e3 * result.marker_error_rms.mean():.2f} mm, max error "
            f"{1e3 * result.marker_error_max[worst]:.2f} mm ({result.max_error_marker[worst]} at "
            f"t = {result.time[worst]:g} s)"] + [f"wrote {p}" for p in paths.values()]


def ik_setup_model(setup_file) -> str:
    """The model an InverseKinematicsTool setup names (``footms ik --setup SETUP.xml`` alone).

    Raises
    ------
    FootmsInputError
        A bad setup, or one that names no ``<model_file>``.
    """
    named = read_ik_setup(setup_file).model_file
    if named is None:
        raise FootmsInputError(f"{setup_file} names no <model_file>; give MODEL_FILE and TRIAL_FILE")
    return str(named)
