"""Stage ``simulate``: seed 004's stance under scaled gravity on the subject's foot-leg model.

:func:`footms.analyses.gravity_study.run_stance_study` on the torsion (else attach) stage's model:
the plantar contact elements placed on the subject's bones, a joint resistance on every free joint
of the stance leg, the stance from heel strike simulated at every ``stance.gravity_levels``
level; with ``stance.calibrate`` the stiffness and damping of ``stance.calibrate_joints`` are
first fitted at gravity 1.0 to the subject's IK from heel strike (the ik stage's motion of the
first walking trial, heel strike where the scanned foot's vertical force rises through
``stance.threshold_N``; the stage's config section is ``stance``). Writes ``stance_angles.csv`` (deg), ``stance_torques.csv`` (N·m),
``stance_reactions.csv`` (N), ``stance_shock_transmission.csv``, ``stance_calibration.csv`` and
the three signature figures (:func:`footms.analyses.gravity_study.write_stance_study`).
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Optional

import numpy as np

from footms.analyses.simulate import run_simulate_files
from footms.analyses.gravity_study import (run_stance_study, stance_settings_from_mapping, stance_target,
                                           write_stance_study)
from footms.engine.forward import SimulationError
from footms.foot.build import build_subject_foot
from footms.io.errors import FootmsInputError
from footms.analyses.trial_loads import read_trial_loads
from footms.io.storage import read_storage
from footms.pipeline.context import StageContext
from footms.pipeline.stage import StageOutput

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "simulate_command", "SETTINGS_KEYS"]

IMPLEMENTATION = "footms.analyses.gravity_study.run_stance_study"

#: config keys that are the stage's own, not StanceSettings'
SETTINGS_KEYS = ("threshold_N", "calibration_scheme")


def applicable(ctx: StageContext) -> Optional[str]:
    """Always applies (calibration needs the ik stage and a walking trial)."""
    return None


def _calibration_files(ctx: StageContext) -> Optional[list[Path]]:
    trials = ctx.walking_trials()
    if not trials:
        return None
    wt = trials[0]
    return [ctx.stage_dir("ik") / f"{wt.stem}_ik.mot"] + list(wt.files())


def inputs(ctx: StageContext) -> list[Path]:
    """The model it simulates, the subject's bones (contact elements), and with calibration the
    first walking trial's IK motion and force data."""
    files = [ctx.chosen_model_path("simulate")] + ctx.subject.input_files()
    if ctx.section("simulate").get("calibrate"):  # the ``stance`` section
        cf = _calibration_files(ctx)
        if cf is None:
            raise FootmsInputError(f"{ctx.subject.yaml_path}: simulate.calibrate needs a walking trial "
                                   "(its IK from heel strike is the target)")
        files += [p for p in cf if p is not None]
    return files


def _target(ctx: StageContext, model, st, threshold: float):
    """(time from heel strike, {coordinate: rad}) of the first walking trial's IK."""
    wt = ctx.walking_trials()[0]
    ik = ctx.stage_dir("ik") / f"{wt.stem}_ik.mot"
    if not ik.is_file():
        raise FootmsInputError(f"{ik}: simulate.calibrate needs the ik stage's motion of {wt.stem} "
                               "(run the ik stage first, or set simulate.calibrate: false)")
    mot = read_storage(ik)
    s = ctx.subject.side
    sfx = "_r" if s.startswith("r") else "_l"
    loads, tab = read_trial_loads(wt, model, s)
    if loads is None or tab is None:
        raise FootmsInputError(f"{wt.markers}: simulate.calibrate needs the trial's ground reaction force")
    force = next((f for f in loads.forces if f.applied_to_body == f"calcaneus{sfx}"), None)
    if force is None:
        raise FootmsInputError(f"{wt.markers}: no force on calcaneus{sfx} (the scanned foot) in its loads")
    fy = tab.column(f"{force.force_identifier}y")
    scale = np.pi / 180.0 if mot.in_degrees in (None, True) else 1.0
    coords = {f"{j}{sfx}" for j in st.calibrate_joints} | {f"{j}{sfx}" for j in st.joints}
    motion = {c: mot.column(c) * scale for c in mot.columns if c in coords and c in model.coordinate_names}
    t, tgt, hs = stance_target(mot.column("time"), motion, tab.column("time"), fy, st.duration,
                               st.report_interval, threshold)
    return (t, tgt), hs, wt.stem


def run(ctx: StageContext, out: Path) -> StageOutput:
    """The stance study of the subject into ``out``."""
    cfg = ctx.subst(ctx.section("simulate"))  # the ``stance`` section
    own = {k: cfg.pop(k) for k in SETTINGS_KEYS if k in cfg}
    where = "stance (config section of the simulate stage)"
    try:
        st = stance_settings_from_mapping(cfg, where)
    except ValueError as e:
        raise FootmsInputError(str(e)) from None
    model = ctx.read_model(ctx.chosen_model_path("simulate"))
    foot = build_subject_foot(ctx.subject, ctx.foot_options())
    target, lines = None, []
    if st.calibrate:
        target, hs, stem = _target(ctx, model, st, float(own.get("threshold_N", 20.0)))
        lines.append(f"  calibration target: {stem} IK from heel strike {hs:.3f} s, "
                     f"{', '.join(sorted(target[1]))}")
    try:
        res = run_stance_study(model, foot, st, target, scheme=own.get("calibration_scheme", "shooting"))
    except (ValueError, SimulationError) as e:  # bad settings for this model, or an unstable run
        raise FootmsInputError(f"{ctx.subject.yaml_path.parent.name}: simulate: {e}") from None
    paths = write_stance_study(res, out)
    sh = res.shock
    lines.append("  shock transmission (peak % of the floor peak): " + "; ".join(
        f"g x {r.gravity_scale:g}: ankle {r.ankle_pct_of_floor:.0f}, knee {r.knee_pct_of_floor:.0f}, "
        f"hip {r.hip_pct_of_floor:.0f}" for r in sh.itertuples()))
    if res.calibration is not None:
        lines.append("  calibration RMS (deg): " + ", ".join(
            f"{c} {np.degrees(v):.2f}" for c, v in res.calibration.rms.items()))
    lines += [f"  wrote {p}" for p in paths.values()]
    lines += [f"  note: {n}" for n in res.notes]
    return StageOutput(f"{len(res.levels)} gravity level(s), {st.duration:g} s"
                       + (", calibrated" if res.calibration is not None else ""), lines, res)


def simulate_command(model, config_file: str, out: str, *, gravity_scale: Optional[float] = None,
                     name: Optional[str] = None, compile: Optional[bool] = None) -> tuple[list[str], list[str]]:
    """``footms simulate MODEL --config simulate.yaml``: one forward simulation of a model file.

    Returns
    -------
    (list of str, list of str)
        The console lines and the warnings of the run.

    Raises
    ------
    FootmsInputError
        Bad config or model (the message names the file and the key).
    footms.engine.forward.SimulationError
        The run became unstable (time and element in the message).
    """
    out_path = Path(out)
    out_path.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result, paths = run_simulate_files(model, config_file, out_path,
                                           overrides={"gravity_scale": gravity_scale, "name": name,
                                                      "compile": compile})
    f = result.forward
    lines = [f"simulate: {model.name}, {f.time[0]:g}-{f.time[-1]:g} s, {len(f.time)} reports, "
             f"{len(f.free)} free / {len(f.locked)} locked / {len(f.prescribed)} prescribed coordinates, "
             f"gravity x {result.settings.gravity_scale:g}, {f.integrator} at accuracy {f.accuracy:g}: "
             f"integrated in {f.seconds:.3g} s"]
    lines += [f"wrote {p}" for p in paths.values()]
    return lines, [str(w.message) for w in caught]
