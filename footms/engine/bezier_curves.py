"""OpenSim's smooth segmented muscle curves (quintic Bezier sections), in numpy.

Millard2012EquilibriumMuscle's active-force-length and force-velocity curves are OpenSim
``SmoothSegmentedFunction`` objects built by ``SmoothSegmentedFunctionFactory`` from a few
parameters; this module builds the same control points and evaluates the curves the same way
(OpenSim 4.6, ``SegmentedQuinticBezierToolkit``):

* a *corner* joins two points with given slopes by one quintic Bezier section: the two lines
  meet at ``(xC, yC)``; the control points are the ends, twice each the points a fraction
  ``c`` (the scaled curviness ``0.1 + 0.8 curviness``) of the way from each end towards
  ``(xC, yC)``;
* a curve is a chain of corners; at ``x`` inside its domain the section is the first one with
  ``x0_i <= x < x5_i`` (or the last at its very end), the Bezier parameter ``u`` solves
  ``x(u) = x`` (Newton's method to ``|x(u) - x| <= 100 eps``, as OpenSim's ``calcU``; footms
  starts it from a bisection instead of OpenSim's spline guess, so ``u`` agrees to that
  tolerance), and the value is ``y(u)``; outside the domain the curve continues as the line
  through its end with the end's slope.

Units: the curves' own (normalized fibre length, normalized velocity, force multiplier).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SegmentedCurve", "corner_control_points", "scale_curviness", "active_force_length_curve",
           "force_velocity_curve"]

#: OpenSim's tolerance on ``x(u) - x`` (``UTOL``) and iteration limit (``MAXITER``)
UTOL = 2.220446049250313e-16 * 1e2
MAXITER = 20
_ROOT_EPS = math.sqrt(2.220446049250313e-16)


def scale_curviness(curviness: float) -> float:
    """``0.1 + 0.8 curviness``: OpenSim's map of a curviness in [0, 1] to the corner fraction."""
    return 0.1 + 0.8 * curviness


def corner_control_points(x0: float, y0: float, dydx0: float, x1: float, y1: float, dydx1: float,
                          c: float) -> tuple[np.ndarray, np.ndarray]:
    """(6,) x and (6,) y control points of the corner from ``(x0, y0)`` (slope ``dydx0``) to
    ``(x1, y1)`` (slope ``dydx1``) with corner fraction ``c`` (``calcQuinticBezierCornerControlPoints``).

    Raises ValueError for inputs that do not make a C-shaped corner.
    """
    if not 0.0 <= c <= 1.0:
        raise ValueError(f"curviness must be between 0 and 1, got {c}")
    if abs(dydx0 - dydx1) > _ROOT_EPS:
        xc = (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    else:
        xc = (x1 + x0) / 2
    yc = (xc - x1) * dydx1 + y1
    a = (xc - x0) ** 2 + (yc - y0) ** 2
    b = (xc - x1) ** 2 + (yc - y1) ** 2
    d = (x1 - x0) ** 2 + (y1 - y0) ** 2
    if not (d > a and d > b):
        raise ValueError("the two lines' intersection does not make a C-shaped corner")
    x0m, y0m = x0 + c * (xc - x0), y0 + c * (yc - y0)
    x1m, y1m = x1 + c * (xc - x1), y1 + c * (yc - y1)
    return np.array([x0, x0m, x0m, x1m, x1m, x1]), np.array([y0, y0m, y0m, y1m, y1m, y1])


def _bezier(u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Quintic Bezier value at ``u`` (n,) for control points ``p`` (n, 6), OpenSim's expression."""
    u5 = 1.0
    u4 = u
    u3 = u4 * u
    u2 = u3 * u
    u1 = u2 * u
    u0 = u1 * u
    t2 = u1 * 5.0
    t3 = u2 * 10.0
    t4 = u3 * 10.0
    t5 = u4 * 5.0
    t9 = u0 * 5.0
    t10 = u1 * 20.0
    t11 = u2 * 30.0
    t15 = u0 * 10.0
    return (p[:, 0] * (u0 * (-1.0) + t2 - t3 + t4 - t5 + u5 * 1.0)
            + p[:, 1] * (t9 - t10 + t11 + u3 * (-20.0) + t5)
            + p[:, 2] * (-t15 + u1 * 30.0 - t11 + t4)
            + p[:, 3] * (t15 - t10 + t3)
            + p[:, 4] * (-t9 + t2) + p[:, 5] * u0 * 1.0)


def _bezier_du(u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """d/du of :func:`_bezier`."""
    t1 = u * u
    t2 = t1 * t1
    t4 = t1 * u
    t5 = t4 * 20.0
    t6 = t1 * 30.0
    t7 = u * 20.0
    t10 = t2 * 25.0
    t11 = t4 * 80.0
    t12 = t1 * 90.0
    t16 = t2 * 50.0
    return (p[:, 0] * (t2 * (-5.0) + t5 - t6 + t7 - 5.0)
            + p[:, 1] * (t10 - t11 + t12 + u * (-40.0) + 5.0)
            + p[:, 2] * (-t16 + t4 * 120.0 - t12 + t7)
            + p[:, 3] * (t16 - t11 + t6)
            + p[:, 4] * (-t10 + t5)
            + p[:, 5] * t2 * 5.0)


@dataclass(frozen=True)
class SegmentedCurve:
    """A chain of quintic Bezier sections with linear extrapolation (OpenSim's SmoothSegmentedFunction).

    Attributes
    ----------
    ctrl_x, ctrl_y : ndarray (S, 6)
        Control points of the S sections.
    x0, x1 : float
        The domain; outside it the curve is ``y0 + dydx0 (x - x0)`` or ``y1 + dydx1 (x - x1)``.
    y0, y1, dydx0, dydx1 : float
    """

    ctrl_x: np.ndarray
    ctrl_y: np.ndarray
    x0: float
    x1: float
    y0: float
    y1: float
    dydx0: float
    dydx1: float

    def __call__(self, x) -> np.ndarray:
        """The curve at ``x`` (any shape), same shape."""
        x = np.asarray(x, dtype=float)
        flat = x.reshape(-1)
        out = np.empty_like(flat)
        below, above, nan = flat < self.x0, flat > self.x1, np.isnan(flat)
        out[below] = self.y0 + self.dydx0 * (flat[below] - self.x0)
        out[above] = self.y1 + self.dydx1 * (flat[above] - self.x1)
        out[nan] = np.nan
        inside = ~(below | above | nan)
        if inside.any():
            out[inside] = self._inside(flat[inside])
        return out.reshape(x.shape)

    def _inside(self, x: np.ndarray) -> np.ndarray:
        cx, cy = self.ctrl_x, self.ctrl_y
        idx = np.full(x.shape, -1, dtype=np.intp)
        for i in range(cx.shape[0] - 1, -1, -1):  # the first section that holds x wins
            idx[(x >= cx[i, 0]) & (x < cx[i, 5])] = i
        idx[(idx < 0) & (x == cx[-1, 5])] = cx.shape[0] - 1
        if (idx < 0).any():
            raise ValueError("a value inside the curve's domain is not in any of its sections")
        px, py = cx[idx], cy[idx]
        lo, hi = np.zeros_like(x), np.ones_like(x)
        for _ in range(12):  # x(u) increases along a corner: bisection to a 2^-12 bracket
            mid = 0.5 * (lo + hi)
            up = _bezier(mid, px) >= x
            hi = np.where(up, mid, hi)
            lo = np.where(up, lo, mid)
        u = 0.5 * (lo + hi)
        f = _bezier(u, px) - x
        for _ in range(MAXITER):  # Newton to OpenSim's tolerance, u kept in [0, 1]
            todo = np.abs(f) > UTOL
            if not todo.any():
                break
            df = _bezier_du(u[todo], px[todo])
            step = np.where(np.abs(df) > 0, -f[todo] / np.where(df == 0, 1.0, df), 0.0)
            u[todo] = np.clip(u[todo] + step, 0.0, 1.0)
            f[todo] = _bezier(u[todo], px[todo]) - x[todo]
        return _bezier(u, py)


def active_force_length_curve(x0: float, x1: float, x2: float, x3: float, ylow: float, dydx: float,
                              curviness: float) -> SegmentedCurve:
    """OpenSim's ``createFiberActiveForceLengthCurve``: 5 corners through the ascending limb's start
    ``x0``, the transition ``x1``, the plateau ``x2`` (1 for ActiveForceLengthCurve) and the
    descending limb's end ``x3`` (normalized fibre lengths), minimum ``ylow``, shallow slope ``dydx``.

    Raises ValueError for parameters OpenSim refuses.
    """
    if not (x0 >= 0 and x1 > x0 + _ROOT_EPS and x2 > x1 + _ROOT_EPS and x3 > x2 + _ROOT_EPS):
        raise ValueError("active force-length curve: 0 <= lce0 < lce1 < lce2 < lce3 must hold")
    if ylow < 0:
        raise ValueError("active force-length curve: minimum_value must be at least 0")
    if not (0 <= dydx < (1 - ylow) / (x2 - x1)):
        raise ValueError(f"active force-length curve: shallow_ascending_slope must be in [0, {(1 - ylow) / (x2 - x1)})")
    if not 0 <= curviness <= 1:
        raise ValueError("active force-length curve: curviness must be between 0 and 1")
    c = scale_curviness(curviness)
    x_delta = 0.05 * x2
    xs = x2 - x_delta
    y0, dydx0 = 0.0, 0.0
    y1 = 1 - dydx * (xs - x1)
    dydx01 = 1.25 * (y1 - y0) / (x1 - x0)
    x01 = x0 + 0.5 * (x1 - x0)
    y01 = y0 + 0.5 * (y1 - y0)
    x1s = x1 + 0.5 * (xs - x1)
    y1s = y1 + 0.5 * (1 - y1)
    dydx1s = dydx
    y2, dydx2 = 1.0, 0.0
    y3, dydx3 = 0.0, 0.0
    x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta))
    y23 = y2 + 0.5 * (y3 - y2)
    dydx23 = (y3 - y2) / ((x3 - x_delta) - (x2 + x_delta))
    parts = [corner_control_points(x0, ylow, dydx0, x01, y01, dydx01, c),
             corner_control_points(x01, y01, dydx01, x1s, y1s, dydx1s, c),
             corner_control_points(x1s, y1s, dydx1s, x2, y2, dydx2, c),
             corner_control_points(x2, y2, dydx2, x23, y23, dydx23, c),
             corner_control_points(x23, y23, dydx23, x3, ylow, dydx3, c)]
    return SegmentedCurve(np.array([p[0] for p in parts]), np.array([p[1] for p in parts]),
                          x0, x3, ylow, ylow, 0.0, 0.0)


def force_velocity_curve(fmax_e: float, dydx_c: float, dydx_near_c: float, dydx_iso: float, dydx_e: float,
                         dydx_near_e: float, conc_curviness: float, ecc_curviness: float) -> SegmentedCurve:
    """OpenSim's ``createFiberForceVelocityCurve``: the force multiplier of the normalized fibre
    velocity (-1 at the maximum shortening velocity, 1 at the maximum lengthening one), 4 corners.

    Raises ValueError for parameters OpenSim refuses.
    """
    if not fmax_e > 1.0:
        raise ValueError("force-velocity curve: max_eccentric_velocity_force_multiplier must be > 1")
    if not (0.0 <= dydx_c < 1 and dydx_c < dydx_near_c <= 1 and dydx_iso > 1
            and 0.0 <= dydx_e < fmax_e - 1 and dydx_e <= dydx_near_e < fmax_e - 1
            and 0 <= conc_curviness <= 1 and 0 <= ecc_curviness <= 1):
        raise ValueError("force-velocity curve: slopes or curviness outside OpenSim's ranges")
    cc, ce = scale_curviness(conc_curviness), scale_curviness(ecc_curviness)
    xc, yc = -1.0, 0.0
    x_near_c = -0.9
    y_near_c = yc + 0.5 * dydx_near_c * (x_near_c - xc) + 0.5 * dydx_c * (x_near_c - xc)
    x_iso, y_iso = 0.0, 1.0
    xe, ye = 1.0, fmax_e
    x_near_e = 0.9
    y_near_e = ye + 0.5 * dydx_near_e * (x_near_e - xe) + 0.5 * dydx_e * (x_near_e - xe)
    parts = [corner_control_points(xc, yc, dydx_c, x_near_c, y_near_c, dydx_near_c, cc),
             corner_control_points(x_near_c, y_near_c, dydx_near_c, x_iso, y_iso, dydx_iso, cc),
             corner_control_points(x_iso, y_iso, dydx_iso, x_near_e, y_near_e, dydx_near_e, ce),
             corner_control_points(x_near_e, y_near_e, dydx_near_e, xe, ye, dydx_e, ce)]
    return SegmentedCurve(np.array([p[0] for p in parts]), np.array([p[1] for p in parts]),
                          xc, xe, yc, ye, dydx_c, dydx_e)
