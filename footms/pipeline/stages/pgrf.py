"""Stage ``pgrf``: each walking trial's plate GRF split over calcaneus, midfoot, forefoot and toes
(seed 001 Appendix C), and the ``footms pgrf`` command on one trial.

Per trial (:func:`write_pgrf`, shared by both): ``<stem>_pgrf.mot`` + ``<stem>_pgrf.xml``
(ExternalLoads for ID), ``<stem>_pgrf.png`` (the partial forces over stance) and, pressure method
(or ``footprint=always``), ``<stem>_footprint.png`` (the labelled footprint). The method is chosen
and the pressure put on the plate's clock in one place (:func:`footms.analyses.pgrf.choose_method`,
:func:`footms.analyses.pgrf.synchronise_to_plate`).

* The stage (:func:`run`): the scanned foot's load of each walking trial with GRF
  (:func:`footms.analyses.pgrf.trial_partial_loads`), boundaries from the scaled model's AFM
  virtual markers by forward kinematics of the IK motion; the other foot's load kept on its calcn.
* The command (:func:`pgrf_command`): a trial of a subject folder (:meth:`Subject.find_trial`, its
  pressure :meth:`Subject.pressure_for`) or trial files, split with the trial's own markers
  (:func:`footms.analyses.pgrf.split_grf`: pressure, kinematic, or split plates);
  :func:`footprint_command`: a pressure recording without motion capture.
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np
import pandas as pd

from footms.analyses.pgrf import (AFM_MARKERS, GRF, decompose_pressure, foot_force_sets,
                                  footprint_markers, grf_prefixes, marker_aliases, plot_footprint,
                                  plot_partial_forces, split_grf, synchronise_to_plate, trial_partial_loads)
from footms.analyses.pgrf.by_contact import DEPTH, TISSUE_THICKNESS
from footms.analyses.pgrf.result import PartialGRF
from footms.analyses.trial_loads import read_trial_loads
from footms.engine import KinematicModel
from footms.foot.segments import side_suffix
from footms.io.errors import FootmsInputError
from footms.io.osim import read_osim_quietly
from footms.io.pressure import PressureRecording, read_pressure
from footms.io.storage import read_storage
from footms.io.tables import write_table
from footms.io.trials import load_trial
from footms.model import Model
from footms.pipeline.stage import StageOutput
from footms.subject import REQUIRE_TRIALS, load_subject
from footms.util.gait_events import CONTACT_THRESHOLD_N

if TYPE_CHECKING:  # annotations only: a command does not import the subject pipeline's context
    from footms.pipeline.context import StageContext

__all__ = [
    "IMPLEMENTATION",
    "METHODS_FILE",
    "geometry_folders",
    "contact_command",
    "inputs",
    "applicable",
    "run",
    "pgrf_trial",
    "write_pgrf",
    "pgrf_command",
    "footprint_command",
    "read_pressure_file",
    "report_lines",
]

IMPLEMENTATION = "footms.analyses.pgrf.trial_partial_loads"
#: per trial: the method that gave its loads (pressure, contact, kinematic), why, each segment's share
#: of the normal impulse (%) and the relative sum errors; read by the study report
METHODS_FILE = "pgrf_methods.csv"


# ------------------------------------------------------------------ one trial's outputs
def write_pgrf(result: PartialGRF, out: Path, stem: str, side: str, *, pressure: Optional[PressureRecording] = None,
               label: Optional[str] = None, png: bool = True, footprint: str = "pressure", write_loads: bool = True
               ) -> list[Path]:
    """The files of one split trial: loads (``<stem>_pgrf.mot``/``.xml``) and figures.

    Parameters
    ----------
    result : PartialGRF
    out : path
        Output folder.
    stem : str
        Trial name.
    side : str
    pressure : PressureRecording, optional
        The (synchronised) recording, drawn under the labels.
    label : str, optional
        Figure title prefix (default ``stem``).
    png : bool
        Draw the figures.
    footprint : str
        ``pressure``: the footprint figure with the pressure method only; ``always``: also the COP
        path of the other methods.
    write_loads : bool
        Write ``result``'s own loads (False: the caller writes the trial's, with the other foot).

    Returns
    -------
    list of Path
    """
    label = label or stem
    files = list(result.write(out, stem, side)) if write_loads else []
    if png:
        files.append(plot_partial_forces(result, out / f"{stem}_pgrf.png",
                                         title=f"{label}: partial GRF ({result.method})"))
        if result.method == "pressure" or footprint == "always":
            files.append(plot_footprint(result, out / f"{stem}_footprint.png", pressure=pressure,
                                        title=f"{label}: labelled footprint (Appendix C)"
                                        if result.method == "pressure" else ""))
    return files


def report_lines(res: PartialGRF, stem: str, files: Sequence[Path]) -> list[str]:
    """The console report of one split: method, stance, sum errors, each segment's impulse share."""
    err = res.errors()
    t0, t1 = res.stance
    lines = [f"{stem}: {res.method} method, stance {t0:.3f}-{t1:.3f} s; sums: force {err['force']:.1e}, "
             f"moment {err['moment']:.1e} (relative)"]
    fn = res.force @ res.plane.normal
    tot = float(np.sum(fn))
    for i, s in enumerate(res.segments):
        share = float(np.sum(fn[:, i])) / tot if tot > 0 else 0.0
        lines.append(f"  {s:<9s} {100 * share:5.1f} % of the normal impulse, peak {fn[:, i].max():7.1f} N")
    if res.force_ratio is not None:
        lines.append(f"  pressure / plate normal impulse: {res.force_ratio:.3f}")
    lines += [f"  note: {n}" for n in res.notes] + [f"wrote {p}" for p in files]
    return lines


def read_pressure_file(path: Path, trial=None, sensor_size_mm: Optional[Sequence[float]] = None,
                       units: Optional[str] = None, rate: Optional[float] = None, origin=None,
                       rotation=None) -> PressureRecording:
    """A pressure recording with the command line's overrides.

    Parameters
    ----------
    path : Path
        .npz (footms), .h5 (Pataky 2008: dataset ``trial``, index or name) or an ASCII export.
    sensor_size_mm : (2,) float, optional
        Sensor pitch along rows, columns, mm.
    units : str, optional
        Unit of the values (kPa, N/cm2, N ...).
    rate : float, optional
        Frame rate, Hz.
    origin : (3,) float, optional
        Lab position of the plate origin, m.
    rotation : (3, 3) float, optional
        Rotation lab <- plate (columns: plate x, plate y, normal).

    Raises
    ------
    FootmsInputError
        Overrides given for an .npz (it carries its own).
    """
    kw: dict = {}
    if sensor_size_mm is not None:
        kw["sensor_size"] = tuple(np.asarray(sensor_size_mm, float) * 1e-3)
    if units:
        kw["units"] = units
    if rate:
        kw["rate"] = rate
    if path.suffix.lower() == ".npz" and kw:
        raise FootmsInputError(f"{path}: --sensor-size/--pressure-units/--pressure-rate do not apply to .npz")
    if path.suffix.lower() in (".h5", ".hdf5"):
        t = 0 if trial is None else (int(trial) if str(trial).isdigit() else trial)
        rec = read_pressure(path, t, **kw)
    else:
        rec = read_pressure(path, **kw)
    if origin is not None or rotation is not None:
        rec = rec.placed(rec.origin if origin is None else np.asarray(origin, float),
                         rec.orientation if rotation is None else np.asarray(rotation, float).reshape(3, 3))
    return rec


# ------------------------------------------------------------------ the command
def pgrf_command(out: Optional[Path], *, subject_dir: Optional[Path] = None, trial: Optional[str] = None,
                 markers: Optional[Path] = None, grf: Optional[Path] = None, pressure: Optional[PressureRecording] = None,
                 method: str = "auto", plates: Sequence[str] = (), assign: Sequence[str] = (),
                 side: Optional[str] = None, marker_set: Optional[str] = None, marker_map: Optional[str] = None,
                 sync: str = "contact", trigger: Optional[float] = None, cutoff: Optional[float] = 6.0,
                 threshold: float = CONTACT_THRESHOLD_N, transition_mm: float = 10.0, vertical: str = "y",
                 png: bool = True, contact_mm: Optional[Sequence[float]] = None) -> tuple[PartialGRF, list[str]]:
    """``footms pgrf``: split one trial's plate GRF with its own markers; returns (result, console lines).

    The trial is ``trial`` of ``subject_dir`` (:meth:`footms.subject.Subject.find_trial`; its
    pressure :meth:`~footms.subject.Subject.pressure_for` unless ``pressure`` is given) or the file
    ``markers`` (with ``grf``, default ``<trial>_grf.mot``, or a .c3d's plates). Outputs go to ``out``
    (default: the subject's ``pgrf`` folder, else the current folder).

    ``method="contact"``: the trial of ``subject_dir`` split as the pgrf stage does
    (:func:`contact_command`; ``contact_mm`` = (depth, tissue) mm).

    Raises
    ------
    FootmsInputError
        No trial, no GRF, or what :func:`footms.analyses.pgrf.split_grf` raises.
    """
    if method == "contact":
        if subject_dir is None or trial is None or markers is not None:
            raise FootmsInputError("--method contact needs SUBJECT_DIR TRIAL (the subject's scaled model, the trial's "
                                   "IK motion and the foot's bone meshes), not --markers")
        depth, tissue = contact_mm if contact_mm is not None else (1e3 * DEPTH, 1e3 * TISSUE_THICKNESS)
        return contact_command(out, load_subject(subject_dir, require=REQUIRE_TRIALS), trial,
                               {"method": "contact", "grf_cutoff_hz": cutoff or 0.0, "grf_filter_order": 2,
                                "threshold_n": threshold, "transition_mm": transition_mm, "sync": sync,
                                "depth_mm": float(depth), "tissue_mm": float(tissue)}, png=png)
    sub = load_subject(subject_dir, require=REQUIRE_TRIALS) if subject_dir is not None else None
    if sub is not None and markers is None:
        wt = sub.find_trial(trial)
        markers = wt.markers
        if pressure is None and wt.pressure is not None:
            pressure = read_pressure_file(wt.pressure)
    stem = markers.stem
    if sub is not None and pressure is None:
        p = sub.pressure_for(stem)
        pressure = read_pressure_file(p) if p is not None else None
    side = side or (sub.side if sub is not None and sub.side else "right")
    out = out or (sub.derivatives("pgrf") if sub is not None else Path("."))
    tr = load_trial(markers, grf=grf)
    if tr.grf is None:
        raise FootmsInputError(f"{markers}: no GRF found (give --grf GRF.mot or put {stem}_grf.mot next to it)")
    prefixes = list(plates) if plates else foot_force_sets(tr, side, threshold)
    grfs = [GRF.from_table(tr.grf, p, name=p or "plate") for p in prefixes]
    res, rec = split_grf(grfs, tr.markers, side, method=method, pressure=pressure, sync=sync, trigger=trigger,
                         assign=[None if a == "auto" else a for a in assign] if assign else None,
                         aliases=marker_aliases(marker_set, marker_map), vertical=np.eye(3)["xyz".index(vertical)],
                         cutoff=cutoff if cutoff and cutoff > 0 else None, threshold=threshold,
                         transition=transition_mm * 1e-3)
    out.mkdir(parents=True, exist_ok=True)
    files = write_pgrf(res, out, stem, side, pressure=rec, png=png, footprint="always")
    return res, report_lines(res, stem, files)


def contact_command(out: Optional[Path], subject, trial: str, settings: dict, png: bool = True
                    ) -> tuple[PartialGRF, list[str]]:
    """``footms pgrf SUBJECT_DIR TRIAL --method contact``: one trial split by contact, as the pgrf stage
    splits it (the scaled model of ``footms scale``, the trial's motion of ``footms ik``, the foot's bone
    meshes of the torsion/attach/build-foot outputs). Returns (result, console lines).

    Raises
    ------
    FootmsInputError
        The scaled model or the IK motion is missing (naming the command that writes it), or what
        :func:`footms.analyses.pgrf.trial_partial_loads` raises.
    """
    wt = subject.find_trial(trial)
    model_path = subject.stage_model_path("scale")
    motion = subject.derivatives("ik") / f"{wt.stem}_ik.mot"
    for path, cmd in ((model_path, "footms scale"), (motion, "footms ik")):
        if not path.is_file():
            raise FootmsInputError(f"{path}: not found; --method contact needs the scaled model and the trial's IK "
                                   f"motion. Fix: run `{cmd} {subject.folder}` first")
    model = read_osim_quietly(model_path)
    side = subject.side or "right"
    loads, data = read_trial_loads(wt, model, side)
    if loads is None:
        raise FootmsInputError(f"{wt.markers}: no GRF for this trial (give its <trial>_grf.mot or .xml)")
    tp = pgrf_trial(model, motion, loads, data, side, settings, name=wt.stem,
                    geometry_dirs=geometry_folders(subject))
    out = out or subject.derivatives("pgrf")
    out.mkdir(parents=True, exist_ok=True)
    files = list(tp.write(out, wt.stem))
    files += write_pgrf(tp.result, out, wt.stem, side, label=f"{subject.id} {wt.stem}", png=png, write_loads=False)
    return tp.result, report_lines(tp.result, wt.stem, files)


def footprint_command(out: Path, pressure: PressureRecording, stem: str, *, grf: Optional[Path] = None,
                      plates: Sequence[str] = (), side: str = "right", cutoff: Optional[float] = 6.0,
                      threshold: float = CONTACT_THRESHOLD_N, sync: str = "contact", trigger: Optional[float] = None,
                      png: bool = True) -> tuple[PartialGRF, list[str]]:
    """``footms pgrf --pressure P --footprint-markers``: no motion capture, the AFM markers placed on
    the footprint (:func:`footms.analyses.pgrf.footprint_markers`); the total is the pressure's own
    unless ``grf`` gives the plate. Returns (result, console lines).

    Raises
    ------
    FootmsInputError
        Several plates in ``grf`` without ``plates`` naming one.
    """
    markers = footprint_markers(pressure)
    g = None
    if grf is not None:
        table = read_storage(grf)
        prefixes = list(plates) or grf_prefixes(table)[:1]
        if len(prefixes) != 1:
            raise FootmsInputError("the pressure method uses one force plate; choose it with --plate")
        g = GRF.from_table(table, prefixes[0])
        pressure, _ = synchronise_to_plate(pressure, g, sync, trigger, threshold)
    res = decompose_pressure(pressure, markers, g, cutoff=cutoff if cutoff and cutoff > 0 else None,
                             threshold=threshold)
    res.notes.append("markers placed on the footprint (FOOTPRINT_FRACTIONS)")
    out.mkdir(parents=True, exist_ok=True)
    files = write_pgrf(res, out, stem, side, pressure=pressure, png=png, footprint="always")
    return res, report_lines(res, stem, files)


# ------------------------------------------------------------------ the stage
def applicable(ctx: StageContext) -> Optional[str]:
    """Not with ``pgrf.method: none``; needs a walking trial with GRF."""
    if ctx.section("pgrf")["method"] == "none":
        return "pgrf.method is none (id/so use the plate GRF on calcaneus)"
    try:
        trials = ctx.walking_trials()
    except FootmsInputError:
        return None  # reported by inputs(), as a failure of this stage
    return None if any(wt.has_grf for wt in trials) else "no walking trial with GRF"


def _upstream_model(ctx: StageContext) -> Optional[Path]:
    up = ctx.chosen.get("scale") or next((u for u in ("torsion", "attach") if ctx.model_path(u).is_file()), None)
    return ctx.model_path(up) if up in ("torsion", "attach") and ctx.model_path(up).is_file() else None


def inputs(ctx: StageContext) -> list[Path]:
    """The scaled (and attached) model, and per trial with GRF its IK motion and GRF files."""
    files = [ctx.model_path("scale")]
    up = _upstream_model(ctx)
    if up is not None:
        files.append(up)
    for wt in ctx.walking_trials():
        if wt.has_grf:
            files.append(ctx.stage_dir("ik") / f"{wt.stem}_ik.mot")
            files.extend(wt.files())
    return files


def carry_afm_markers(ctx: StageContext, model: Model) -> int:
    """Put the attach stage's AFM foot markers into ``model`` when it lacks them (a scale marker set
    replaces the model's markers). The personalized foot segments are not scaled (scale's default
    ``exclude_bodies``), so their markers keep their body-frame locations. Returns how many were added."""
    S = ctx.sides()["{S}"]
    wanted = [S + n for n in AFM_MARKERS]
    if all(n in model.markers for n in wanted):
        return 0
    up = ctx.chosen.get("scale")
    src = ctx.model_path(up) if up in ("torsion", "attach") else None
    if src is None or not src.is_file():
        return 0
    sfx = side_suffix(ctx.subject.side)
    foot = {seg + sfx for seg in ("talus", "calcaneus", "midfoot", "forefoot", "toes")}
    n = 0
    for name, mk in ctx.read_model(src).markers.items():
        if name in wanted and name not in model.markers and mk.body in foot and mk.body in model.bodies:
            model.markers[name] = copy.deepcopy(mk)
            n += 1
    return n


def pgrf_trial(model: Model, motion, loads, data, side: str, settings: dict, *,
               pressure: Optional[PressureRecording] = None, markers=None, kinematic_model=None, name: str = "trial",
               geometry_dirs: Sequence = ()):
    """The split of one walking trial: the stage's step, also used by ``footms foot-so``.

    Parameters
    ----------
    model : Model
        The model whose AFM virtual markers give the boundaries (by forward kinematics of ``motion``).
    motion : path or Table
        Its IK motion.
    loads, data : ExternalLoads, Table
        The trial's GRF (the scanned foot's force and the others).
    side : str
    settings : dict
        The ``pgrf`` section (``method``, ``grf_cutoff_hz``, ``grf_filter_order``, ``threshold_n``,
        ``transition_mm``, ``sync``, ``depth_mm``, ``tissue_mm``).
    pressure : PressureRecording, optional
    markers : MarkerTrial, optional
        Boundary markers (default: the model's by forward kinematics of ``motion``).
    geometry_dirs : sequence of path
        Folders with the model's foot bone meshes (contact method; :func:`geometry_folders`).

    Returns
    -------
    footms.analyses.pgrf.TrialPartialLoads
    """
    return trial_partial_loads(model, motion, loads, data, side, method=settings["method"], pressure=pressure,
                               cutoff=settings["grf_cutoff_hz"] if settings["grf_cutoff_hz"] > 0 else None,
                               order=settings["grf_filter_order"], threshold=settings["threshold_n"],
                               transition=settings["transition_mm"] * 1e-3, sync=settings["sync"], markers=markers,
                               kinematic_model=kinematic_model, name=name, geometry_dirs=geometry_dirs,
                               depth=settings.get("depth_mm", 1e3 * DEPTH) * 1e-3,
                               tissue=settings.get("tissue_mm", 1e3 * TISSUE_THICKNESS) * 1e-3)


def geometry_folders(subject) -> list[Path]:
    """Where the contact split finds the foot's bone meshes of the model (body-frame .vtp files named
    by the model's Geometry): the subject's torsion, attach and build-foot ``Geometry/`` folders that
    exist (the scaled model's own folder and its ``Geometry/`` are searched after them)."""
    return [d for d in (subject.derivatives(s) / "Geometry" for s in ("torsion", "attach", "build-foot"))
            if d.is_dir()]


def run(ctx: StageContext, out: Path) -> StageOutput:
    """Split every walking trial with GRF (``pgrf`` settings) into ``out``."""
    cfg = ctx.section("pgrf")
    model = ctx.read_model(ctx.model_path("scale"))
    carried = carry_afm_markers(ctx, model)
    km = KinematicModel(model)
    side = ctx.subject.side
    lines, worst, rows = [], 0.0, []
    for wt in ctx.walking_trials():
        loads, data = read_trial_loads(wt, model, side)
        if loads is None:
            continue
        method = cfg["method"]
        rec = read_pressure(wt.pressure) if (wt.pressure is not None and method in ("auto", "pressure")) else None
        if method == "pressure" and rec is None:
            raise FootmsInputError(f"{wt.markers}: pgrf.method is pressure but the trial has no pressure "
                                   "recording. Fix: give {markers: ..., pressure: FILE} in subject.yaml, put "
                                   f"{wt.stem}_pressure.npz in the subject folder, or set pgrf.method: auto")
        tp = pgrf_trial(model, ctx.stage_dir("ik") / f"{wt.stem}_ik.mot", loads, data, side, cfg, pressure=rec,
                        kinematic_model=km, name=wt.stem, geometry_dirs=geometry_folders(ctx.subject))
        tp.write(out, wt.stem)
        write_pgrf(tp.result, out, wt.stem, side, pressure=tp.pressure, label=f"{ctx.subject_id} {wt.stem}",
                   png=cfg["png"], write_loads=False)
        err = tp.result.errors()
        worst = max(worst, err["force"], err["moment"])
        fn = tp.result.force @ tp.result.plane.normal
        tot = float(fn.sum())
        share = "/".join(f"{100 * fn[:, i].sum() / tot:.0f}" if tot > 0 else "0" for i in range(4))
        lines.append(f"{wt.stem} {tp.result.method} {share} %")
        rows.append({"trial": wt.stem, "method": tp.method, "choice": tp.choice,
                     **{f"{seg}_impulse_pct": (100.0 * float(fn[:, i].sum()) / tot if tot > 0 else 0.0)
                        for i, seg in enumerate(tp.result.segments)},
                     "force_error": err["force"], "moment_error": err["moment"]})
    write_table(pd.DataFrame(rows), out / METHODS_FILE)
    return StageOutput(f"{len(lines)} trial(s) (normal impulse calcaneus/midfoot/forefoot/toes: "
                       + (f"{carried} AFM marker(s) of the {ctx.chosen.get('scale')} model; " if carried else "")
                       + f"{'; '.join(lines)}), largest relative sum error {worst:.1e}", lines)
