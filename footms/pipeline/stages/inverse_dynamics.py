"""Stage ``id``: inverse dynamics of each walking trial on the scaled model (thesis 2.5.3, Appendix D).

:func:`footms.analyses.inverse_dynamics.inverse_dynamics` of the trial's IK motion with the pgrf
stage's partial loads when pgrf is part of the run, else the trial's GRF low-passed at
``id.grf_cutoff_hz`` (:mod:`footms.pipeline.loads`): ``<stem>_id.sto`` (OpenSim's columns,
N·m / N) and ``id_stride_mean.csv`` (generalized forces per kg over the first full stride,
averaged over the trials).
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Optional

import numpy as np

from footms.analyses.inverse_dynamics import inverse_dynamics
from footms.io.errors import FootmsInputError
from footms.io.setup_xml import IDSetup, read_id_setup
from footms.io.trials import read_loads
from footms.pipeline.loads import grf_inputs, stage_loads
from footms.pipeline.stage import StageOutput
from footms.pipeline.strides import trial_stride_curve, walking_markers, write_stride_mean

if TYPE_CHECKING:  # annotations only: a command does not import the subject pipeline's context
    from footms.pipeline.context import StageContext

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "id_trial", "id_command", "id_model_spec", "motion_gate_limits"]

IMPLEMENTATION = "footms.analyses.inverse_dynamics.inverse_dynamics"


def applicable(ctx: StageContext) -> Optional[str]:
    """Needs walking trials."""
    return None if ctx.subject.trial_files("walking") else "no walking trials (subject.yaml trials.walking)"


def inputs(ctx: StageContext) -> list[Path]:
    """The scaled model and per trial its IK motion and loads."""
    return [ctx.model_path("scale")] + grf_inputs(ctx, "id")


def id_trial(model, motion, loads, data, settings: dict, start: Optional[float] = None, end: Optional[float] = None):
    """ID of one trial: the stage's step, also used by ``footms foot-so``.

    Parameters
    ----------
    model : Model
    motion : path or Table
        Coordinates (the IK motion).
    loads, data : ExternalLoads or None, Table or None
        The external loads and their data (ground, N, m, N·m).
    settings : dict
        ``lowpass_cutoff_frequency_for_coordinates`` (Hz, negative: none) of the ``id`` section.
    start, end : float, optional
        s.

    Returns
    -------
    footms.analyses.inverse_dynamics.IDResult
        Generalized forces, N·m / N.
    """
    return inverse_dynamics(model, motion, external_loads=loads, loads_data=data,
                            cutoff=settings["lowpass_cutoff_frequency_for_coordinates"], start=start, end=end,
                            **motion_gate_limits(settings))


def motion_gate_limits(settings: Mapping) -> dict:
    """The ``motion_units`` / ``load_units`` limits of ID and SO from an ``id`` / ``so`` section
    (``max_coordinate_excess_deg``, ``max_load_point_distance_m``; null: off; not given: the default)."""
    out = {}
    if "max_coordinate_excess_deg" in settings:
        v = settings["max_coordinate_excess_deg"]
        out["max_coordinate_excess"] = None if v is None else math.radians(float(v))
    if "max_load_point_distance_m" in settings:
        v = settings["max_load_point_distance_m"]
        out["max_load_point_distance"] = None if v is None else float(v)
    return out


def run(ctx: StageContext, out: Path) -> StageOutput:
    """ID of every walking trial into ``out``."""
    cfg = ctx.section("id")
    model = ctx.read_model(ctx.model_path("scale"))
    curves, labels, n, used = [], None, 0, set()
    for wt in ctx.walking_trials():
        loads, data, src = stage_loads(ctx, "id", wt, model, (cfg["grf_cutoff_hz"], cfg["grf_filter_order"]))
        used.add(src)
        tr = cfg.get("time_range") or (None, None)
        res = id_trial(model, ctx.stage_dir("ik") / f"{wt.stem}_ik.mot", loads, data, cfg, tr[0], tr[1])
        res.write(out / f"{wt.stem}_id.sto")
        labels = res.labels
        n += 1
        curve = trial_stride_curve(ctx, walking_markers(wt), res.time, res.forces if hasattr(res, "forces") else
                                   np.column_stack([res.column(lab) for lab in res.labels]), wt=wt)
        if curve is not None:
            curves.append(curve / ctx.body_mass())
    if labels is not None:
        write_stride_mean(out / "id_stride_mean.csv", curves, ["stride_pct"] + [f"{lab}_per_kg" for lab in labels])
    return StageOutput(f"{n} trial(s), {len(curves)} stride(s), loads: {'+'.join(sorted(used)) or 'none'}")


def id_command(model, motion: Optional[str], *, setup: Optional[str] = None, external_loads: Optional[str] = None,
               mapping: Optional[str] = None, cutoff: Optional[float] = None, start: Optional[float] = None,
               end: Optional[float] = None, out: Optional[str] = None, gates: Optional[Mapping] = None) -> list[str]:
    """``footms id``: OpenSim's InverseDynamicsTool on files; writes the .sto, returns the console line.

    Parameters
    ----------
    model : Model
    motion : str, optional
        Coordinates (.mot/.sto; default: the setup's ``coordinates_file``).
    setup : str, optional
        InverseDynamicsTool setup XML (the other arguments override it).
    external_loads : str, optional
        ExternalLoads XML or the trial's .c3d (default: the setup's).
    mapping : str, optional
        C3D lab-to-model axes and marker renaming YAML.
    cutoff : float, optional
        Coordinate low-pass, Hz (negative: none; default: the setup's, else none).
    start, end : float, optional
        Time range, s (default: the setup's).
    out : str, optional
        Output .sto (default: the setup's results file, else ``<motion>_id.sto``).
    gates : mapping, optional
        Plausibility-gate limits of :func:`footms.analyses.inverse_dynamics.inverse_dynamics`
        (``max_coordinate_excess`` rad, ``max_load_point_distance`` m).

    Raises
    ------
    FootmsInputError
        No motion, or bad input files.
    """
    cfg = read_id_setup(setup) if setup else IDSetup()
    motion = motion or (str(cfg.coordinates_file) if cfg.coordinates_file else None)
    if motion is None:
        raise FootmsInputError("give MOTION_FILE (or a --setup with <coordinates_file>)")
    loads = external_loads or (str(cfg.external_loads_file) if cfg.external_loads_file else None)
    fc = cfg.lowpass_cutoff_frequency_for_coordinates if cutoff is None else cutoff
    t0 = cfg.time_range[0] if start is None else start
    t1 = cfg.time_range[1] if end is None else end
    out_path = Path(out) if out is not None else (cfg.output_path if setup and cfg.output_path is not None
                                                  else Path(f"{Path(motion).stem}_id.sto"))
    tic = time.perf_counter()
    ext, data = (read_loads(loads, mapping) if loads else (None, None))
    nloads = sum(f.enabled for f in ext.forces) if ext is not None else 0
    res = inverse_dynamics(model, motion, external_loads=ext, loads_data=data, cutoff=fc, start=t0, end=t1,
                           forces_to_exclude=cfg.forces_to_exclude or ("muscles",), **dict(gates or {}))
    seconds = time.perf_counter() - tic
    out_path.parent.mkdir(parents=True, exist_ok=True)
    res.write(out_path)
    filt = f"{fc:g} Hz low-pass" if fc >= 0 else "no filter"
    return [f"ID: {res.time.shape[0]} frames {res.time[0]:.4f}-{res.time[-1]:.4f} s, {len(res.labels)} coordinates, "
            f"{nloads} external force(s), {filt}, {seconds:.2f} s; wrote {out_path}"]


def id_model_spec(model_file: Optional[str], setup: Optional[str]) -> Optional[str]:
    """The model of ``footms id``: MODEL_FILE, else the setup's ``model_file``."""
    if model_file:
        return model_file
    cfg = read_id_setup(setup) if setup else IDSetup()
    return str(cfg.model_file) if cfg.model_file else None
