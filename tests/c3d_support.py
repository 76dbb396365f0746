"""C3D writing helpers for the tests (ezc3d): markers and force plates of a Z-up lab.

The plate channels are computed from a GRF by plain mechanics (force measured on the plate =
minus the GRF, moment about the sensor = (COP - sensor) x F + free moment, in plate axes), so a
reader that gives the GRF back is right independently of footms.
"""
from __future__ import annotations

from pathlib import Path

import ezc3d
import numpy as np


def model_to_lab(v: np.ndarray) -> np.ndarray:
    """OpenSim (Y up) -> a Z-up lab: lab x = x, lab y = -z, lab z = y."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 0], -v[..., 2], v[..., 1]], axis=-1)


def int_param(c: ezc3d.c3d, group: str, name: str, values: np.ndarray) -> None:
    """An INT parameter (ezc3d's add_parameter would store floats; its plate module wants INT)."""
    values = np.asarray(values)
    p = ezc3d.ezc3d.Parameter(name)
    p.set(ezc3d.ezc3d.VecInt([int(v) for v in values.ravel(order="F")]), list(values.shape))
    c["parameters"].add_parameter(group, p)


def new_c3d(labels: list[str], points_mm: np.ndarray, rate: float, units: str = "mm") -> ezc3d.c3d:
    """ezc3d object with markers (N, M, 3) in ``units``; NaN written as invalid."""
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
    c.add_parameter("POINT", "UNITS", [units])
    n, m, _ = points_mm.shape
    pts = np.ones((4, m, n))
    pts[:3] = np.transpose(points_mm, (2, 1, 0))
    c["data"]["points"] = pts
    return c


def add_analogs(c: ezc3d.c3d, labels, values: np.ndarray, rate: float, units, scale) -> None:
    c["parameters"]["ANALOG"]["RATE"]["value"] = [rate]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = list(labels)
    c.add_parameter("ANALOG", "UNITS", list(units))
    c.add_parameter("ANALOG", "SCALE", [float(s) for s in scale])
    c["data"]["analogs"] = values.T[None, :, :].astype(float)


def plate_axes(kind: str) -> np.ndarray:
    """Plate axes (columns) in the lab: z down; 'b' is turned 180° about the vertical."""
    if kind == "a":
        return np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]).T
    return np.array([[-1.0, 0, 0], [0, 1, 0], [0, 0, -1]]).T


def corners(centre_mm: np.ndarray, rp: np.ndarray, a: float, b: float) -> np.ndarray:
    """(3, 4) corners: 1 at plate (+a,+b), 2 (-a,+b), 3 (-a,-b), 4 (+a,-b)."""
    local = np.array([[a, b, 0], [-a, b, 0], [-a, -b, 0], [a, -b, 0]], dtype=float)
    return (centre_mm + local @ rp.T).T


def plate_signals(f_lab, p_lab, t_lab, centre_mm, rp, o_true_mm) -> np.ndarray:
    """Channels Fx..Mz (N, N·mm) measured by a plate for a GRF at p with free torque t.

    ``o_true_mm``: surface centre minus sensor origin, plate axes.
    """
    f_m = -(f_lab @ rp)  # force on the plate, plate axes
    t_m = -(t_lab @ rp)
    p_p = (p_lab * 1e3 - centre_mm) @ rp  # mm, z_p = 0 on the surface
    m_s = np.cross(p_p + o_true_mm, f_m) + t_m * 1e3
    return np.hstack([f_m, m_s])



def write_plate_c3d(path: Path, marker_names, positions_m: np.ndarray, rate: float, grf_sets, grf_rate: float,
                    centre_mm=(0.0, 0.0, 0.0), half_size_mm=(300.0, 200.0), o_true_mm=(0.0, 0.0, -40.0)) -> Path:
    """A C3D of a Y-up (OpenSim) trial in the Z-up lab of :func:`model_to_lab`: markers (mm) and one
    type-2 plate (axes 'a': z down) measuring the sum of ``grf_sets`` = [(force, point, torque), ...]
    (model frame, N, m, N m; one set per foot or contact, summed as the plate sees them), analogs at
    ``grf_rate`` (N, N mm)."""
    return write_plates_c3d(path, marker_names, positions_m, rate, [(grf_sets, centre_mm, half_size_mm)], grf_rate,
                            o_true_mm=o_true_mm)


def write_plates_c3d(path: Path, marker_names, positions_m: np.ndarray, rate: float, plates, grf_rate: float,
                     events=(), o_true_mm=(0.0, 0.0, -40.0)) -> Path:
    """As :func:`write_plate_c3d` with several type-2 plates, ``plates`` = [(grf_sets, centre_mm,
    half_size_mm), ...] (plate k measures the sum of its sets), and ``events`` = [(time s, context,
    label), ...] (e.g. ``(0.5, "Right", "Foot Strike")``) in the EVENT group."""
    n_frames = positions_m.shape[0]
    ratio = grf_rate / rate
    if abs(ratio - round(ratio)) > 1e-9:
        raise ValueError("the analog rate must be a multiple of the point rate")
    n_an = n_frames * int(round(ratio))
    c = new_c3d(list(marker_names), model_to_lab(positions_m) * 1e3, rate)
    rp = plate_axes("a")
    o_true = np.asarray(o_true_mm, float)
    sigs, corner_list, names = [], [], []
    for k, (grf_sets, centre_mm, half_size_mm) in enumerate(plates, start=1):
        centre = np.asarray(centre_mm, float)
        sig = np.zeros((n_an, 6))
        for f, p, t in grf_sets:
            f, p, t = (np.asarray(a, float)[:n_an] for a in (f, p, t))
            if f.shape[0] < n_an:
                raise ValueError("the GRF does not cover the marker frames")
            sig += plate_signals(model_to_lab(f), model_to_lab(p), model_to_lab(t), centre, rp, o_true)
        sigs.append(sig)
        corner_list.append(corners(centre, rp, half_size_mm[0], half_size_mm[1]))
        names += [f"{q}{k}" for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
    n = len(plates)
    add_analogs(c, names, np.hstack(sigs), grf_rate, (["N"] * 3 + ["Nmm"] * 3) * n, [1.0] * 6 * n)
    int_param(c, "FORCE_PLATFORM", "USED", np.array([n]))
    int_param(c, "FORCE_PLATFORM", "TYPE", np.array([2] * n))
    int_param(c, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 6 * n + 1).reshape(n, 6).T)
    c.add_parameter("FORCE_PLATFORM", "CORNERS", np.stack(corner_list, axis=2))
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.tile(-o_true.reshape(3, 1), (1, n)))
    c.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", np.repeat(np.eye(6)[:, :, None], n, axis=2))
    for t, context, label in events:
        c.add_event([0, float(t)], context, label)
    c.write(str(path))
    return Path(path)
