"""Gait events and foot contacts: every force-threshold detector of footms, and the strides.

* :data:`CONTACT_THRESHOLD_N` (20 N): the contact threshold on a normal ground reaction force,
  the default of every footms function and config option that detects contact.
* :func:`runs` / :func:`contact_runs`: THE detector: runs of samples in contact (force above the
  threshold, NaN counted as no force), as ``[start, stop)`` index pairs, those touching the
  record's ends included. Everything below is built on it:

  - :func:`contact_interval`: the longest contact with its threshold crossings interpolated
    between samples (pressure synchronisation, the stance of a partial GRF);
  - :func:`longest_contact`: the longest contact as a sample mask (the stance of the power analyses);
  - :func:`foot_strikes`: initial contacts (up-crossings) of contacts lasting at least
    ``min_duration`` (or still on at the end): the strides of ``gait.events: force_plate``;
  - :func:`force_plate_events`: heel strikes and toe-offs of complete contacts, short
    contacts and gaps ignored;
  - :func:`stride_events`: the first complete stance after a time and the next heel strike.

* :func:`zeni_events` (Zeni et al. 2008, from heel/toe and sacrum markers), :func:`cut_strides`.

Pure functions on numpy arrays: time in s, forces in N, positions in the unit of the input (m for
footms), in the lab/ground frame given. This module sits low (it imports only footms.io.errors and
footms.util.peaks) so that readers (C3D plates, pressure synchronisation) and analyses share it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from footms.io.errors import FootmsInputError
from footms.util.peaks import find_peaks

__all__ = [
    "CONTACT_THRESHOLD_N",
    "MIN_CONTACT_S",
    "runs",
    "contact_runs",
    "crossings",
    "contact_interval",
    "longest_contact",
    "foot_strikes",
    "GaitEvents",
    "force_plate_events",
    "StrideEvents",
    "stride_events",
    "zeni_events",
    "cut_strides",
]

#: contact threshold on the normal (vertical) ground reaction force, N (seed 001 Appendix C)
CONTACT_THRESHOLD_N = 20.0
#: shortest contact (or gap between contacts) that counts, s
MIN_CONTACT_S = 0.05


# ------------------------------------------------------------------ the detector
def runs(mask) -> list[tuple[int, int]]:
    """Runs of True in a boolean sample mask.

    Parameters
    ----------
    mask : (N,) bool

    Returns
    -------
    list of (int, int)
        ``(start, stop)`` sample indices (stop exclusive) of every run, in order; a run may start
        at 0 or stop at N.
    """
    m = np.asarray(mask, dtype=bool).reshape(-1)
    padded = np.concatenate(([False], m, [False])).astype(np.int8)
    edges = np.diff(padded)
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def contact_runs(force, threshold: float = CONTACT_THRESHOLD_N) -> list[tuple[int, int]]:
    """Contacts of a normal force: runs of samples above ``threshold``.

    Parameters
    ----------
    force : (N,) float
        Normal (vertical) ground reaction force, N; NaN counts as no force.
    threshold : float
        N; in contact while the force is strictly above it.

    Returns
    -------
    list of (int, int)
        ``(start, stop)`` sample indices of each contact (:func:`runs`).
    """
    f = np.nan_to_num(np.asarray(force, dtype=float), nan=0.0)
    return runs(f > threshold)


def crossings(contacts, n: int) -> tuple[list[int], list[int]]:
    """Up- and down-crossing sample indices of contacts over a record of ``n`` samples.

    Parameters
    ----------
    contacts : list of (int, int)
        :func:`contact_runs`.
    n : int
        Number of samples.

    Returns
    -------
    (list of int, list of int)
        The first sample of every contact that does not start the record, and the first sample
        after every contact that does not end it.
    """
    return [a for a, _ in contacts if a > 0], [b for _, b in contacts if b < n]


def contact_interval(time, force, threshold: float = CONTACT_THRESHOLD_N) -> tuple[float, float, bool, bool]:
    """The longest contact of a normal force, with interpolated threshold crossings.

    Parameters
    ----------
    time : (N,) float
        s.
    force : (N,) float
        Normal force, N (NaN: none).
    threshold : float
        N.

    Returns
    -------
    (float, float, bool, bool)
        ``(t_on, t_off, on_clipped, off_clipped)``, s: the threshold crossings, linearly
        interpolated between samples; ``on_clipped`` is True when the record starts above the
        threshold (t_on = first sample), and ``off_clipped`` when it ends above it (t_off = last
        sample). The first of the longest contacts.

    Raises
    ------
    FootmsInputError
        The force never exceeds the threshold.
    """
    t = np.asarray(time, dtype=float)
    f = np.nan_to_num(np.asarray(force, dtype=float), nan=0.0)
    contacts = contact_runs(f, threshold)
    if not contacts:
        raise FootmsInputError(
            f"the force never exceeds the contact threshold {threshold:g} N (peak {f.max():.1f} N); "
            "lower the threshold or check the data")
    a, b = max(contacts, key=lambda se: se[1] - se[0])

    def cross(i0: int, i1: int) -> float:
        f0, f1 = f[i0], f[i1]
        if f1 == f0:
            return float(t[i1])
        return float(t[i0] + (threshold - f0) / (f1 - f0) * (t[i1] - t[i0]))

    t_on = float(t[0]) if a == 0 else cross(a - 1, a)
    t_off = float(t[-1]) if b == len(f) else cross(b - 1, b)
    return t_on, t_off, a == 0, b == len(f)


def longest_contact(force, threshold: float) -> np.ndarray:
    """The longest contact of a normal force as a sample mask.

    Parameters
    ----------
    force : (N,) float
        Normal force, N (NaN: none).
    threshold : float
        N.

    Returns
    -------
    (N,) bool
        True on the samples of the first of the longest contacts.

    Raises
    ------
    ValueError
        The force never exceeds the threshold (no stance).
    """
    contacts = contact_runs(force, threshold)
    if not contacts:
        raise ValueError(f"the normal force never exceeds {threshold} N: no stance")
    a, b = max(contacts, key=lambda se: se[1] - se[0])
    mask = np.zeros(np.asarray(force).shape[0], dtype=bool)
    mask[a:b] = True
    return mask


def foot_strikes(time, force, threshold: float = CONTACT_THRESHOLD_N,
                 min_duration: float = MIN_CONTACT_S) -> np.ndarray:
    """Initial contacts of a foot from its normal force.

    Parameters
    ----------
    time : (N,) float
        s.
    force : (N,) float
        Normal (vertical) force on the foot, N.
    threshold : float
        N.
    min_duration : float
        s; a contact counts when it lasts at least this long, or is still on at the end.

    Returns
    -------
    (k,) float
        Times of the up-crossings (the first sample above the threshold), s; a contact already on
        at the start has none.
    """
    t = np.asarray(time, dtype=float)
    out = []
    for a, b in contact_runs(force, threshold):
        if a == 0:
            continue
        if b == t.shape[0] or t[b] - t[a] >= min_duration:
            out.append(float(t[a]))
    return np.array(out, dtype=float)


@dataclass
class GaitEvents:
    """Gait events of one foot: times (s) and frame indices, increasing."""

    heel_strike: np.ndarray
    toe_off: np.ndarray
    heel_strike_index: np.ndarray
    toe_off_index: np.ndarray


def _progression(sacrum: np.ndarray, vertical: int) -> np.ndarray:
    """Unit horizontal walking direction from the sacrum's net displacement."""
    d = np.asarray(sacrum[-1] - sacrum[0], dtype=float)
    d[vertical] = 0.0
    nrm = np.linalg.norm(d)
    if nrm == 0:
        raise ValueError("the sacrum marker does not move horizontally; give the walking direction")
    return d / nrm


def zeni_events(time, heel, toe, sacrum, *, direction=None, vertical: int = 1,
                min_interval: float = 0.3, prominence: Optional[float] = None) -> GaitEvents:
    """Heel strikes and toe-offs by Zeni et al. (2008), coordinate-based.

    Heel strike is a maximum of the heel's position relative to the sacrum
    along the walking direction (the heel furthest ahead), toe-off a minimum
    of the toe's relative position (the toe furthest behind).

    Parameters
    ----------
    time : array (N,)
        s.
    heel, toe, sacrum : array (N, 3)
        Marker positions in the lab frame (m); for the sacrum a mid-PSIS or
        sacral marker.
    direction : array (3,), optional
        Walking direction in the lab frame; default the sacrum's net
        horizontal displacement.
    vertical : int
        Index of the vertical axis (1 = Y, OpenSim's convention).
    min_interval : float
        Minimum time between two events of the same kind, s.
    prominence : float, optional
        Minimum peak prominence (m); default 10 % of the relative signal's range.

    Returns
    -------
    GaitEvents
    """
    time = np.asarray(time, dtype=float)
    heel, toe, sacrum = (np.asarray(a, dtype=float) for a in (heel, toe, sacrum))
    for name, a in (("heel", heel), ("toe", toe), ("sacrum", sacrum)):
        if a.shape != (time.shape[0], 3):
            raise ValueError(f"{name} must have shape ({time.shape[0]}, 3), got {a.shape}")
    u = _progression(sacrum, vertical) if direction is None else \
        np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    rel_heel = (heel - sacrum) @ u
    rel_toe = (toe - sacrum) @ u
    dt = float(np.median(np.diff(time))) if time.size > 1 else 1.0
    dist = max(int(round(min_interval / dt)), 1)

    def peaks(sig: np.ndarray) -> np.ndarray:
        ok = np.isfinite(sig)
        s = np.where(ok, sig, np.nanmin(sig) if ok.any() else 0.0)
        prom = prominence if prominence is not None else 0.1 * (np.nanmax(sig) - np.nanmin(sig))
        idx = find_peaks(s, distance=dist, prominence=prom)
        return idx[ok[idx]]

    hs = peaks(rel_heel)
    to = peaks(-rel_toe)
    return GaitEvents(time[hs], time[to], hs, to)


def force_plate_events(time, vertical_force, threshold: float = CONTACT_THRESHOLD_N, min_duration: float = 0.05) -> GaitEvents:
    """Contact onsets (heel strike) and ends (toe-off) from a vertical force threshold.

    Parameters
    ----------
    time : array (N,)
        s.
    vertical_force : array (N,)
        Vertical ground reaction force, N (positive upward on the foot).
    threshold : float
        N; contact while the force exceeds it.
    min_duration : float
        s; shorter contacts or gaps are ignored.

    Returns
    -------
    GaitEvents
        An onset at the first sample above the threshold, an end at the first
        sample below it after contact; events at the very ends of the record
        (contact already on at the start or still on at the end) are omitted.
    """
    time = np.asarray(time, dtype=float)
    starts, ends = crossings(contact_runs(vertical_force, threshold), time.shape[0])
    # pair them; drop contacts/gaps shorter than min_duration
    hs, to = [], []
    for s in starts:
        e = next((e for e in ends if e > s), None)
        if e is None:
            continue
        if time[e] - time[s] < min_duration:
            continue
        if to and time[s] - time[to[-1]] < min_duration:
            to[-1] = e  # merge with the previous contact
            continue
        hs.append(s)
        to.append(e)
    hs_i, to_i = np.asarray(hs, dtype=int), np.asarray(to, dtype=int)
    return GaitEvents(time[hs_i], time[to_i], hs_i, to_i)


# ------------------------------------------------------------------ strides
def cut_strides(heel_strikes, t_start: Optional[float] = None, t_end: Optional[float] = None) -> list[tuple[float, float]]:
    """Strides as (start, end) times between consecutive heel strikes of one foot (s).

    Only strides inside ``[t_start, t_end]`` (when given) are kept.
    """
    hs = np.sort(np.asarray(heel_strikes, dtype=float))
    out = []
    for a, b in zip(hs[:-1], hs[1:]):
        if t_start is not None and a < t_start:
            continue
        if t_end is not None and b > t_end:
            continue
        out.append((float(a), float(b)))
    return out


@dataclass(frozen=True)
class StrideEvents:
    """Heel strike, toe-off and next heel strike of one foot, s (``next_heel_strike`` NaN: none)."""

    heel_strike: float
    toe_off: float
    next_heel_strike: float

    @property
    def has_stride(self) -> bool:
        """Whether the next heel strike was found (a full stride, not only the stance)."""
        return math.isfinite(self.next_heel_strike)

    @property
    def cycle(self) -> tuple[float, float]:
        """The normalisation interval, s: the stride, else the stance."""
        return (self.heel_strike, self.next_heel_strike if self.has_stride else self.toe_off)

    @property
    def toe_off_percent(self) -> float:
        """Toe-off as a percentage of :attr:`cycle`."""
        t0, t1 = self.cycle
        return 100.0 * (self.toe_off - t0) / (t1 - t0)


def stride_events(time, vertical_force, threshold: float = CONTACT_THRESHOLD_N, after: float = -math.inf,
                  min_duration: float = MIN_CONTACT_S) -> StrideEvents:
    """The first complete stance starting at or after ``after`` (s) and the next heel strike.

    Parameters
    ----------
    time : (N,) float
        s.
    vertical_force : (N,) float
        Vertical force on the foot, N.
    threshold : float
        N; contact while the force exceeds it.
    after : float
        s.
    min_duration : float
        s; contacts or gaps shorter than this are ignored.

    Returns
    -------
    StrideEvents
        The next heel strike may start a contact that is still on at the end of the record.

    Raises
    ------
    FootmsInputError
        No complete contact after ``after``.
    """
    t = np.asarray(time, float)
    up_i, down_i = crossings(contact_runs(vertical_force, threshold), t.shape[0])
    ups = t[np.asarray(up_i, dtype=int)]
    downs = t[np.asarray(down_i, dtype=int)]
    ups = np.array([u for u in ups if u >= after - 1e-12])
    for k, u in enumerate(ups):
        later = downs[downs > u + min_duration]
        if not later.size:
            break
        to = float(later[0])
        nxt = [v for v in ups[k + 1:] if v > to + min_duration]
        return StrideEvents(float(u), to, float(nxt[0]) if nxt else math.nan)
    raise FootmsInputError(f"no complete contact (vertical force above {threshold:g} N, on and off) after "
                           f"t = {after:g} s in the force data")
