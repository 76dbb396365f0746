"""The strides of a walking trial for the ik, id and so stages (settings: the ``gait`` section).

The first full stride of the scanned side runs between its ``Foot Strike`` events when the trial
is a .c3d that has them, else (``gait.events: force_plate``) between the scanned foot's plate
contacts (:func:`footms.util.gait_events.foot_strikes` of the vertical force summed over the forces
on that foot, ``gait.force_threshold``), else between Zeni et al. (2008) heel strikes from the
heel/toe markers against the sacrum. Curves over it are time-normalised to ``gait.normalise_points``
and averaged over the trials (:mod:`footms.analyses.stride_average`).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Optional

import numpy as np

from footms.analyses.stride_average import stride_curve, stride_mean_table
from footms.analyses.trial_loads import body_of, read_trial_loads
from footms.foot.segments import side_suffix
from footms.io.errors import FootmsInputError
from footms.io.external_loads import load_external_forces
from footms.io.tables import write_table
from footms.io.trials import load_trial, read_markers
from footms.util.notices import dropped
from footms.util.gait_events import MIN_CONTACT_S, cut_strides, foot_strikes, zeni_events

if TYPE_CHECKING:  # annotations only: a command does not import the subject pipeline's context
    from footms.pipeline.context import StageContext
    from footms.subject import WalkingTrial

__all__ = ["walking_markers", "scanned_foot_strikes", "plate_strikes", "first_stride", "find_first_stride",
           "trial_stride_curve",
           "write_stride_mean"]

#: bodies of a foot a plate force may be applied to (+ side suffix)
FOOT_LOAD_BODIES = ("calcn", "calcaneus", "talus", "midfoot", "forefoot", "toes")


def walking_markers(wt: WalkingTrial):
    """The trial's markers (a .trc), or the whole C3D trial (markers, events) for the stride events."""
    return load_trial(wt.markers) if wt.is_c3d else read_markers(wt.markers)


def scanned_foot_strikes(ctx: StageContext, trial) -> Optional[np.ndarray]:
    """Times (s) of the scanned side's ``Foot Strike`` events of a C3D trial
    (:class:`footms.io.trials.Trial`), None when it has none (or is no C3D)."""
    c3d = getattr(trial, "c3d", None)
    if c3d is None:
        return None
    ev = c3d.events_of("foot_strike", ctx.subject.side)
    return np.array([e.time for e in ev], dtype=float) if ev else None


def plate_strikes(ctx: StageContext, wt: WalkingTrial) -> Optional[np.ndarray]:
    """Initial contacts (s) of the scanned foot from its plate force: upward crossings of
    ``gait.force_threshold`` by the vertical (model y) force summed over the forces on that foot,
    each contact lasting at least 50 ms. None without force data or contacts."""
    loads, data = read_trial_loads(wt, None, ctx.subject.side)
    if loads is None:
        return None
    s = side_suffix(ctx.subject.side)
    feet = {b + s for b in FOOT_LOAD_BODIES}
    mine = [f.name for f in loads.forces if f.enabled and body_of(f) in feet]
    if not mine:
        return None
    forces = load_external_forces(loads, data)
    fy = sum(forces[n].force[:, 1] for n in mine)
    strikes = foot_strikes(data.time, fy, float(ctx.section("gait")["force_threshold"]), MIN_CONTACT_S)
    return strikes if strikes.size else None


def first_stride(ctx: StageContext, trial, within=None, wt: Optional[WalkingTrial] = None
                 ) -> Optional[tuple[float, float]]:
    """(start, end) s of the first full stride of the scanned side inside ``within`` (see the module
    notes); ``trial`` is a :class:`footms.io.trials.Trial` or its MarkerTrial, ``wt`` gives the
    trial's GRF. None when no full stride is found (:func:`find_first_stride` says why)."""
    return find_first_stride(ctx, trial, within, wt)[0]


def find_first_stride(ctx: StageContext, trial, within=None, wt: Optional[WalkingTrial] = None
                      ) -> tuple[Optional[tuple[float, float]], str]:
    """:func:`first_stride` and, when there is none, why (``""`` when found)."""
    gait = ctx.section("gait")
    strikes = scanned_foot_strikes(ctx, trial)
    source = "its C3D Foot Strike events"
    if strikes is None and gait["events"] == "force_plate" and wt is not None:
        strikes = plate_strikes(ctx, wt)
        source = "the plate contacts"
    if strikes is None:
        markers = getattr(trial, "markers", trial)
        S = ctx.sides()["{S}"]
        names = [S + gait["heel_marker"], S + gait["toe_marker"], *gait["sacrum_markers"]]
        source = f"Zeni heel strikes ({', '.join(names)})"
        try:
            heel = markers.marker(S + gait["heel_marker"])
            toe = markers.marker(S + gait["toe_marker"])
            sac = np.nanmean(np.stack([markers.marker(m) for m in gait["sacrum_markers"]]), axis=0)
            strikes = zeni_events(markers.time, heel, toe, sac).heel_strike
        except (KeyError, ValueError, FootmsInputError) as exc:
            absent = [n for n in names if n not in getattr(markers, "marker_names", names)]
            why = (f"marker(s) {', '.join(absent)} missing" if absent else str(exc).splitlines()[0] if str(exc)
                   else type(exc).__name__)
            return None, f"no heel strikes: {why} (gait.heel_marker / toe_marker / sacrum_markers)"
    lo, hi = within if within is not None else (None, None)
    strides = cut_strides(strikes, lo, hi)
    if not strides:
        n = 0 if strikes is None else len(strikes)
        return None, f"no full stride between two heel strikes of the scanned side from {source} ({n} found)"
    return strides[0], ""


def trial_stride_curve(ctx: StageContext, trial, time, values, wt: Optional[WalkingTrial] = None
                       ) -> Optional[np.ndarray]:
    """``values`` (N, k) at ``time`` (N,) s over the trial's first full stride, time-normalised to
    ``gait.normalise_points`` (0-100 %); None when no full stride is found: the trial's stride is then
    left out of the stride mean, with a :class:`~footms.util.notices.DataDropped` warning naming it
    and why."""
    stride, why = find_first_stride(ctx, trial, (float(time[0]), float(time[-1])), wt=wt)
    if stride is None:
        name = wt.stem if wt is not None else str(getattr(getattr(trial, "markers", trial), "source", "trial"))
        dropped("stride", f"of {name}", f"{why}; the stride mean has one trial fewer",
                where=str(wt.markers) if wt is not None else "")
        return None
    return stride_curve(time, values, stride, ctx.section("gait")["normalise_points"])


def write_stride_mean(path: Path, curves: list, columns: list[str], degrees=None) -> Path:
    """The mean stride curve over the trials (:func:`footms.analyses.stride_average.stride_mean_table`) as CSV."""
    return write_table(stride_mean_table(curves, columns, degrees), path)
