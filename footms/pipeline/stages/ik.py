"""Stage ``ik``: inverse kinematics of each walking trial on the scaled model (thesis 2.5.3).

:func:`footms.analyses.ik.run_ik` with the ``ik`` settings (marker weights, coordinate tasks,
time range, gap filling; side placeholders replaced): ``<stem>_ik.mot`` (degrees, OpenSim's
format) and the marker errors per trial (:func:`footms.analyses.ik.write_ik_outputs`), and
``ik_stride_mean.csv``: the coordinates over the first full stride of each trial, averaged
(deg or m; :mod:`footms.pipeline.strides`).

A gm26 subject (``foot.model: gm26``): the frames are solved with the rhythms the .osim cannot carry
(``attach/<id>_constraints.yaml``: the arch heights, soft rhythms and the inter-tarsal non-penetration
penalty; the couplers are in the model), and ``gm26_rom_stance.csv`` holds the foot coordinates over
the first stance (heel strike to toe off) of each trial relative to heel strike, every 0.5 % of stance,
and their mean over the trials (seed 000; :mod:`footms.analyses.rom`).
"""
from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Optional

import numpy as np
import pandas as pd

from footms.util.gait_events import zeni_events
from footms.analyses.ik import run_ik, write_ik_outputs
from footms.analyses.rom import GM26_ROM_FILE, stance_curve, stance_grid, subject_mean
from footms.engine import KinematicModel
from footms.io.errors import FootmsInputError
from footms.io.rhythm_constraints import read_constraints
from footms.io.setup_xml import IKCoordinateTask, IKSetup, ik_setup_from_mapping, read_ik_setup
from footms.io.tables import write_table
from footms.io.trials import load_trial
from footms.pipeline.stage import StageOutput, foot_model
from footms.pipeline.strides import trial_stride_curve, write_stride_mean

if TYPE_CHECKING:  # annotations only: a command does not import the subject pipeline's context
    from footms.pipeline.context import StageContext

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "ik_trial", "ik_gate_limits", "ik_report_lines", "ik_setup_model",
           "gm26_constraints_file", "gm26_prior", "GM26_PRIOR_WEIGHT"]

#: weight (per rad^2; markers are normalised to 1 per m^2) of the neutral prior on the gm26 foot coordinates
GM26_PRIOR_WEIGHT = 1e-4

IMPLEMENTATION = "footms.analyses.ik.run_ik"


def applicable(ctx: StageContext) -> Optional[str]:
    """Needs walking trials."""
    return None if ctx.subject.trial_files("walking") else "no walking trials (subject.yaml trials.walking)"


def inputs(ctx: StageContext) -> list[Path]:
    """The scaled model and the trials' marker files (with ``gait.events: force_plate`` also their GRF)."""
    files = [ctx.model_path("scale")] + ctx.subject.trial_files("walking")
    if foot_model(ctx) == "gm26":
        files.append(gm26_constraints_file(ctx))
    if ctx.section("gait")["events"] == "force_plate":  # the stride curves then come from the GRF
        files += [f for wt in ctx.walking_trials() for f in wt.files() if f not in files]
    return files


def gm26_prior(model, setup, constraints, side: str, weight: float = None):
    """``setup`` (or a new one) with a weak coordinate task holding each independent gm26 foot coordinate
    at its neutral 0 (``weight`` per rad^2, default :data:`GM26_PRIOR_WEIGHT`; the config's
    ``ik.gm26_prior_weight``; 0: none), except the talocrural and subtalar angles, the arch
    rhythms' driven coordinates and coordinates the setup already has a task for; returns (setup, names).

    Lab marker sets observe few of the 26 bones (Gait2392's: heel, midfoot and toe markers): without this
    prior the unobserved coordinates drift from frame to frame to where the arch rhythms have no solution.
    Its weight is far below the markers' (normalised to 1 per m^2), so it only fixes what they leave free.
    """
    sfx = "_r" if side == "right" else "_l"
    out = copy.deepcopy(setup) if setup is not None else IKSetup(name="ik")
    have = {t.name for t in out.coordinate_tasks}
    driven = {h.dependent_coordinate for h in constraints.heights if h.hard}
    below = _foot_coordinates(model, sfx)
    foot = [n for n in model.independent_coordinate_names if n in below]
    held = [n for n in foot if n not in driven and n not in have
            and n not in (f"ankle_angle{sfx}", f"subtalar_angle{sfx}")]
    w = GM26_PRIOR_WEIGHT if weight is None else float(weight)
    if w <= 0:
        return out, []
    out.tasks = list(out.tasks) + [IKCoordinateTask(n, True, w, "manual_value", 0.0) for n in held]
    return out, held


def _foot_coordinates(model, sfx: str) -> set:
    """The coordinates of the joints from the tibia down: the talocrural joint and every joint below
    ``talus<sfx>`` (the 26 bones of a gm26 foot)."""
    bodies = {"talus" + sfx}
    out = set()
    for j in model.ordered_joints():
        if j.child_body == "talus" + sfx or j.parent_body in bodies:
            bodies.add(j.child_body)
            out.update(c.name for c in j.coordinates)
    return out


def gm26_constraints_file(ctx: StageContext) -> Path:
    """``attach/<id>_constraints.yaml``: the gm26 rhythms the attached .osim cannot carry."""
    return ctx.stage_dir("attach") / f"{ctx.subject_id}_constraints.yaml"


def ik_trial(model, markers, setup=None, settings: Optional[dict] = None, kinematic_model=None, constraints=None):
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
    constraints : ModelConstraints, optional
        The gm26 rhythms the .osim cannot carry (:func:`footms.analyses.ik.run_ik`).

    Returns
    -------
    footms.analyses.ik.IKResult
        Coordinates (rad, m) per frame and the marker errors (m).
    """
    if settings is None:
        return run_ik(model, markers, setup, kinematic_model=kinematic_model, constraints=constraints)
    gap = settings.get("gap_fill") or {}
    return run_ik(model, markers, setup, on_missing_marker=settings["on_missing_marker"],
                  gap_fill_frames=int(gap.get("max_frames", 0)), gap_fill_method=gap.get("method"),
                  kinematic_model=kinematic_model, constraints=constraints, **ik_gate_limits(settings))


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
    gm26 = foot_model(ctx) == "gm26"
    cons = read_constraints(gm26_constraints_file(ctx)) if gm26 else None
    rms, curves, stance, lines = [], [], [], []
    n_contact = n_frames = 0
    if gm26:
        w = float(cfg.get("gm26_prior_weight", GM26_PRIOR_WEIGHT))
        setup, held = gm26_prior(model, setup, cons, ctx.subject.side, w)
        lines.append(f"  gm26 rhythms from {gm26_constraints_file(ctx).name}; {len(held)} independent foot coordinates "
                     f"held weakly at neutral (ik.gm26_prior_weight {w:g}/rad^2)")
    for wt in ctx.walking_trials():
        loaded = load_trial(wt.markers)
        res = ik_trial(model, loaded.markers, setup, cfg, km, constraints=cons)
        res.name = wt.markers.stem
        write_ik_outputs(out, res)
        rms.append(float(np.mean(res.marker_error_rms)))
        curve = trial_stride_curve(ctx, loaded, res.time, res.q, wt=wt)
        if curve is not None:
            curves.append(curve)
        n_contact += res.frames_with_contact
        n_frames += res.n_frames
        if gm26:
            sc, why = _stance_curve(ctx, loaded, res)
            if sc is not None:
                stance.append(sc)
            contact = (f"inter-tarsal contact penalty active in {res.frames_with_contact} of {res.n_frames} frames ("
                       + ", ".join(f"{k} {v}" for k, v in sorted(res.contact_frames.items())) + ")"
                       if res.frames_with_contact else f"inter-tarsal contact penalty inactive ({res.n_frames} frames)")
            lines.append(f"  {wt.markers.stem}: marker RMS {1e3 * rms[-1]:.2f} mm, {contact}, "
                         f"{res.seconds / max(res.n_frames, 1):.3f} s/frame; "
                         + (why or f"RoM stance curve of {sc.shape[0]} samples"))
    if gm26:
        lines += _write_gm26_rom(ctx, model, out, stance)
    rot = [model.coordinate(c).motion_type == "rotational" for c in model.coordinate_names]
    write_stride_mean(out / "ik_stride_mean.csv", curves, ["stride_pct"] + [
        f"{c}_{'deg' if r else 'm'}" for c, r in zip(model.coordinate_names, rot)], degrees=rot)
    summary = f"{len(rms)} trial(s), marker RMS {1e3 * np.mean(rms):.2f} mm, {len(curves)} stride(s)"
    if gm26:
        summary += (f"; gm26 rhythms, inter-tarsal contact penalty active in {n_contact} of {n_frames} frames, "
                    f"{len(stance)} stance curve(s)")
    return StageOutput(summary, lines, {"marker_rms": rms})


def _stance_curve(ctx: StageContext, loaded, res):
    """The foot coordinates over the trial's first stance relative to heel strike (0.5 % steps), or
    (None, why): the heel strike and toe off of the scanned side from the Zeni et al. events."""
    gait = ctx.section("gait")
    S = ctx.sides()["{S}"]
    mk = loaded.markers
    try:
        sac = np.nanmean(np.stack([mk.marker(m) for m in gait["sacrum_markers"]]), axis=0)
        ev = zeni_events(mk.time, mk.marker(S + gait["heel_marker"]), mk.marker(S + gait["toe_marker"]), sac)
    except (KeyError, ValueError, FootmsInputError) as exc:
        return None, f"no stance events ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
    t0, t1 = float(res.time[0]), float(res.time[-1])
    for hs in ev.heel_strike:
        after = [to for to in ev.toe_off if to > hs]
        if t0 <= hs and after and after[0] <= t1:
            return stance_curve(res.time, res.q, float(hs), float(after[0])), ""
    return None, "no heel strike followed by a toe off inside the IK time range"


def _write_gm26_rom(ctx: StageContext, model, out: Path, stance: list) -> list[str]:
    """``gm26_rom_stance.csv``: % of stance and the mean stance curves (deg) of the foot coordinates."""
    if not stance:
        return ["  no stance curve for the gm26 RoM (no heel strike and toe off in the trials)"]
    names = model.coordinate_names
    sfx = "_r" if ctx.subject.side == "right" else "_l"
    below = _foot_coordinates(model, sfx)
    foot = [i for i, n in enumerate(names) if n in below]
    mean = subject_mean([c[:, foot] for c in stance])
    table = pd.DataFrame(np.degrees(mean), columns=[f"{names[i]}_deg" for i in foot])
    table.insert(0, "stance_pct", stance_grid())
    table.insert(1, "trials", len(stance))
    write_table(table, out / GM26_ROM_FILE)
    rom = np.degrees(np.ptp(mean, axis=0))
    big = np.argsort(rom)[::-1][:3]
    return [f"  gm26 RoM over stance (mean of {len(stance)} trial(s)): {GM26_ROM_FILE}; largest: "
            + ", ".join(f"{names[foot[k]]} {rom[k]:.1f} deg" for k in big)]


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
