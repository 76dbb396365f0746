"""Partial ground reaction forces: one load per foot segment (seed 001 Appendix C, seed 003).

The total GRF of a force plate is split into the loads under the four
loaded segments of the five-segment foot, ``calcaneus`` (Appendix C's
hindfoot), ``midfoot``, ``forefoot`` and ``toes`` (the talus never touches
the ground), so that inverse dynamics can apply each to its own body. Three
methods:

1. :func:`decompose_pressure` -- a pressure plate on the force plate
   (Appendix C, exactly):

   * a virtual CUB marker at 2/3 of PT -> MT5B (closest to MT5B);
   * hindfoot | midfoot: the line through TN and CUB;
   * midfoot | forefoot: the polyline MT1B -> MT12B -> MT25B -> MT5B
     (MT12B, MT25B: midpoints of MT1B-MT2B and MT2B-MT5B);
   * forefoot | toes: the polyline MT1 -> MT2 -> MT5 moved distally by
     2/5 of MT1 -> HLX (it passes through MT1 + 0.4 (HLX - MT1) and stays
     parallel to MT1-MT2-MT5);
   * the markers are projected along the plate normal (vertically) onto the
     plate; the end segments of each boundary are extended to lines; a
     point is *distal* of a boundary when it lies on the side the foot axis
     (heel -> toes: from the mean of PT and TN to the mean of MT1, MT2 and
     MT5) points to. A sensor is ``toes`` if distal of forefoot|toes, else
     ``forefoot`` if distal of midfoot|forefoot, else ``midfoot`` if distal of
     hindfoot|midfoot, else ``calcaneus``: every sensor gets exactly one label;
   * the labels are assigned once, with the markers of the frame of maximum
     footprint length (the extent of the active sensors along the
     footprint's principal axis), and applied to the active sensors
     (pressure > ``active_threshold``) of every frame; a recording holding
     several foot contacts (runs of frames with active sensors, e.g. two
     steps on a walkway mat) labels each contact once in the same way, in
     its own frame of maximum footprint length;
   * vertical partial force of segment i: ``S_i = sum(p A)`` over its active
     sensors; the plate's normal force is shared in the proportion
     ``w_i = S_i / sum_j S_j`` (the dynamic calibration of the pressure
     against the plate: the raw sums are kept in ``vertical_pressure``);
     the shear is shared in the same proportion (C.1, C.2):
     ``F_i = w_i F``;
   * the COP of segment i is its pressure-weighted sensor centroid;
   * the free moment is shared in the same proportion, plus the share of
     the moment that closes the balance: with ``P_p = sum_i w_i P_i`` (the
     pressure's COP), ``sum_i P_i x F_i = P_p x F``, so
     ``T_i = w_i (T + (P - P_p) x F)`` makes ``sum_i (P_i x F_i + T_i) =
     P x F + T`` exactly, and the moments about any point equal the
     plate's (the partial forces sum to F, so the point does not matter).
     When the two COPs agree, ``T_i = w_i T``: the free moment split in
     proportion to the vertical force, as Appendix C / MacWilliams et al.
     (2003) do; the correction is a moment about a horizontal axis of
     size ``|P - P_p| |F|``;
   * the total GRF is low-passed first: samples below the contact
     ``threshold`` (20 N normal force) are zeroed, then a 6 Hz second-order
     Butterworth runs forward and backward
     (:func:`footms.analyses.signal.butter_lowpass`) on the force and on the
     moment about a fixed point of the plate, the COP and free moment are
     recomputed from them, and the force is zeroed again where its normal
     component is below the threshold (for running, a higher cut-off, e.g.
     the 15 Hz of the Rice et al. lab, keeps the impact peak).
     :attr:`PartialGRF.total` is that filtered GRF, the one the partial
     loads add up to.

   Frames in which the plate carries load but no sensor is active (record
   ends, a bad synchronisation) fall back to the kinematic rule (below) and
   are flagged in ``fallback``.

2. :func:`kinematic_split` -- one plate, no pressure (e.g. the Rice et al.
   runner): the whole GRF goes to the segment under its COP, found with the
   same boundaries projected from the markers of that instant. Within
   ``transition`` (default 10 mm) of a boundary the load is blended
   linearly between the two segments (a ramp of the signed distance), so
   the segment loads do not jump when the COP crosses a boundary. Every
   partial load acts at the plate's COP and carries its share of the free
   moment (``F_i = w_i F``, ``P_i = P``, ``T_i = w_i T``): the sums hold
   exactly. The rule loads only one or two segments at a time: in
   mid-stance, when heel and forefoot both touch, it puts everything on the
   segment under the COP (usually the midfoot or the forefoot).

3. :func:`split_plates` -- two (or more) force plates meeting under the foot
   (seed 003, Bruening et al. 2010): each plate's force, COP and free moment
   go to the segment it is assigned to (``assign``: e.g. rear plate ->
   ``calcaneus``, front plate -> ``toes``), or, for a plate under several
   segments (``None``/``"auto"``), to the segment(s) under that plate's COP
   by the kinematic rule. A segment loaded by several plates gets their
   resultant: the summed force at the point of the plate plane where the
   summed moment leaves only a moment about the normal (seed 003 Eqn 7-8).

All positions are lab (OpenSim ground) coordinates in m, forces N, moments
N·m, time s; every load is expressed in ground. Marker names are those of
the Amsterdam Foot Model (seed 001 Appendix B: PT, TN, MT1B, MT2B, MT5B, MT1,
MT2, MT5, HLX); a side prefix (``R``, ``R_``, ``L`` ...) is found when
``side`` is given, and ``aliases`` maps other marker sets
(:data:`MARKER_SETS`).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from footms.io.errors import FootmsInputError
from footms.io.external_loads import ExternalForce, ExternalLoads, write_external_loads
from footms.io.pressure import PressureRecording, contact_interval
from footms.io.storage import Table, write_mot

from .signal import butter_lowpass

__all__ = [
    "SEGMENTS",
    "APPENDIX_C_NAMES",
    "BOUNDARY_MARKERS",
    "MARKER_SETS",
    "FOOTPRINT_FRACTIONS",
    "GRF",
    "Plane",
    "Boundaries",
    "PartialGRF",
    "appendix_c_boundaries",
    "boundaries_from_markers",
    "marker_positions",
    "filter_grf",
    "wrench_to_cop",
    "decompose_pressure",
    "kinematic_split",
    "split_plates",
    "footprint_markers",
    "plot_partial_forces",
    "plot_footprint",
    "model_markers",
    "trial_partial_loads",
    "TrialPartialLoads",
]

#: loaded segments, proximal to distal (footms segment names; bodies ``<segment>_r``/``_l``)
SEGMENTS = ("calcaneus", "midfoot", "forefoot", "toes")
#: Appendix C's names of the segments
APPENDIX_C_NAMES = {"calcaneus": "hindfoot", "midfoot": "midfoot", "forefoot": "forefoot", "toes": "toes"}
#: boundary -> the AFM markers it needs
BOUNDARY_MARKERS: dict[str, tuple[str, ...]] = {
    "hindfoot|midfoot": ("TN", "PT", "MT5B"),
    "midfoot|forefoot": ("MT1B", "MT2B", "MT5B"),
    "forefoot|toes": ("MT1", "MT2", "MT5", "HLX"),
}
BOUNDARY_NAMES = tuple(BOUNDARY_MARKERS)
AFM_MARKERS = ("PT", "TN", "MT1B", "MT2B", "MT5B", "MT1", "MT2", "MT5", "HLX")
#: CUB at this fraction of PT -> MT5B (Deschamps et al. 2017)
CUB_FRACTION = 2.0 / 3.0
#: the forefoot|toes boundary lies this fraction of MT1 -> HLX distal of MT1-MT2-MT5
TOES_FRACTION = 2.0 / 5.0

#: marker-name maps: AFM name -> the marker set's name (before any side prefix)
MARKER_SETS: dict[str, dict[str, str]] = {
    "afm": {n: n for n in AFM_MARKERS},
    # Rice et al. multi-segment foot set (rice-multisegment-foot, S46): RLC (lateral calcaneus)
    # stands in for the peroneal tubercle, RNAV for the navicular tuberosity, RMB*/RMH* are the
    # metatarsal bases/heads, RD1 the hallux marker
    "rice": {"PT": "LC", "TN": "NAV", "MT1B": "MB1", "MT2B": "MB2", "MT5B": "MB5",
             "MT1": "MH1", "MT2": "MH2", "MT5": "MH5", "HLX": "D1"},
}

#: Placement of the AFM markers on a footprint (:func:`footprint_markers`): name ->
#: (fraction of the foot length from the heel, fraction of the width from the medial to the
#: lateral border of the footprint at that level). Rounded from the static trial of the Rice et
#: al. runner (S46; heel = RDC - 10 mm, toe tip = RD1 + 25 mm, 256 mm): RLC 0.26, RNAV 0.43,
#: RMB5 0.42, RMB1 0.59, RMB2 0.58, RMH5 0.65, RMH1 0.78, RMH2 0.78, RD1 0.90; widths from the
#: same trial (MT2B 0.35, MT2 0.45, HLX 0.1 of the medial-lateral spread).
FOOTPRINT_FRACTIONS: dict[str, tuple[float, float]] = {
    "PT": (0.26, 1.0),
    "TN": (0.43, 0.0),
    "MT5B": (0.42, 1.0),
    "MT1B": (0.59, 0.0),
    "MT2B": (0.58, 0.35),
    "MT5": (0.65, 1.0),
    "MT1": (0.78, 0.0),
    "MT2": (0.78, 0.45),
    "HLX": (0.90, 0.10),
}

_EXTEND = 10.0  # m: boundary end segments are extended this far (lines, for a foot)
_CLOSE = 20.0  # m: the distal side polygon is closed this far along the foot axis


# ====================================================================== data
@dataclass
class GRF:
    """One force plate's (or the total) ground reaction: force at a COP plus a free moment.

    Attributes
    ----------
    time : ndarray (N,)
        s.
    force : ndarray (N, 3)
        N, on the foot, ground frame.
    point : ndarray (N, 3)
        COP, m, ground frame (NaN allowed where there is no force).
    torque : ndarray (N, 3)
        Free moment, N·m, ground frame.
    name : str
    """

    time: np.ndarray
    force: np.ndarray
    point: np.ndarray
    torque: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, dtype=float).reshape(-1)
        n = self.time.shape[0]
        for k in ("force", "point", "torque"):
            a = np.asarray(getattr(self, k), dtype=float)
            if a.shape != (n, 3):
                raise FootmsInputError(f"GRF {self.name!r}: {k} must have shape ({n}, 3), got {a.shape}")
            setattr(self, k, a)
        if n < 2 or np.any(np.diff(self.time) <= 0):
            raise FootmsInputError(f"GRF {self.name!r}: time must be increasing with at least 2 samples")

    @classmethod
    def from_table(cls, table: Table, prefix: str = "", name: Optional[str] = None) -> "GRF":
        """The force set ``prefix`` (``''``, ``'1_'`` ...) of an OpenSim GRF table
        (``{prefix}ground_force_v{x,y,z}``, ``..._p{x,y,z}``, ``{prefix}ground_torque_{x,y,z}``;
        a missing torque is zero)."""
        def cols(stem: str, required: bool = True) -> Optional[np.ndarray]:
            names = [f"{prefix}{stem}{a}" for a in "xyz"]
            missing = [c for c in names if c not in table.columns]
            if missing:
                if not required:
                    return None
                raise FootmsInputError(
                    f"{table.source or 'GRF table'}: no column(s) {', '.join(missing)}; force sets present: "
                    f"{', '.join(repr(p) for p in grf_prefixes(table)) or 'none'}")
            return np.column_stack([table.column(c) for c in names])

        f = cols("ground_force_v")
        p = cols("ground_force_p")
        t = cols("ground_torque_", required=False)
        if t is None:
            t = np.zeros_like(f)
        return cls(table.time.copy(), f, p, t, name=name if name is not None else (prefix or "plate"))

    @property
    def rate(self) -> float:
        return 1.0 / float(np.median(np.diff(self.time)))

    def moment_about(self, o) -> np.ndarray:
        """Moment of the load about the point ``o`` (3,), (N, 3), N·m (no force: the free moment)."""
        p = np.where(np.isfinite(self.point), self.point, 0.0)
        return np.cross(p - np.asarray(o, float), self.force) + self.torque


def grf_prefixes(table: Table) -> list[str]:
    """Prefixes of the force sets of a GRF table (columns ``{prefix}ground_force_vx``)."""
    return [c[: -len("ground_force_vx")] for c in table.columns if c.endswith("ground_force_vx")]


@dataclass(frozen=True)
class Plane:
    """The plate plane: ``origin`` (3,) and in-plane unit axes ``e1``, ``e2`` (normal = e1 x e2)."""

    origin: np.ndarray
    e1: np.ndarray
    e2: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        return np.cross(self.e1, self.e2)

    def to2d(self, p) -> np.ndarray:
        """In-plane coordinates (..., 2) of points (..., 3) (projection along the normal)."""
        d = np.asarray(p, float) - self.origin
        return np.stack([d @ self.e1, d @ self.e2], axis=-1)

    def to3d(self, uv) -> np.ndarray:
        uv = np.asarray(uv, float)
        return self.origin + uv[..., 0:1] * self.e1 + uv[..., 1:2] * self.e2

    @classmethod
    def of_pressure(cls, rec: PressureRecording) -> "Plane":
        """The pressure plate's surface: plate origin and plate x, y axes (2-D = plate x, y)."""
        return cls(rec.origin.copy(), rec.orientation[:, 0].copy(), rec.orientation[:, 1].copy())

    @classmethod
    def horizontal(cls, point, vertical=(0.0, 1.0, 0.0)) -> "Plane":
        """A horizontal plane through ``point`` (normal = ``vertical``, up)."""
        n = np.asarray(vertical, float)
        n = n / np.linalg.norm(n)
        ref = np.eye(3)[int(np.argmin(np.abs(n)))]  # the lab axis farthest from the normal (x for y-up)
        e1 = ref - (ref @ n) * n
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        return cls(np.asarray(point, float).copy(), e1, e2)


# ====================================================================== markers
def _candidates(name: str, side: Optional[str]) -> list[str]:
    out = [name]
    if side:
        s = "R" if str(side).lower().startswith("r") else "L"
        out += [s + name, f"{s}_{name}", f"{s}.{name}", f"{s.lower()}_{name}", f"{name}_{s}",
                f"{name}_{s.lower()}"]
    return out


def _find(names: Sequence[str], wanted: str, side: Optional[str]) -> Optional[int]:
    lower = {n.lower(): i for i, n in enumerate(names)}
    for c in _candidates(wanted, side):
        if c.lower() in lower:
            return lower[c.lower()]
    return None


def _missing_message(missing: Sequence[str], present: Sequence[str], aliases) -> str:
    needs = []
    for b, ms in BOUNDARY_MARKERS.items():
        lack = [m for m in ms if m in missing]
        if lack:
            why = " (PT and MT5B give the virtual CUB)" if b == "hindfoot|midfoot" and (
                "PT" in lack or "MT5B" in lack) else ""
            needs.append(f"{b} needs {', '.join(lack)}{why}")
    shown = ", ".join(list(present)[:30]) + (" ..." if len(present) > 30 else "")
    amap = "" if not aliases else f" (looked up through the map {dict(aliases)})"
    return (f"markers missing for the Appendix C boundaries{amap}: {'; '.join(needs)}; markers present: "
            f"{shown or 'none'}; map the names with aliases= (footms pgrf --marker-map / --marker-set)")


def marker_positions(markers, wanted: Sequence[str] = AFM_MARKERS, times=None, *, side: Optional[str] = None,
                     aliases: Optional[Mapping[str, str]] = None) -> dict[str, np.ndarray]:
    """Lab positions of the wanted markers (AFM names), m.

    ``markers`` is a mapping name -> (3,) (a static placement) or a
    :class:`footms.io.trc.MarkerTrial` (``time``, ``marker_names``,
    ``positions`` (N, M, 3) in m). With ``times`` each marker is interpolated
    linearly there (over its gaps), giving (len(times), 3); without, a
    static mapping gives (3,) and a trial its full (N, 3).

    Raises
    ------
    FootmsInputError
        Markers missing (or never seen), named with the boundary they define.
    """
    amap = dict(aliases or {})
    out: dict[str, np.ndarray] = {}
    missing: list[str] = []
    if hasattr(markers, "marker_names") and hasattr(markers, "positions"):
        names = list(markers.marker_names)
        mt = np.asarray(markers.time, float)
        for w in wanted:
            i = _find(names, amap.get(w, w), side)
            if i is None:
                missing.append(w)
                continue
            xyz = np.asarray(markers.positions[:, i, :], float)
            ok = np.all(np.isfinite(xyz), axis=1)
            if not ok.any():
                missing.append(w)
                continue
            if times is None:
                out[w] = xyz
                continue
            t = np.asarray(times, float)
            lo, hi = mt[ok][0], mt[ok][-1]
            if t.min() < lo - 1.5 / max(getattr(markers, "rate", 1e3), 1e-9) or \
                    t.max() > hi + 1.5 / max(getattr(markers, "rate", 1e3), 1e-9):
                warnings.warn(
                    f"marker {names[i]} is only seen in [{lo:.3f}, {hi:.3f}] s but is needed in "
                    f"[{t.min():.3f}, {t.max():.3f}] s; its end positions are held", UserWarning, stacklevel=2)
            out[w] = np.column_stack([np.interp(t, mt[ok], xyz[ok, k]) for k in range(3)])
        present = names
    else:
        names = list(markers.keys())
        for w in wanted:
            i = _find(names, amap.get(w, w), side)
            if i is None:
                missing.append(w)
                continue
            p = np.asarray(markers[names[i]], float)
            if p.shape == (3,) and times is not None:
                p = np.repeat(p[None], len(np.atleast_1d(times)), axis=0)
            if not np.all(np.isfinite(p)):
                missing.append(w)
                continue
            out[w] = p
        present = names
    if missing:
        raise FootmsInputError(_missing_message(missing, present, amap))
    return out


# ====================================================================== geometry
def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _extend(poly: np.ndarray) -> np.ndarray:
    """Polyline (..., k, 2) with its end segments extended by _EXTEND m: (..., k + 2, 2)."""
    d0 = _unit(poly[..., 1, :] - poly[..., 0, :])
    dn = _unit(poly[..., -1, :] - poly[..., -2, :])
    e0 = poly[..., 0, :] - _EXTEND * d0
    en = poly[..., -1, :] + _EXTEND * dn
    return np.concatenate([e0[..., None, :], poly, en[..., None, :]], axis=-2)


def _inside(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Crossing-number point-in-polygon, broadcasting pts (..., 2) against poly (..., V, 2)."""
    x, y = pts[..., 0], pts[..., 1]
    inside = np.zeros(np.broadcast_shapes(x.shape, poly.shape[:-2]), dtype=bool)
    nv = poly.shape[-2]
    for i in range(nv):
        a = poly[..., i, :]
        b = poly[..., (i + 1) % nv, :]
        xa, ya, xb, yb = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
        cond = (ya > y) != (yb > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xint = xa + (y - ya) * (xb - xa) / (yb - ya)
        inside ^= cond & (x < xint)
    return inside


def _polyline_distance(pts: np.ndarray, ext: np.ndarray) -> np.ndarray:
    """Distance of pts (..., 2) to the polyline ext (..., V, 2)."""
    best = None
    for j in range(ext.shape[-2] - 1):
        a = ext[..., j, :]
        b = ext[..., j + 1, :]
        ab = b - a
        den = np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
        t = np.clip(np.sum((pts - a) * ab, axis=-1) / den, 0.0, 1.0)
        d = np.linalg.norm(pts - (a + t[..., None] * ab), axis=-1)
        best = d if best is None else np.minimum(best, d)
    return best


@dataclass
class Boundaries:
    """Appendix C segment boundaries in a plate plane, at one instant or a batch of instants.

    Attributes
    ----------
    points : dict of str to ndarray (..., 2)
        Projected markers and the virtual ones (CUB, MT12B, MT25B, and
        MT1', MT2', MT5': MT1, MT2, MT5 moved distally), plane coordinates, m.
    lines : dict of str to ndarray (..., k, 2)
        ``hindfoot|midfoot`` (TN, CUB), ``midfoot|forefoot`` (MT1B, MT12B,
        MT25B, MT5B), ``forefoot|toes`` (MT1', MT2', MT5').
    axis : ndarray (..., 2)
        Unit foot axis heel -> toes in the plane.
    plane : Plane
    """

    points: dict[str, np.ndarray]
    lines: dict[str, np.ndarray]
    axis: np.ndarray
    plane: Plane

    def _polygons(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        ext = _extend(self.lines[name])
        far = self.axis[..., None, :] * _CLOSE
        poly = np.concatenate([ext, ext[..., -1:, :] + far, ext[..., :1, :] + far], axis=-2)
        return ext, poly

    def signed_distance(self, name: str, xy) -> np.ndarray:
        """Distance (m) of plane points (..., 2) to a boundary, positive on its distal side."""
        xy = np.asarray(xy, float)
        ext, poly = self._polygons(name)
        d = _polyline_distance(xy, ext)
        return np.where(_inside(xy, poly), d, -d)

    def distal(self, name: str, xy) -> np.ndarray:
        xy = np.asarray(xy, float)
        return _inside(xy, self._polygons(name)[1])

    def label(self, xy) -> np.ndarray:
        """Segment index (0 calcaneus, 1 midfoot, 2 forefoot, 3 toes) of plane points (..., 2)."""
        xy = np.asarray(xy, float)
        lab = np.where(self.distal("hindfoot|midfoot", xy), 1, 0)
        lab = np.where(self.distal("midfoot|forefoot", xy), 2, lab)
        lab = np.where(self.distal("forefoot|toes", xy), 3, lab)
        return lab.astype(np.int8)

    def weights(self, xy, transition: float = 0.0) -> np.ndarray:
        """Segment shares (..., 4) of a load at plane points: one-hot labels, or with
        ``transition`` > 0 (m) linear ramps of that width centred on each boundary (sum 1)."""
        xy = np.asarray(xy, float)
        r = []
        for b in BOUNDARY_NAMES:
            if transition > 0:
                r.append(np.clip(0.5 + self.signed_distance(b, xy) / transition, 0.0, 1.0))
            else:
                r.append(self.distal(b, xy).astype(float))
        r1, r2, r3 = r
        w_toes = r3
        w_fore = (1.0 - r3) * r2
        w_mid = (1.0 - r3) * (1.0 - r2) * r1
        w_hind = (1.0 - r3) * (1.0 - r2) * (1.0 - r1)
        return np.stack([w_hind, w_mid, w_fore, w_toes], axis=-1)

    def at(self, index) -> "Boundaries":
        """One instant of a batch."""
        return Boundaries({k: v[index] for k, v in self.points.items()},
                          {k: v[index] for k, v in self.lines.items()}, self.axis[index], self.plane)


def appendix_c_boundaries(xy: Mapping[str, np.ndarray], plane: Plane, *, where: str = "",
                          check=None) -> Boundaries:
    """The Appendix C boundaries from projected AFM markers (plane coordinates (..., 2), m).

    The boundaries are checked (markers that coincide on the plate, a
    boundary along the foot axis) at every instant, or where ``check`` (a
    boolean array over the batch) is True.
    """
    m = {k: np.asarray(v, float) for k, v in xy.items()}
    missing = [n for n in AFM_MARKERS if n not in m]
    if missing:
        raise FootmsInputError(_missing_message(missing, list(m), None))
    cub = m["PT"] + CUB_FRACTION * (m["MT5B"] - m["PT"])
    mt12b = 0.5 * (m["MT1B"] + m["MT2B"])
    mt25b = 0.5 * (m["MT2B"] + m["MT5B"])
    shift = TOES_FRACTION * (m["HLX"] - m["MT1"])
    t1, t2, t5 = m["MT1"] + shift, m["MT2"] + shift, m["MT5"] + shift
    axis = _unit((m["MT1"] + m["MT2"] + m["MT5"]) / 3.0 - 0.5 * (m["PT"] + m["TN"]))
    pts = dict(m)
    pts.update({"CUB": cub, "MT12B": mt12b, "MT25B": mt25b, "MT1'": t1, "MT2'": t2, "MT5'": t5})
    lines = {
        "hindfoot|midfoot": np.stack([m["TN"], cub], axis=-2),
        "midfoot|forefoot": np.stack([m["MT1B"], mt12b, mt25b, m["MT5B"]], axis=-2),
        "forefoot|toes": np.stack([t1, t2, t5], axis=-2),
    }
    pre = f"{where}: " if where else ""
    checks = (("hindfoot|midfoot", "TN", "CUB", m["TN"], cub),
              ("midfoot|forefoot", "MT1B", "MT5B", m["MT1B"], m["MT5B"]),
              ("forefoot|toes", "MT1", "MT5", m["MT1"], m["MT5"]))
    sel = (lambda arr: arr) if check is None else (lambda arr: np.asarray(arr)[np.asarray(check, bool)])
    for b, na, nb, a, bb in checks:
        d = sel(np.linalg.norm(a - bb, axis=-1))
        if d.size and np.any(d < 0.005):
            raise FootmsInputError(
                f"{pre}the {b} boundary is undefined: {na} and {nb} lie {np.min(d) * 1e3:.1f} mm apart on the "
                "plate (projected); check the marker names and positions")
        dirn = _unit(bb - a)
        along = sel(np.abs(np.sum(dirn * axis, axis=-1)))
        if along.size and np.any(along > 0.95):
            raise FootmsInputError(
                f"{pre}the {b} boundary ({na} -> {nb}) runs along the foot axis instead of across it; check "
                "the marker names (medial and lateral markers swapped or mislabelled?)")
    hm = sel(np.linalg.norm(m["HLX"] - m["MT1"], axis=-1))
    if hm.size and np.any(hm < 0.005):
        raise FootmsInputError(f"{pre}HLX and MT1 coincide on the plate; the forefoot|toes boundary is undefined")
    return Boundaries(pts, lines, axis, plane)


def boundaries_from_markers(markers, plane: Plane, times=None, *, side=None, aliases=None,
                            check=None) -> Boundaries:
    """Boundaries from lab markers (static mapping or MarkerTrial at ``times``), projected on ``plane``."""
    pos = marker_positions(markers, AFM_MARKERS, times, side=side, aliases=aliases)
    return appendix_c_boundaries({k: plane.to2d(v) for k, v in pos.items()}, plane, check=check)


# ====================================================================== wrenches
def wrench_to_cop(force, moment, plane: Plane, *, min_normal: float = 1e-9):
    """Point on ``plane`` and free moment of a force with moment ``moment`` about ``plane.origin``.

    With n the plane normal and c its origin, the point ``P = c + n x M / (F.n)``
    and the moment ``T = n (M.F) / (F.n)`` satisfy ``M = (P - c) x F + T`` exactly
    (T along n: a free moment). Where ``|F.n| <= min_normal`` the point is NaN
    and T = M.

    Returns
    -------
    point (N, 3), torque (N, 3)
    """
    F = np.asarray(force, float)
    M = np.asarray(moment, float)
    n = plane.normal
    fn = F @ n
    ok = np.abs(fn) > min_normal
    den = np.where(ok, fn, 1.0)
    r = np.cross(n, M) / den[:, None]
    T = n[None, :] * (np.sum(M * F, axis=1) / den)[:, None]
    P = plane.origin + r
    P[~ok] = np.nan
    T[~ok] = M[~ok]
    return P, T


def _hold(values: np.ndarray, valid: np.ndarray, default) -> np.ndarray:
    """Replace invalid rows by the nearest valid row in time (``default`` when none)."""
    out = np.array(values, dtype=float, copy=True)
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        out[:] = default
        return out
    bad = np.flatnonzero(~valid)
    if bad.size:
        pos = np.searchsorted(idx, bad)
        lo = idx[np.clip(pos - 1, 0, idx.size - 1)]
        hi = idx[np.clip(pos, 0, idx.size - 1)]
        near = np.where(np.abs(bad - lo) <= np.abs(hi - bad), lo, hi)
        out[bad] = out[near]
    return out


def filter_grf(grf: GRF, plane: Plane, cutoff: Optional[float] = 6.0, order: int = 2,
               threshold: float = 20.0) -> GRF:
    """Low-pass a plate's GRF and recompute its COP and free moment on ``plane``.

    Samples whose normal force is at or below ``threshold`` (N) are zeroed
    (their COP is noise), then the force and the moment about
    ``plane.origin`` are filtered (zero-lag Butterworth,
    :func:`footms.analyses.signal.butter_lowpass`; ``cutoff`` None: no
    filter); where the filtered normal force is below ``threshold`` the
    force and moment are set to zero, the COP held from the nearest loaded
    sample and the free moment zero. The result's COP lies on the plane and
    its free moment along the normal.
    """
    F = grf.force.copy()
    M = grf.moment_about(plane.origin)
    bad = ~np.all(np.isfinite(F), axis=1) | ~np.all(np.isfinite(M), axis=1)
    F[bad] = 0.0
    M[bad] = 0.0
    # out of contact the plate's COP is noise (metres away at ~1 N): zero those samples first
    off = F @ plane.normal <= threshold
    F[off] = 0.0
    M[off] = 0.0
    if cutoff is not None and cutoff > 0:
        fs = grf.rate
        F = butter_lowpass(F, fs, cutoff, order=order)
        M = butter_lowpass(M, fs, cutoff, order=order)
    loaded = F @ plane.normal > threshold
    F[~loaded] = 0.0
    M[~loaded] = 0.0
    P, T = wrench_to_cop(F, M, plane)
    P = _hold(P, loaded, plane.origin)
    T[~loaded] = 0.0
    return GRF(grf.time.copy(), F, P, T, name=grf.name)


# ====================================================================== result
@dataclass
class PartialGRF:
    """Loads under the foot segments over time (see the module notes).

    Attributes
    ----------
    time : ndarray (N,)
    segments : tuple of str
        :data:`SEGMENTS`.
    force, point, torque : ndarray (N, 4, 3)
        Per segment: force (N) at point (m) plus free moment (N·m), ground frame.
    weights : ndarray (N, 4)
        Share of the total force of each segment (0 where unloaded).
    total : GRF
        The (filtered) plate GRF the partial loads add up to.
    method : str
        ``pressure``, ``kinematic`` or ``split``.
    plane : Plane
    boundaries : Boundaries or None
        For ``pressure``: the label frame's; for the others: the batch over ``time``.
    labels : ndarray (rows, cols) or None
        Sensor labels (pressure method).
    label_frame : int or None
        Pressure frame whose markers labelled the sensors.
    vertical_pressure : ndarray (N, 4) or None
        Raw sum of pressure x sensor area per segment at ``time`` (N).
    force_ratio : float or None
        Pressure impulse / plate normal impulse over the stance.
    fallback : ndarray (N,) of bool
        Loaded samples without active sensors (kinematic rule used).
    stance : (float, float)
        Contact interval of the total (normal force above the threshold), s.
    notes : list of str
    """

    time: np.ndarray
    force: np.ndarray
    point: np.ndarray
    torque: np.ndarray
    weights: np.ndarray
    total: GRF
    method: str
    plane: Plane
    segments: tuple[str, ...] = SEGMENTS
    boundaries: Optional[Boundaries] = None
    labels: Optional[np.ndarray] = None
    label_frame: Optional[int] = None
    vertical_pressure: Optional[np.ndarray] = None
    force_ratio: Optional[float] = None
    fallback: Optional[np.ndarray] = None
    stance: tuple[float, float] = (math.nan, math.nan)
    notes: list[str] = field(default_factory=list)

    # ---------------------------------------------------------- checks
    def moment_about(self, o) -> np.ndarray:
        """Sum over segments of their moments about ``o`` (3,), (N, 3)."""
        o = np.asarray(o, float)
        return np.sum(np.cross(self.point - o, self.force) + self.torque, axis=1)

    def errors(self, points=None) -> dict[str, float]:
        """Largest relative errors of the sums against :attr:`total`, over every sample.

        ``force``: ``|sum F_i - F| / |F|`` (loaded samples; unloaded ones must
        be exactly zero and count as absolute N); ``moment``: ``|sum M_i(O) -
        M(O)| / (|M(O)| + |F| * 1 m)`` about each point O (default the plane
        origin and two points 1 m away).
        """
        F = self.total.force
        fmag = np.linalg.norm(F, axis=1)
        dF = np.linalg.norm(self.force.sum(axis=1) - F, axis=1)
        loaded = fmag > 0
        ferr = float(np.max(np.where(loaded, dF / np.where(loaded, fmag, 1.0), dF))) if dF.size else 0.0
        if points is None:
            o = self.plane.origin
            points = [o, o + np.array([1.0, 0.5, -0.3]), o + np.array([-0.7, 1.0, 0.8])]
        merr = 0.0
        for o in points:
            Mt = self.total.moment_about(o)
            dM = np.linalg.norm(self.moment_about(o) - Mt, axis=1)
            den = np.linalg.norm(Mt, axis=1) + fmag * 1.0
            merr = max(merr, float(np.max(np.where(den > 0, dM / np.where(den > 0, den, 1.0), dM))))
        return {"force": ferr, "moment": merr}

    @property
    def loaded_segments(self) -> list[str]:
        """Segments with a non-zero force at some sample."""
        return [s for i, s in enumerate(self.segments) if np.any(np.abs(self.force[:, i]) > 0)]

    def stance_fraction(self) -> np.ndarray:
        """Time as % of the stance (0 at contact, 100 at toe-off)."""
        t0, t1 = self.stance
        return 100.0 * (self.time - t0) / (t1 - t0)

    # ---------------------------------------------------------- output
    def table(self, segments: Optional[Sequence[str]] = None, name: str = "footms partial GRF") -> Table:
        """OpenSim force table: per segment ``{seg}_ground_force_v{xyz}``, ``{seg}_ground_force_p{xyz}``,
        ``{seg}_ground_torque_{xyz}`` (N, m, N·m, ground)."""
        segs = list(segments) if segments is not None else self.loaded_segments
        cols = ["time"]
        data = [self.time[:, None]]
        for s in segs:
            i = self.segments.index(s)
            cols += [f"{s}_ground_force_v{a}" for a in "xyz"]
            cols += [f"{s}_ground_force_p{a}" for a in "xyz"]
            cols += [f"{s}_ground_torque_{a}" for a in "xyz"]
            data += [self.force[:, i], self.point[:, i], self.torque[:, i]]
        return Table(columns=cols, data=np.hstack(data), name=name, in_degrees=False)

    def external_loads(self, side: str = "right", datafile: Optional[Path] = None,
                       segments: Optional[Sequence[str]] = None, name: str = "footms_pgrf") -> ExternalLoads:
        """ExternalLoads: one ExternalForce per (loaded) segment on body ``<segment>_r``/``_l``."""
        from footms.foot.segments import body_name

        segs = list(segments) if segments is not None else self.loaded_segments
        forces = [ExternalForce(name=f"{body_name(s, side)}_grf", applied_to_body=body_name(s, side),
                                force_expressed_in_body="ground", point_expressed_in_body="ground",
                                force_identifier=f"{s}_ground_force_v", point_identifier=f"{s}_ground_force_p",
                                torque_identifier=f"{s}_ground_torque_") for s in segs]
        return ExternalLoads(name=name, forces=forces, datafile=datafile)

    def write(self, folder, stem: str, side: str = "right") -> tuple[Path, Path]:
        """Write ``<stem>_pgrf.mot`` and ``<stem>_pgrf.xml`` (ExternalLoads) into ``folder``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        segs = self.loaded_segments or list(self.segments[:1])
        mot = write_mot(folder / f"{stem}_pgrf.mot", self.table(segs))
        xml = write_external_loads(folder / f"{stem}_pgrf.xml", self.external_loads(side, mot, segs))
        return mot, xml


def _stance(total: GRF, n: np.ndarray, threshold: float) -> tuple[float, float]:
    fn = total.force @ n
    try:
        t_on, t_off, _, _ = contact_interval(total.time, fn, max(threshold, 0.0))
    except FootmsInputError:
        return (float(total.time[0]), float(total.time[-1]))
    return t_on, t_off


# ====================================================================== method 1: pressure
def _footprint_axis(centres: np.ndarray, active_any: np.ndarray) -> np.ndarray:
    pts = centres[active_any]
    if pts.shape[0] < 2:
        return np.array([1.0, 0.0])
    c = pts - pts.mean(axis=0)
    w, v = np.linalg.eigh(c.T @ c)
    return v[:, int(np.argmax(w))]


def decompose_pressure(pressure: PressureRecording, markers, grf: Optional[GRF] = None, *,
                       side: Optional[str] = None, aliases: Optional[Mapping[str, str]] = None,
                       cutoff: Optional[float] = 6.0, order: int = 2, threshold: float = 20.0,
                       active_threshold: float = 0.0, label_frame: Optional[int] = None,
                       force_ratio_tolerance: float = 0.25,
                       coverage_tolerance: Optional[float] = None) -> PartialGRF:
    """Appendix C: split a plate's GRF with a pressure recording (see the module notes).

    Parameters
    ----------
    pressure : PressureRecording
        On the lab clock (see :func:`footms.io.pressure.synchronise_pressure`)
        and placed in the lab (``origin``, ``orientation``).
    markers : mapping or MarkerTrial
        AFM markers (lab, m): a static placement or a trial (interpolated at
        the label frame's time).
    grf : GRF, optional
        The force plate under the pressure plate (lab frame). Without it the
        total is the pressure's own (normal force, its COP, no shear, no
        free moment) at the pressure frames, unfiltered.
    cutoff, order : float, int
        GRF low-pass (Hz; None: none) and the single-pass order.
    threshold : float
        Contact threshold on the normal force, N.
    active_threshold : float
        A sensor is active where its pressure exceeds this (Pa).
    label_frame : int, optional
        Pressure frame to label with (default: maximum footprint length).
    force_ratio_tolerance : float
        Warn when pressure impulse / plate normal impulse over the stance
        differs from 1 by more than this.
    coverage_tolerance : float, optional
        How far (s) the stance may extend beyond the pressure recording
        (default 1.5 pressure frames).

    Raises
    ------
    FootmsInputError
        Markers missing (named), the pressure recording not covering the
        stance, no active sensor at all.
    """
    plane = Plane.of_pressure(pressure)
    n = plane.normal
    P = pressure.pressure
    nf = pressure.n_frames
    centres = pressure.sensor_centres()  # (R, C, 2) = plane coordinates
    active = P > active_threshold
    active_any = active.any(axis=0)
    if not active_any.any():
        raise FootmsInputError(
            f"{pressure.source or pressure.name or 'pressure'}: no sensor exceeds {active_threshold:g} Pa in any "
            "frame; nothing to label")
    where = str(pressure.source or pressure.name or "pressure")
    A = pressure.sensor_area
    Pa = np.where(active, P, 0.0)

    def footprint_length_frame(frames: np.ndarray) -> tuple[int, float]:
        """Frame (of ``frames``) of maximum footprint length and that length: extent of the active
        sensors along the principal axis of the sensors active in any of ``frames``."""
        u = _footprint_axis(centres, active[frames].any(axis=0))
        s = centres @ u
        lengths = np.zeros(frames.size)
        for j, k in enumerate(frames):
            a = active[k]
            if a.any():
                sk = s[a]
                lengths[j] = sk.max() - sk.min()
        j = int(np.argmax(lengths))
        return int(frames[j]), float(lengths[j])

    def labelling(frame: int):
        t_lab = float(pressure.time[frame])
        pos = marker_positions(markers, AFM_MARKERS, None if isinstance(markers, Mapping) else np.array([t_lab]),
                               side=side, aliases=aliases)
        xy = {k: plane.to2d(v.reshape(-1, 3)[0]) for k, v in pos.items()}
        b = appendix_c_boundaries(xy, plane, where=where)
        return b, b.label(centres)

    # foot contacts: runs of frames with active sensors (a walkway mat may hold several steps);
    # each is labelled once, in its own frame of maximum footprint length, with the markers then
    on = active.reshape(nf, -1).any(axis=1)
    idx = np.flatnonzero(on)
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if idx.size else []
    best = [footprint_length_frame(run) for run in runs]
    if label_frame is None:
        label_frame = max(best, key=lambda kl: kl[1])[0]  # the contact of the longest footprint
    elif not 0 <= int(label_frame) < nf:
        raise FootmsInputError(f"label_frame {label_frame} is not a frame of the recording (0..{nf - 1})")
    label_frame = int(label_frame)
    bnd, labels = labelling(label_frame)
    frame_labels = [labels] * nf
    contact_frames = [label_frame]
    if len(runs) > 1:
        labels = labels.copy()
        for run, (k, _) in zip(runs, best):
            if label_frame in run:
                continue
            _, lab_k = labelling(k)
            contact_frames.append(k)
            for f in run:
                frame_labels[f] = lab_k
            mine = active[run].any(axis=0)
            labels[mine] = lab_k[mine]  # the figure's labels: each contact's own
    # per-frame raw segment forces and first moments
    S = np.zeros((nf, 4))
    Q = np.zeros((nf, 4, 2))
    for k in (range(nf) if len(runs) > 1 else ()):
        if not on[k]:
            continue
        lab_k = frame_labels[k]
        for i in range(4):
            mask = lab_k == i
            S[k, i] = Pa[k][mask].sum() * A
            Q[k, i, :] = (Pa[k][mask] @ centres[mask]) * A
    if len(runs) <= 1:
        for i in range(4):
            mask = labels == i
            Pi = Pa[:, mask]  # (nf, n_i)
            S[:, i] = Pi.sum(axis=1) * A
            Q[:, i, :] = (Pi @ centres[mask]) * A
    # label-region centroids (for segments without load)
    region = np.zeros((4, 2))
    for i in range(4):
        mask = labels == i
        cand = mask & active[label_frame]
        if not cand.any():
            cand = mask & active_any
        if not cand.any():
            cand = mask
        region[i] = centres[cand].mean(axis=0) if cand.any() else centres.reshape(-1, 2).mean(axis=0)
    notes: list[str] = []
    if len(runs) > 1:
        notes.append(f"{len(runs)} foot contacts on the pressure plate, each labelled in its own frame of maximum "
                     f"footprint length (frames {', '.join(str(k) for k in sorted(contact_frames))})")
    if grf is None:
        time = pressure.time
        stot = S.sum(axis=1)
        cop2 = np.where(stot[:, None] > 0, Q.sum(axis=1) / np.where(stot > 0, stot, 1.0)[:, None], np.nan)
        valid = stot > 0
        cop3 = _hold(plane.to3d(cop2), valid, plane.to3d(region[0]))
        total = GRF(time, stot[:, None] * n[None, :], cop3, np.zeros((nf, 3)), name="pressure")
        S_t, Q_t = S, Q
        notes.append("no force plate: the total is the pressure's own normal force and COP")
    else:
        total = filter_grf(grf, plane, cutoff, order, threshold)
        time = total.time
        # coverage of the stance by the pressure recording
        t_on, t_off = _stance(total, n, threshold)
        tol = 1.5 / pressure.rate if coverage_tolerance is None else float(coverage_tolerance)
        if t_on < pressure.start_time - tol or t_off > pressure.end_time + tol:
            raise FootmsInputError(
                f"{where}: the pressure recording covers [{pressure.start_time:.4f}, {pressure.end_time:.4f}] s "
                f"but the stance on the force plate is [{t_on:.4f}, {t_off:.4f}] s; the recording does not "
                "cover the stance: synchronise it (trigger or contact events) or record the whole stance")
        pt = pressure.time
        S_t = np.column_stack([np.interp(time, pt, S[:, i], left=0.0, right=0.0) for i in range(4)])
        Q_t = np.stack([np.column_stack([np.interp(time, pt, Q[:, i, k], left=0.0, right=0.0)
                                         for k in range(2)]) for i in range(4)], axis=1)
    F = total.force
    fn = F @ n
    loaded = np.linalg.norm(F, axis=1) > 0
    stot = S_t.sum(axis=1)
    has_p = stot > 0
    w = np.where(has_p[:, None], S_t / np.where(has_p, stot, 1.0)[:, None], 0.0)
    seg2 = np.zeros((time.shape[0], 4, 2))
    for i in range(4):
        ok = S_t[:, i] > 0
        ci = np.where(ok[:, None], Q_t[:, i] / np.where(ok, S_t[:, i], 1.0)[:, None], np.nan)
        seg2[:, i] = _hold(ci, ok, region[i])
    fallback = loaded & ~has_p
    cop_total2 = plane.to2d(total.point)
    if fallback.any():
        wf = bnd.weights(cop_total2[fallback])
        w[fallback] = wf
        seg2[fallback] = cop_total2[fallback][:, None, :]
        k = int(fallback.sum())
        notes.append(f"{k} loaded sample(s) without active sensors: the load goes to the segment under the COP")
        warnings.warn(
            f"{where}: {k} sample(s) with plate load but no active sensor (e.g. at contact/toe-off); "
            "there the whole load goes to the segment under the plate's COP", UserWarning, stacklevel=2)
    point = plane.to3d(seg2)
    force = w[:, :, None] * F[:, None, :]
    # pressure COP (weighted mean of segment COPs) and the closing moment
    pp = np.einsum("ni,nik->nk", w, point)
    dM = np.cross(total.point - pp, F)
    dM[~loaded] = 0.0
    torque = w[:, :, None] * (total.torque + dM)[:, None, :]
    force_ratio = None
    stance = _stance(total, n, threshold)
    if grf is not None:
        in_st = (time >= stance[0]) & (time <= stance[1])
        imp_plate = float(np.sum(fn[in_st]))
        imp_press = float(np.sum(stot[in_st]))
        if imp_plate > 0:
            force_ratio = imp_press / imp_plate
            if abs(force_ratio - 1.0) > force_ratio_tolerance:
                warnings.warn(
                    f"{where}: the total vertical force from the pressure is {force_ratio:.2f} times the plate's "
                    f"(impulse over the stance); check the pressure units, the sensor size and the calibration "
                    "(the split uses the pressure only in proportion)", UserWarning, stacklevel=2)
    return PartialGRF(time=time.copy(), force=force, point=point, torque=torque, weights=w, total=total,
                      method="pressure", plane=plane, boundaries=bnd, labels=labels, label_frame=label_frame,
                      vertical_pressure=S_t, force_ratio=force_ratio, fallback=fallback, stance=stance,
                      notes=notes)


# ====================================================================== method 2: kinematic
def _stance_plane(grfs: Sequence[GRF], vertical, threshold: float) -> Plane:
    n = np.asarray(vertical, float)
    n = n / np.linalg.norm(n)
    pts = []
    for g in grfs:
        ok = (g.force @ n > threshold) & np.all(np.isfinite(g.point), axis=1)
        if ok.any():
            pts.append(g.point[ok])
    if not pts:
        raise FootmsInputError(
            f"no plate sample has a normal force above {threshold:g} N (the vertical axis is {tuple(n)}); "
            "check the vertical axis and the data")
    allp = np.vstack(pts)
    return Plane.horizontal(np.median(allp, axis=0), n)


def _kinematic_weights(total: GRF, markers, plane: Plane, side, aliases, transition: float):
    loaded = np.linalg.norm(total.force, axis=1) > 0
    bnd = boundaries_from_markers(markers, plane, total.time, side=side, aliases=aliases, check=loaded)
    w = bnd.weights(plane.to2d(total.point), transition)
    w[~loaded] = 0.0
    return w, bnd


def kinematic_split(grf: GRF, markers, *, side: Optional[str] = None,
                    aliases: Optional[Mapping[str, str]] = None, vertical=(0.0, 1.0, 0.0),
                    cutoff: Optional[float] = 6.0, order: int = 2, threshold: float = 20.0,
                    transition: float = 0.01) -> PartialGRF:
    """One plate without pressure: the GRF goes to the segment under its COP (module notes, 2).

    Parameters
    ----------
    grf : GRF
        The plate (lab frame).
    markers : MarkerTrial or mapping
        AFM markers (or mapped through ``aliases``), lab, m, interpolated at
        the GRF times.
    vertical : (3,)
        Lab up axis (OpenSim: y); markers are projected along it onto the
        horizontal plane through the median COP.
    transition : float
        Width (m) of the linear blend across each boundary (0: a hard switch).
    """
    plane = _stance_plane([grf], vertical, threshold)
    total = filter_grf(grf, plane, cutoff, order, threshold)
    w, bnd = _kinematic_weights(total, markers, plane, side, aliases, transition)
    F = total.force
    force = w[:, :, None] * F[:, None, :]
    point = np.repeat(total.point[:, None, :], 4, axis=1)
    torque = w[:, :, None] * total.torque[:, None, :]
    return PartialGRF(time=total.time.copy(), force=force, point=point, torque=torque, weights=w, total=total,
                      method="kinematic", plane=plane, boundaries=bnd,
                      stance=_stance(total, plane.normal, threshold),
                      notes=[f"kinematic rule: load at the plate COP, blended over {transition * 1e3:g} mm"])


# ====================================================================== method 3: split plates
def split_plates(plates: Sequence[GRF], assign: Optional[Sequence[Optional[str]]] = None, markers=None, *,
                 side: Optional[str] = None, aliases: Optional[Mapping[str, str]] = None,
                 vertical=(0.0, 1.0, 0.0), cutoff: Optional[float] = 6.0, order: int = 2,
                 threshold: float = 20.0, transition: float = 0.01, min_force: float = 1.0) -> PartialGRF:
    """Adjacent force plates under one foot (seed 003): each plate's load to its segment(s).

    Parameters
    ----------
    plates : sequence of GRF
        Same time samples (one analog clock), lab frame.
    assign : sequence of str or None
        Per plate a segment of :data:`SEGMENTS` (e.g. ``["calcaneus", "toes"]``)
        or None / ``"auto"``: the plate is under several segments and its load
        goes to the segment under its COP (kinematic rule; needs ``markers``).
        Default: all ``"auto"``.
    markers : MarkerTrial or mapping, optional
        AFM markers, for ``auto`` plates.
    min_force : float
        A segment whose summed normal force is below this (N) gets its load at
        the force-weighted mean of its plates' COPs with the full closing
        moment (no COP can be defined there).
    """
    if not plates:
        raise FootmsInputError("split_plates needs at least one plate")
    assign = list(assign) if assign is not None else [None] * len(plates)
    if len(assign) != len(plates):
        raise FootmsInputError(f"assign has {len(assign)} entries for {len(plates)} plates")
    t = plates[0].time
    for g in plates[1:]:
        if g.time.shape != t.shape or np.max(np.abs(g.time - t)) > 1e-9:
            raise FootmsInputError(f"plates {plates[0].name!r} and {g.name!r} have different time samples; "
                                   "resample them on one clock first")
    for a in assign:
        if a not in (None, "auto") and a not in SEGMENTS:
            raise FootmsInputError(f"plate assignment {a!r} is not a segment ({', '.join(SEGMENTS)}) or 'auto'")
    if any(a in (None, "auto") for a in assign) and markers is None:
        raise FootmsInputError(
            "a plate assigned 'auto' (under several segments) needs the foot markers; pass markers= or "
            "assign every plate to a segment")
    plane = _stance_plane(plates, vertical, threshold)
    c, n = plane.origin, plane.normal
    filt = [filter_grf(g, plane, cutoff, order, threshold) for g in plates]
    N = t.shape[0]
    Fseg = np.zeros((N, 4, 3))
    Mseg = np.zeros((N, 4, 3))
    Pw = np.zeros((N, 4, 3))
    Ww = np.zeros((N, 4))
    bnd = None
    plate_w = []
    for g, a in zip(filt, assign):
        if a in (None, "auto"):
            w, bnd = _kinematic_weights(g, markers, plane, side, aliases, transition)
        else:
            w = np.zeros((N, 4))
            w[:, SEGMENTS.index(a)] = 1.0
            w[np.linalg.norm(g.force, axis=1) == 0] = 0.0
        plate_w.append(w)
        Mg = g.moment_about(c)
        Fseg += w[:, :, None] * g.force[:, None, :]
        Mseg += w[:, :, None] * Mg[:, None, :]
        mag = w * np.linalg.norm(g.force, axis=1)[:, None]
        Pw += mag[:, :, None] * g.point[:, None, :]
        Ww += mag
    point = np.zeros((N, 4, 3))
    torque = np.zeros((N, 4, 3))
    for i in range(4):
        Pi, _ = wrench_to_cop(Fseg[:, i], Mseg[:, i], plane)
        ok = (Fseg[:, i] @ n) > min_force
        mean = np.where(Ww[:, i:i + 1] > 0, Pw[:, i] / np.where(Ww[:, i:i + 1] > 0, Ww[:, i:i + 1], 1.0), np.nan)
        Pi = np.where(ok[:, None], Pi, mean)
        Pi = _hold(Pi, np.all(np.isfinite(Pi), axis=1), c)
        point[:, i] = Pi
        torque[:, i] = Mseg[:, i] - np.cross(Pi - c, Fseg[:, i])
    Ftot = sum(g.force for g in filt)
    Mtot = sum(g.moment_about(c) for g in filt)
    Pt, Tt = wrench_to_cop(Ftot, Mtot, plane)
    loaded = np.linalg.norm(Ftot, axis=1) > 0
    Pt = _hold(Pt, loaded & np.all(np.isfinite(Pt), axis=1), c)
    Tt = Mtot - np.cross(Pt - c, Ftot)
    total = GRF(t.copy(), Ftot, Pt, Tt, name="+".join(g.name for g in plates))
    fsum = np.linalg.norm(Ftot, axis=1)
    w_tot = np.where(fsum[:, None] > 0, np.linalg.norm(Fseg, axis=2) / np.where(fsum > 0, fsum, 1.0)[:, None], 0.0)
    notes = [f"plate {g.name!r} -> {a if a not in (None, 'auto') else 'segment under its COP'}"
             for g, a in zip(plates, assign)]
    return PartialGRF(time=t.copy(), force=Fseg, point=point, torque=torque, weights=w_tot, total=total,
                      method="split", plane=plane, boundaries=bnd, stance=_stance(total, n, threshold), notes=notes)


# ====================================================================== footprint markers
def _hull_chord(hull_pts: np.ndarray, s: float, u: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """[min, max] of v along the line {x.u = s} through a convex polygon (vertices in order)."""
    su, sv = hull_pts @ u, hull_pts @ v
    vals = []
    m = len(hull_pts)
    for i in range(m):
        j = (i + 1) % m
        a, b = su[i], su[j]
        if (a - s) * (b - s) <= 0 and a != b:
            f = (s - a) / (b - a)
            vals.append(sv[i] + f * (sv[j] - sv[i]))
        elif a == s:
            vals.append(sv[i])
    if not vals:
        k = int(np.argmin(np.abs(su - s)))
        return float(sv[k]), float(sv[k])
    return float(min(vals)), float(max(vals))


def footprint_markers(pressure: PressureRecording, fractions: Mapping[str, tuple[float, float]] = FOOTPRINT_FRACTIONS,
                      *, active_threshold: float = 0.0, lateral: Optional[int] = None) -> dict[str, np.ndarray]:
    """AFM markers placed on a pressure footprint (for recordings without motion capture).

    The footprint is every sensor active in some frame. Its principal axis u
    (heel -> toes: the heel is where the first 5 % of the loaded frames put
    their pressure) and the perpendicular v span the plate; the foot length
    L runs from the heel end to the toe end of the footprint (sensor edges
    included). Marker ``name`` sits at ``s = heel + f_len L`` along u and, across,
    at ``f_width`` of the way from the medial to the lateral border of the
    footprint's convex hull at that level (:data:`FOOTPRINT_FRACTIONS`). The
    lateral side is the side of the midfoot contact relative to the toes'
    (the arch leaves the medial midfoot unloaded, the hallux is medial), or
    ``lateral=+1/-1`` (the sign of v).

    Returns
    -------
    dict of str to ndarray (3,)
        Lab positions on the plate surface, m.
    """
    from scipy.spatial import ConvexHull

    centres = pressure.sensor_centres()
    P = pressure.pressure
    active = P > active_threshold
    fp = active.any(axis=0)
    pts = centres[fp]
    if pts.shape[0] < 6:
        raise FootmsInputError(f"{pressure.source or pressure.name}: the footprint has {pts.shape[0]} sensors; "
                               "too few to place markers")
    u = _footprint_axis(centres, fp)
    tot = P.sum(axis=(1, 2))
    loaded = np.flatnonzero(tot > 0)
    early = loaded[: max(1, int(round(0.05 * loaded.size)))]
    heel = np.einsum("frc,rck->k", P[early], centres) / P[early].sum()
    if (pts.mean(axis=0) - heel) @ u < 0:
        u = -u
    v = np.array([-u[1], u[0]])
    s = pts @ u
    ext = 0.5 * (abs(u[0]) * pressure.sensor_size[0] + abs(u[1]) * pressure.sensor_size[1])
    s0, s1 = s.min() - ext, s.max() + ext
    L = s1 - s0
    vv = pts @ v
    if lateral is None:
        frac = (s - s0) / L
        pk = P.max(axis=0)[fp]
        mid = (frac > 0.35) & (frac < 0.6)
        toe = frac > 0.85
        fore = (frac > 0.6) & (frac < 0.8)
        score = 0.0
        if mid.any() and toe.any():
            score = np.average(vv[mid], weights=pk[mid]) - np.average(vv[toe], weights=pk[toe])
        if abs(score) < pressure.sensor_size[1] and fore.any() and toe.any():
            score = np.average(vv[fore], weights=pk[fore]) - np.average(vv[toe], weights=pk[toe])
        lateral = 1 if score >= 0 else -1
    hull = pts[ConvexHull(pts).vertices]
    out: dict[str, np.ndarray] = {}
    for name, (fl, fw) in fractions.items():
        level = min(max(s0 + fl * L, s.min()), s.max())
        lo, hi = _hull_chord(hull, level, u, v)
        med, lat = (lo, hi) if lateral > 0 else (hi, lo)
        xy = (s0 + fl * L) * u + (med + fw * (lat - med)) * v
        out[name] = pressure.to_lab(xy)
    return out


# ====================================================================== plots
_COLORS = {"calcaneus": "#c0504d", "midfoot": "#f2a93b", "forefoot": "#4f81bd", "toes": "#6aa84f"}


def plot_partial_forces(result: PartialGRF, path, title: str = "") -> Path:
    """Normal force and the two shear components of each segment (and the total) over the stance."""
    from footms.study.figures import plt, save_figure

    n = result.plane.normal
    e1, e2 = result.plane.e1, result.plane.e2
    x = result.stance_fraction()
    st = (x >= -2) & (x <= 102)
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 7.0), sharex=True)
    comps = (("normal", n), ("shear along plane x", e1), ("shear along plane y", e2))
    for ax, (lab, d) in zip(axes, comps):
        for i, s in enumerate(result.segments):
            ax.plot(x[st], result.force[st, i] @ d, color=_COLORS[s], lw=1.6, label=s)
        ax.plot(x[st], result.total.force[st] @ d, color="k", lw=1.0, ls="--", label="total")
        ax.set_ylabel(f"{lab} (N)")
        ax.spines[["top", "right"]].set_visible(False)
    axes[0].legend(fontsize=8, frameon=False, ncol=5, loc="upper center")
    axes[-1].set_xlabel("stance (%)")
    axes[0].set_title(title or f"Partial GRF ({result.method} method)")
    return save_figure(fig, Path(path))


def plot_footprint(result: PartialGRF, path, pressure: Optional[PressureRecording] = None, title: str = "") -> Path:
    """The labelled footprint (pressure method) or the COP path by segment (others), with the boundaries."""
    from matplotlib.colors import ListedColormap

    from footms.study.figures import plt, save_figure

    fig, ax = plt.subplots(figsize=(5.5, 7.0))
    segs = result.segments
    cmap = ListedColormap([_COLORS[s] for s in segs])
    if result.labels is not None and pressure is not None:
        pk = pressure.peak()
        lab = np.ma.masked_where(pk <= 0, result.labels.astype(float))
        r, c = pressure.grid_shape
        dx, dy = pressure.sensor_size
        # plane coords: x = row direction, y = column direction; draw y horizontally, x up
        ax.imshow(lab, cmap=cmap, vmin=-0.5, vmax=3.5, origin="lower", interpolation="nearest",
                  extent=(0, c * dy * 1e3, 0, r * dx * 1e3), alpha=0.85)
        b = result.boundaries
        to_xy = (lambda a: (a[..., 1] * 1e3, a[..., 0] * 1e3))
    else:
        b = result.boundaries
        cop = result.plane.to2d(result.total.point)
        loaded = np.linalg.norm(result.total.force, axis=1) > 0
        seg = np.argmax(result.weights, axis=1)
        if b is not None and b.axis.ndim > 1:
            mid = int(np.flatnonzero(loaded)[len(np.flatnonzero(loaded)) // 2]) if loaded.any() else 0
            b = b.at(mid)
        # draw with the foot axis (of the mid-stance markers) pointing up
        up = b.axis if b is not None else np.array([1.0, 0.0])
        right = np.array([up[1], -up[0]])
        to_xy = (lambda a: ((a @ right) * 1e3, (a @ up) * 1e3))
        for i, s in enumerate(segs):
            m = loaded & (seg == i)
            X, Y = to_xy(cop[m])
            ax.scatter(X, Y, s=6, color=_COLORS[s], label=f"COP on {s}")
    if b is not None and b.axis.ndim == 1:
        for name, line in b.lines.items():
            X, Y = to_xy(line)
            ax.plot(X, Y, "k-", lw=1.5)
            d = np.linalg.norm(line[-1] - line[0])
            e0 = line[0] - 0.25 * d * _unit(line[1] - line[0])
            e1 = line[-1] + 0.25 * d * _unit(line[-1] - line[-2])
            for a_, b_ in ((e0, line[0]), (line[-1], e1)):
                X, Y = to_xy(np.stack([a_, b_]))
                ax.plot(X, Y, "k:", lw=1.0)
        for name in AFM_MARKERS + ("CUB", "MT12B", "MT25B"):
            if name in b.points:
                X, Y = to_xy(b.points[name])
                ax.plot(X, Y, "o", ms=4, mfc="white", mec="k")
                ax.annotate(name, (X, Y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    handles = [plt.Line2D([], [], marker="s", ls="", color=_COLORS[s], label=s) for s in segs]
    ax.legend(handles=handles, fontsize=8, frameon=False, loc="upper right")
    if result.labels is not None and pressure is not None:
        ax.set_xlabel("plate y (mm)")
        ax.set_ylabel("plate x (mm)")
    else:
        ax.set_xlabel("across the foot (mm)")
        ax.set_ylabel("along the foot axis, boundaries at mid-stance (mm)")
    ax.set_aspect("equal")
    ax.set_title(title or ("Labelled footprint (Appendix C)" if result.labels is not None
                           else f"COP by segment ({result.method} method)"))
    return save_figure(fig, Path(path))


# ====================================================================== a walking trial of a model
@dataclass
class TrialPartialLoads:
    """The partial loads of one walking trial, ready for ID/SO (:func:`trial_partial_loads`).

    ``loads`` applies the four segment loads of the scanned foot to
    ``calcaneus``/``midfoot``/``forefoot``/``toes`` ``_<s>`` and keeps every
    other force of the trial (the other foot's, on its ``calcn``) on its
    body; ``data`` holds their columns (segment sets ``<segment>_ground_*``,
    the others ``<body>_ground_*``), already low-passed (``result.total`` is
    the filtered plate GRF the partial loads add up to).
    """

    result: PartialGRF
    loads: ExternalLoads
    data: Table
    pressure: Optional[PressureRecording] = None
    notes: list[str] = field(default_factory=list)

    def write(self, folder, stem: str) -> tuple[Path, Path]:
        """``<stem>_pgrf.mot`` and ``<stem>_pgrf.xml`` (OpenSim ExternalLoads, datafile relative)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        mot = write_mot(folder / f"{stem}_pgrf.mot", self.data)
        loads = ExternalLoads(name=self.loads.name, forces=list(self.loads.forces), datafile=mot)
        xml = write_external_loads(folder / f"{stem}_pgrf.xml", loads)
        return mot, xml


def model_markers(model, motion, kinematic_model=None):
    """The model's markers (the AFM virtual markers included) by forward kinematics of a motion.

    ``motion``: an IK output (.mot/.sto path or :class:`~footms.io.storage.Table`,
    unfiltered). Returns a :class:`footms.io.trc.MarkerTrial` (ground, m) at
    the motion's times (as :mod:`footms.analyses.personalized_so` does).
    """
    from footms.analyses.inverse_dynamics import _kinematics, _read_motion
    from footms.io.trc import MarkerTrial

    table = motion if isinstance(motion, Table) else _read_motion(motion, model)
    t, q, _, _ = _kinematics(model, table, -1.0, -math.inf, math.inf)
    if kinematic_model is None:
        from footms.kinematics import KinematicModel

        kinematic_model = KinematicModel(model)
    P = kinematic_model.marker_positions(q)
    return MarkerTrial(time=t, frames=np.arange(1, t.size + 1), marker_names=list(kinematic_model.marker_names),
                       positions=P, rate=float(1.0 / np.median(np.diff(t))), source=Path(f"{model.name} FK"))


def _body_of(force: ExternalForce) -> str:
    return force.applied_to_body.rstrip("/").rsplit("/", 1)[-1]


def _force_grf(force: ExternalForce, data: Table) -> GRF:
    def cols(stem: Optional[str], required: bool) -> Optional[np.ndarray]:
        if not stem:
            return None
        names = [f"{stem}{a}" for a in "xyz"]
        miss = [c for c in names if c not in data.columns]
        if miss:
            if not required:
                return None
            raise FootmsInputError(f"{data.source or 'force data'}: no column(s) {', '.join(miss)} of "
                                   f"ExternalForce {force.name}")
        return np.column_stack([data.column(c) for c in names])

    if force.force_expressed_in_body != "ground" or (force.point_identifier and
                                                     force.point_expressed_in_body != "ground"):
        raise FootmsInputError(f"ExternalForce {force.name}: the split needs force and point expressed in ground")
    F = cols(force.force_identifier, True)
    P = cols(force.point_identifier, True)
    T = cols(force.torque_identifier, False)
    return GRF(data.time.copy(), F, P, np.zeros_like(F) if T is None else T, name=force.name)


def _combined_grf(grfs: Sequence[GRF], threshold: float, vertical=(0.0, 1.0, 0.0)) -> GRF:
    """One load of several forces on one foot (e.g. a C3D's plates the foot stepped on, one set each):
    their summed force and moment, at the COP on their stance plane (:func:`wrench_to_cop`; held from the
    nearest loaded sample where the summed normal force is not above ``threshold``, the moment then kept
    by the torque) with the free moment along the normal. The forces share one clock (one GRF table)."""
    plane = _stance_plane(grfs, vertical, threshold)
    F = np.sum([g.force for g in grfs], axis=0)
    M = np.sum([g.moment_about(plane.origin) for g in grfs], axis=0)
    P, T = wrench_to_cop(F, M, plane)
    loaded = F @ plane.normal > threshold
    P = _hold(P, loaded & np.all(np.isfinite(P), axis=1), plane.origin)
    T = M - np.cross(P - plane.origin, F)  # the summed moment kept exactly (also at a held COP)
    return GRF(grfs[0].time.copy(), F, P, T, name="+".join(g.name for g in grfs))


def _crop(g: GRF, t0: float, t1: float) -> GRF:
    sel = (g.time >= t0 - 1e-9) & (g.time <= t1 + 1e-9)
    if sel.sum() < 2:
        raise FootmsInputError(f"GRF {g.name!r} ({g.time[0]:.3f}-{g.time[-1]:.3f} s) does not overlap the motion "
                               f"({t0:.3f}-{t1:.3f} s)")
    return GRF(g.time[sel], g.force[sel], g.point[sel], g.torque[sel], name=g.name)


def _set_columns(prefix: str) -> list[str]:
    return ([f"{prefix}ground_force_v{a}" for a in "xyz"] + [f"{prefix}ground_force_p{a}" for a in "xyz"]
            + [f"{prefix}ground_torque_{a}" for a in "xyz"])


def trial_partial_loads(model, motion, loads: ExternalLoads, data: Table, side: str, *,
                        method: str = "auto", pressure: Optional[PressureRecording] = None,
                        cutoff: Optional[float] = 6.0, order: int = 2, threshold: float = 20.0,
                        transition: float = 0.01, sync: str = "contact", markers=None,
                        kinematic_model=None, name: str = "trial") -> TrialPartialLoads:
    """Split the scanned foot's plate GRF of a walking trial into the four segment loads.

    The scanned foot's force is the ExternalForce of ``loads`` applied to
    a body of that foot (``calcaneus_<s>``, any foot segment, or Gait2392's
    ``calcn_<s>``); several (a C3D's plates the foot stepped on, one force
    set each) are summed into one load (:func:`_combined_grf`). ``method``: ``pressure`` (:func:`decompose_pressure`
    with ``pressure``, synchronised to the plate by ``sync``: ``contact``
    events, ``none`` = the file's clock), ``kinematic``
    (:func:`kinematic_split`), ``auto`` (pressure when given, else
    kinematic). The boundaries come from ``markers`` (default: the model's
    AFM virtual markers by forward kinematics of ``motion``,
    :func:`model_markers`). The plate GRF (and each other force) is
    low-passed with :func:`filter_grf` (``cutoff`` Hz, None: none) over the
    whole record, then cut to the motion's time span.
    """
    from footms.foot.segments import side_suffix

    if method not in ("auto", "pressure", "kinematic"):
        raise FootmsInputError(f"pgrf method {method!r}: use auto, pressure or kinematic")
    s = side_suffix(side)
    foot_bodies = {seg + s for seg in ("talus",) + SEGMENTS} | {"calcn" + s, "toes" + s}
    forces = [f for f in loads.forces if f.enabled]
    mine = [f for f in forces if _body_of(f) in foot_bodies]
    if not mine:
        raise FootmsInputError(
            f"{loads.source or 'ExternalLoads'}: no ExternalForce on the scanned "
            f"({side}) foot (forces: {', '.join(f'{f.name} on {f.applied_to_body}' for f in forces) or 'none'}); "
            f"the split needs one (on calcaneus{s})")
    others = [f for f in forces if all(f is not m for m in mine)]
    if markers is None:
        markers = model_markers(model, motion, kinematic_model)
    t0, t1 = float(markers.time[0]), float(markers.time[-1])
    notes: list[str] = []
    g = _force_grf(mine[0], data) if len(mine) == 1 else _combined_grf([_force_grf(f, data) for f in mine], threshold)
    if len(mine) > 1:
        notes.append(f"the scanned foot's load is the sum of {len(mine)} forces: {', '.join(f.name for f in mine)}")
    m = method
    if m == "auto":
        m = "pressure" if pressure is not None else "kinematic"
    if m == "pressure":
        if pressure is None:
            raise FootmsInputError(f"{name}: pgrf method pressure needs a pressure recording (trials: "
                                   "{markers: ..., pressure: FILE} or <trial>_pressure.npz)")
        if sync == "contact":
            from footms.io.pressure import synchronise_pressure

            pressure, sres = synchronise_pressure(pressure, grf_time=g.time, grf_normal=g.force @ pressure.normal,
                                                  threshold=threshold)
            notes.append(f"pressure synchronised by {sres.method}: offset {sres.offset:+.4f} s")
        # filter the whole record, then cut to the motion (as the kinematic method does): filtering the
        # cut record would change the filter's end transients where the cut falls inside a contact
        filt = _crop(filter_grf(g, Plane.of_pressure(pressure), cutoff, order, threshold), t0, t1)
        res = decompose_pressure(pressure, markers, filt, side=side, cutoff=None, order=order,
                                 threshold=threshold)
    else:
        plane = _stance_plane([g], (0.0, 1.0, 0.0), threshold)
        filt = _crop(filter_grf(g, plane, cutoff, order, threshold), t0, t1)
        res = kinematic_split(filt, markers, side=side, cutoff=None, order=order, threshold=threshold,
                              transition=transition)
    segs = list(SEGMENTS)
    tab = res.table(segs)
    cols, blocks = list(tab.columns), [tab.data]
    out_forces = list(res.external_loads(side, segments=segs, name=f"{name}_pgrf").forces)
    for f in others:
        og = _force_grf(f, data)
        try:
            og = filter_grf(og, _stance_plane([og], (0.0, 1.0, 0.0), threshold), cutoff, order, threshold)
        except FootmsInputError:  # never loaded: zero
            og = GRF(og.time, np.zeros_like(og.force), np.zeros_like(og.point), np.zeros_like(og.torque), og.name)
        og = GRF(res.time, *(np.column_stack([np.interp(res.time, og.time, a[:, k]) for k in range(3)])
                             for a in (og.force, og.point, og.torque)), name=og.name)
        prefix = f"{_body_of(f)}_"
        cols += _set_columns(prefix)
        blocks.append(np.hstack([og.force, og.point, og.torque]))
        out_forces.append(ExternalForce(name=f.name, applied_to_body=f.applied_to_body,
                                        force_expressed_in_body="ground", point_expressed_in_body="ground",
                                        force_identifier=f"{prefix}ground_force_v",
                                        point_identifier=f"{prefix}ground_force_p",
                                        torque_identifier=f"{prefix}ground_torque_"))
    table = Table(columns=cols, data=np.hstack(blocks), name=f"{name} partial GRF", in_degrees=False)
    out = ExternalLoads(name=f"{name}_pgrf", forces=out_forces)
    return TrialPartialLoads(res, out, table, pressure, notes + list(res.notes))
