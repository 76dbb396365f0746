"""Muscle curves of OpenSim's Thelen2003Muscle, as NumPy- and CasADi-friendly functions.

Every function takes floats, NumPy arrays or CasADi ``SX``/``MX``/``DM``
expressions and returns the same kind; branches use ``np.where`` or
``casadi.if_else``. Lengths are normalized by the optimal fibre length,
velocities by ``optimal_fiber_length * max_contraction_velocity`` (OpenSim's
``normFiberVelocity``), forces by the maximum isometric force.

What OpenSim 4.6 computes (``Thelen2003Muscle.cpp``,
``MuscleFixedWidthPennationModel.cpp``) and these functions reproduce:

* active force-length (Gaussian) ``fal = exp(-(lceN - 1)^2 / KshapeActive)``;
* passive force-length ``fpe = (exp(KshapePassive (lceN - 1) / FmaxMuscleStrain) - 1)
  / (exp(KshapePassive) - 1)`` for ``lceN > 1``, else 0;
* force-velocity: Thelen's (2003) eqs. 6-7 give the normalized fibre
  velocity ``dlceN`` of a force ``fv`` (``calcdlceN``); OpenSim inverts them
  by Newton iterations (``calcfvInv``, tolerance 1e-6, then ``max(0, fv)``).
  The inverse is closed form on each of its four pieces, which is what
  :func:`thelen_fv` evaluates: concentric
  ``fv = (k + v) / (k - v / Af)`` with ``k = 0.25 + 0.75 a``, eccentric
  ``fv = (D Flen + 1) / (1 + D)`` with ``D = v (2 + 2/Af) / (k (Flen - 1))``,
  and the linear extrapolations below ``fv = 0`` (clipped to 0) and above
  ``fv = fv_linear_extrap_threshold * Flen``;
* the pennation model with constant thickness (fixed width):
  ``h = lopt sin(alpha_opt)``, fibre length ``lm = sqrt(h^2 + (lMT - lTs)^2)``
  for a rigid tendon, ``sin(alpha) = h / lm`` (capped at the maximum
  pennation angle), fibre velocity ``vm = vMT cos(alpha)``;
* the rigid-tendon active fibre force along the tendon at activation ``a``
  that StaticOptimization uses as a muscle's strength
  (``calcInextensibleTendonActiveFiberForce``):
  ``Fmax a fal(lm / lopt) fv(vm / (lopt vmax)) cos(alpha)`` (0 when the fibre is
  shorter than the model's minimum fibre length).

Millard2012EquilibriumMuscle (OpenSim 4.6, ``Millard2012EquilibriumMuscle.cpp``): the same
fixed-width pennation model; its active force-length and force-velocity curves are quintic Bezier
curves built from the muscle's ``ActiveForceLengthCurve`` and ``ForceVelocityCurve``
(:mod:`footms.engine.bezier_curves`); its rigid-tendon active fibre force
(``calcInextensibleTendonActiveFiberForce`` through ``calcActiveFiberForceAlongTendon``) is
``Fmax a fal(lceN) fv(vN) cos(phi)`` with the fibre velocity ``vMT cos(alpha)`` from the pennation
angle ``alpha`` of the fibre length, and ``phi`` the pennation model's angle at the *normalized*
fibre length ``lceN`` (OpenSim passes ``lceN`` where the pennation model expects metres: footms
gives the same numbers); 0 when the fibre is not longer than the muscle's minimum fibre length,
the larger of ``min_norm_active_fiber_length lopt`` and the pennation model's minimum.

Other muscle types: :func:`muscle_parameters` raises :class:`NotImplementedError` naming them.
"""
from __future__ import annotations

import contextlib
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any, Union

from footms.engine.bezier_curves import SegmentedCurve, active_force_length_curve, force_velocity_curve

import numpy as np

try:  # casadi is a dependency of footms, but keep NumPy use importable without it
    import casadi as ca
except ImportError:  # pragma: no cover
    ca = None

__all__ = [
    "FixedWidthPennation",
    "MillardParameters",
    "MuscleParameters",
    "ThelenParameters",
    "SUPPORTED_MUSCLE_TYPES",
    "muscle_parameters",
    "thelen_active_force_length",
    "thelen_passive_force_length",
    "thelen_fv",
    "thelen_dlceN",
    "fixed_width_fiber_length",
    "fixed_width_pennation_angle",
    "rigid_tendon_active_force",
    "rigid_tendon_active_forces",
    "rigid_tendon_state",
]

SUPPORTED_MUSCLE_TYPES = ("Thelen2003Muscle", "Millard2012EquilibriumMuscle")

# Thelen2003Muscle defaults of OpenSim 4.6 (constructProperties)
_DEFAULTS = {
    "FmaxTendonStrain": 0.04,
    "FmaxMuscleStrain": 0.6,
    "KshapeActive": 0.45,
    "KshapePassive": 5.0,
    "Af": 0.25,
    "Flen": 1.4,
    "fv_linear_extrap_threshold": 0.95,
    "maximum_pennation_angle": math.acos(0.1),
    "minimum_activation": 0.01,
}


def _is_casadi(*xs: Any) -> bool:
    return ca is not None and any(isinstance(x, (ca.SX, ca.MX, ca.DM)) for x in xs)


def _where(cond, a, b, sym: bool):
    return ca.if_else(cond, a, b) if sym else np.where(cond, a, b)


def _exp(x, sym: bool):
    return ca.exp(x) if sym else np.exp(x)


_SIGNIFICANT_REAL = 2.220446049250313e-16 ** 0.875  # SimTK::SignificantReal (eps^7/8)


class FixedWidthPennation:
    """OpenSim's MuscleFixedWidthPennationModel geometry of a muscle's parameters (a mixin).

    Needs the attributes ``optimal_fiber_length`` (m), ``pennation_angle_at_optimal`` and
    ``maximum_pennation_angle`` (rad).
    """

    @property
    def parallelogram_height(self) -> float:
        """Constant fibre thickness ``lopt sin(alpha_opt)``, m."""
        return self.optimal_fiber_length * math.sin(self.pennation_angle_at_optimal)

    @property
    def pennation_minimum_fiber_length(self) -> float:
        """The pennation model's minimum fibre length (at the maximum pennation angle, or 1 % of lopt), m."""
        if self.maximum_pennation_angle > _SIGNIFICANT_REAL:
            return self.parallelogram_height / math.sin(self.maximum_pennation_angle)
        return 0.01 * self.optimal_fiber_length


@dataclass(frozen=True)
class ThelenParameters(FixedWidthPennation):
    """Parameters of one Thelen2003Muscle (SI: N, m, rad, optimal lengths/s).

    ``min_control``/``max_control`` are the activation bounds StaticOptimization
    uses (OpenSim's default ``min_control`` is ``minimum_activation``, 0.01).
    """

    name: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle_at_optimal: float = 0.0
    max_contraction_velocity: float = 10.0
    KshapeActive: float = _DEFAULTS["KshapeActive"]
    KshapePassive: float = _DEFAULTS["KshapePassive"]
    FmaxMuscleStrain: float = _DEFAULTS["FmaxMuscleStrain"]
    FmaxTendonStrain: float = _DEFAULTS["FmaxTendonStrain"]
    Af: float = _DEFAULTS["Af"]
    Flen: float = _DEFAULTS["Flen"]
    fv_linear_extrap_threshold: float = _DEFAULTS["fv_linear_extrap_threshold"]
    maximum_pennation_angle: float = _DEFAULTS["maximum_pennation_angle"]
    minimum_activation: float = _DEFAULTS["minimum_activation"]
    min_control: float = _DEFAULTS["minimum_activation"]
    max_control: float = 1.0

    @property
    def minimum_fiber_length(self) -> float:
        """OpenSim's minimum fibre length (the pennation model's), m."""
        return self.pennation_minimum_fiber_length

    @property
    def minimum_fiber_length_along_tendon(self) -> float:
        """m."""
        return self.minimum_fiber_length * math.cos(self.maximum_pennation_angle)


#: OpenSim 4.6's defaults of Millard2012EquilibriumMuscle's two curves (constructProperties)
MILLARD_CURVE_DEFAULTS = {
    "ActiveForceLengthCurve": {"min_norm_active_fiber_length": 0.47 - 0.0259, "transition_norm_fiber_length": 0.73,
                               "max_norm_active_fiber_length": 1.8123, "shallow_ascending_slope": 0.8616,
                               "minimum_value": 0.1},
    "ForceVelocityCurve": {"concentric_slope_at_vmax": 0.0, "concentric_slope_near_vmax": 0.25, "isometric_slope": 5.0,
                           "eccentric_slope_at_vmax": 0.0, "eccentric_slope_near_vmax": 0.15,
                           "max_eccentric_velocity_force_multiplier": 1.4, "concentric_curviness": 0.6,
                           "eccentric_curviness": 0.9},
}


@dataclass(frozen=True)
class MillardParameters(FixedWidthPennation):
    """Parameters of one Millard2012EquilibriumMuscle for a rigid tendon (SI: N, m, rad).

    ``fal`` and ``fv`` are its active force-length and force-velocity curves;
    ``min_norm_active_fiber_length`` the start of the active force-length curve's ascending limb.
    ``min_control`` is ``minimum_activation`` (OpenSim sets it so), the lower bound
    StaticOptimization uses.
    """

    name: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    fal: SegmentedCurve
    fv: SegmentedCurve
    min_norm_active_fiber_length: float
    pennation_angle_at_optimal: float = 0.0
    max_contraction_velocity: float = 10.0
    maximum_pennation_angle: float = math.acos(0.1)
    minimum_activation: float = 0.01
    min_control: float = 0.01
    max_control: float = 1.0

    @property
    def minimum_fiber_length(self) -> float:
        """The muscle's minimum fibre length: the larger of the active curve's and the pennation model's, m."""
        return max(_SIGNIFICANT_REAL, self.min_norm_active_fiber_length * self.optimal_fiber_length,
                   self.pennation_minimum_fiber_length)

    def active_force(self, lMT, vMT, activation=1.0) -> np.ndarray:
        """Rigid-tendon active fibre force along the tendon (N) at path length ``lMT`` (m) and speed ``vMT`` (m/s).

        OpenSim's ``calcInextensibleTendonActiveFiberForce(s, activation)`` (see the module's notes).
        """
        lMT = np.asarray(lMT, dtype=float)
        vMT = np.asarray(vMT, dtype=float)
        lopt = self.optimal_fiber_length
        lce = fixed_width_fiber_length(lMT, self)
        dlce = vMT * np.cos(fixed_width_pennation_angle(lce, self))
        a = np.clip(activation, self.minimum_activation, 1.0)
        fal = self.fal(lce / lopt)
        fv = self.fv(dlce / (lopt * self.max_contraction_velocity))
        # OpenSim's pennation angle of the normalized fibre length (see the module's notes)
        force = self.max_isometric_force * (a * fal * fv) * np.cos(fixed_width_pennation_angle(lce / lopt, self))
        return np.where((lce > self.minimum_fiber_length) & ~np.isnan(dlce), force, 0.0 * force)


def _curve_values(muscle, tag: str) -> dict[str, float]:
    """The properties of the muscle's ``tag`` curve object (its XML in ``extra_xml``), over OpenSim's defaults."""
    values = dict(MILLARD_CURVE_DEFAULTS[tag])
    for text in muscle.extra_xml:
        if text.lstrip().startswith("<" + tag):
            el = ET.fromstring(text)
            for child in el:
                if child.tag in values and (child.text or "").strip():
                    values[child.tag] = float(child.text)
    return values


def _millard_parameters(muscle) -> MillardParameters:
    fl = _curve_values(muscle, "ActiveForceLengthCurve")
    fvp = _curve_values(muscle, "ForceVelocityCurve")
    try:
        fal = active_force_length_curve(fl["min_norm_active_fiber_length"], fl["transition_norm_fiber_length"], 1.0,
                                        fl["max_norm_active_fiber_length"], fl["minimum_value"],
                                        fl["shallow_ascending_slope"], 1.0)
        fv = force_velocity_curve(fvp["max_eccentric_velocity_force_multiplier"], fvp["concentric_slope_at_vmax"],
                                  fvp["concentric_slope_near_vmax"], fvp["isometric_slope"],
                                  fvp["eccentric_slope_at_vmax"], fvp["eccentric_slope_near_vmax"],
                                  fvp["concentric_curviness"], fvp["eccentric_curviness"])
    except ValueError as e:
        raise ValueError(f"muscle {muscle.name!r}: {e}") from None
    min_act = muscle.prop("minimum_activation", 0.01)
    return MillardParameters(
        name=muscle.name,
        max_isometric_force=float(muscle.max_isometric_force),
        optimal_fiber_length=float(muscle.optimal_fiber_length),
        tendon_slack_length=float(muscle.tendon_slack_length),
        fal=fal, fv=fv, min_norm_active_fiber_length=fl["min_norm_active_fiber_length"],
        pennation_angle_at_optimal=float(muscle.pennation_angle_at_optimal),
        max_contraction_velocity=float(muscle.max_contraction_velocity),
        maximum_pennation_angle=muscle.prop("maximum_pennation_angle", math.acos(0.1)),
        minimum_activation=min_act,
        min_control=min_act,
        max_control=muscle.prop("max_control", 1.0),
    )


MuscleParameters = Union[ThelenParameters, MillardParameters]


def muscle_parameters(muscle) -> MuscleParameters:
    """:class:`ThelenParameters` or :class:`MillardParameters` of a :class:`footms.model.Muscle`.

    Properties absent from the file take OpenSim 4.6's defaults of the muscle's type. Raises
    :class:`NotImplementedError` for any other muscle type (Schutte1993Muscle, ...), naming it.
    """
    if muscle.type == "Millard2012EquilibriumMuscle":
        return _millard_parameters(muscle)
    if muscle.type not in SUPPORTED_MUSCLE_TYPES:
        raise NotImplementedError(
            f"muscle {muscle.name!r} is a {muscle.type}; footms' muscle curves cover "
            f"{', '.join(SUPPORTED_MUSCLE_TYPES)} only (convert the model's muscles to "
            "Thelen2003Muscle, or add the curves of this type to footms.engine.muscle_curves)"
        )
    p = {k: muscle.prop(k, v) for k, v in _DEFAULTS.items()}
    min_act = p["minimum_activation"]
    return ThelenParameters(
        name=muscle.name,
        max_isometric_force=float(muscle.max_isometric_force),
        optimal_fiber_length=float(muscle.optimal_fiber_length),
        tendon_slack_length=float(muscle.tendon_slack_length),
        pennation_angle_at_optimal=float(muscle.pennation_angle_at_optimal),
        max_contraction_velocity=float(muscle.max_contraction_velocity),
        KshapeActive=p["KshapeActive"], KshapePassive=p["KshapePassive"],
        FmaxMuscleStrain=p["FmaxMuscleStrain"], FmaxTendonStrain=p["FmaxTendonStrain"],
        Af=p["Af"], Flen=p["Flen"],
        fv_linear_extrap_threshold=p["fv_linear_extrap_threshold"],
        maximum_pennation_angle=p["maximum_pennation_angle"],
        minimum_activation=min_act,
        min_control=muscle.prop("min_control", min_act),
        max_control=muscle.prop("max_control", 1.0),
    )


# ------------------------------------------------------------------ curves
def thelen_active_force_length(lceN, KshapeActive: float = _DEFAULTS["KshapeActive"]):
    """Active force-length multiplier (dimensionless) at normalized fibre length ``lceN``."""
    sym = _is_casadi(lceN)
    x = (lceN - 1.0) * (lceN - 1.0)
    return _exp(-x / KshapeActive, sym)


def thelen_passive_force_length(lceN, KshapePassive: float = _DEFAULTS["KshapePassive"],
                                FmaxMuscleStrain: float = _DEFAULTS["FmaxMuscleStrain"]):
    """Passive force-length multiplier (of Fmax) at ``lceN``; 0 for ``lceN <= 1``."""
    sym = _is_casadi(lceN)
    val = (_exp(KshapePassive * (lceN - 1.0) / FmaxMuscleStrain, sym) - 1.0) / (math.exp(KshapePassive) - 1.0)
    return _where(lceN > 1.0, val, 0.0 * lceN, sym)


def _fv_constants(a, Af: float, Flen: float, thresh: float):
    k = 0.25 + 0.75 * a
    c = (2.0 + 2.0 / Af) / (Flen - 1.0)  # eccentric: dlceN = k (f-1) / (c (Flen - f))
    f0 = thresh * Flen
    bn = c * (Flen - f0)
    dlce0 = k * (f0 - 1.0) / bn
    slope = k / bn + k * (f0 - 1.0) * c / (bn * bn)  # d dlceN / d f at f0 (db/df = -c)
    return k, c, f0, dlce0, slope


def thelen_dlceN(fv, activation=1.0, Af: float = _DEFAULTS["Af"], Flen: float = _DEFAULTS["Flen"],
                 fv_linear_extrap_threshold: float = _DEFAULTS["fv_linear_extrap_threshold"]):
    """Normalized fibre velocity (``v / (lopt vmax)``, + lengthening) of a force-velocity multiplier.

    OpenSim's ``Thelen2003Muscle::calcdlceN`` written for ``fv = Fm / (a fal)``
    (it does not depend on ``fal``).
    """
    sym = _is_casadi(fv, activation)
    k, c, f0, dlce0, slope = _fv_constants(activation, Af, Flen, fv_linear_extrap_threshold)
    conc = k * (fv - 1.0) / (1.0 + fv / Af)
    ecc = k * (fv - 1.0) / (c * (Flen - fv))
    lin_lo = -k + k * (1.0 + 1.0 / Af) * fv  # from fv = 0
    lin_hi = dlce0 + slope * (fv - f0)
    inner = _where(fv <= 1.0, conc, ecc, sym)
    return _where(fv <= 0.0, lin_lo, _where(fv >= f0, lin_hi, inner, sym), sym)


def thelen_fv(dlceN, activation=1.0, Af: float = _DEFAULTS["Af"], Flen: float = _DEFAULTS["Flen"],
              fv_linear_extrap_threshold: float = _DEFAULTS["fv_linear_extrap_threshold"]):
    """Force-velocity multiplier at normalized fibre velocity ``dlceN`` (+ lengthening).

    ``dlceN`` (``v / (lopt vmax)``, dimensionless) and ``activation`` (0..1):
    floats, arrays of one shape, or CasADi expressions; the result has their
    shape (dimensionless).

    The exact inverse of :func:`thelen_dlceN` (OpenSim's ``calcfvInv``, which
    clips negative results to 0): 1 at rest, 0 at ``dlceN <= -(0.25 + 0.75 a)``,
    rising towards ``Flen`` when lengthening and linear beyond
    ``fv_linear_extrap_threshold * Flen``.
    """
    sym = _is_casadi(dlceN, activation)
    k, c, f0, dlce0, slope = _fv_constants(activation, Af, Flen, fv_linear_extrap_threshold)
    v = dlceN if sym else np.asarray(dlceN, dtype=float)
    with contextlib.nullcontext() if sym else np.errstate(divide="ignore", invalid="ignore"):
        conc = (k + v) / (k - v / Af)
        D = v * c / k
        ecc = (D * Flen + 1.0) / (1.0 + D)
        lin_hi = f0 + (v - dlce0) / slope
        conc = _where(v <= -k, 0.0 * v, conc, sym)
        res = _where(v <= 0.0, conc, _where(v >= dlce0, lin_hi, ecc, sym), sym)
    return ca.fmax(res, 0.0) if sym else np.maximum(res, 0.0)


# ------------------------------------------------------------------ pennation
def fixed_width_fiber_length(lMT, p: "ThelenParameters | MillardParameters"):
    """Fibre length (m) for muscle-tendon length ``lMT`` (m) and a rigid tendon.

    ``sqrt(h^2 + (lMT - lTs)^2)``, or the pennation model's minimum fibre length when the fibre
    along the tendon is shorter than its minimum (OpenSim's ``calcFiberLength``).
    """
    sym = _is_casadi(lMT)
    h = p.parallelogram_height
    lmin = p.pennation_minimum_fiber_length
    at = lMT - p.tendon_slack_length
    full = (ca.sqrt if sym else np.sqrt)(h * h + at * at)
    return _where(at >= lmin * math.cos(p.maximum_pennation_angle), full, lmin + 0.0 * at, sym)


def fixed_width_pennation_angle(lm, p: "ThelenParameters | MillardParameters"):
    """Pennation angle (rad) at fibre length ``lm`` (m): ``asin(h / lm)``, capped (OpenSim's
    ``calcPennationAngle``; the maximum angle at or below the pennation model's minimum length)."""
    sym = _is_casadi(lm)
    if p.pennation_angle_at_optimal <= 2.220446049250313e-16:
        return 0.0 * lm
    smax = math.sin(p.maximum_pennation_angle)
    lmin = p.pennation_minimum_fiber_length
    if sym:
        s = p.parallelogram_height / lm
        ok = ca.logic_and(lm > lmin, s < smax)
        return ca.if_else(ok, ca.asin(ca.fmin(s, 1.0)), p.maximum_pennation_angle + 0.0 * lm)
    lm = np.asarray(lm, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = p.parallelogram_height / lm
        ok = (lm > lmin) & (s < smax)
        return np.where(ok, np.arcsin(np.clip(s, -1.0, 1.0)), p.maximum_pennation_angle)


def rigid_tendon_state(lMT, vMT, p: ThelenParameters):
    """Fibre length (m), pennation angle (rad) and normalized fibre velocity for a rigid tendon.

    ``vMT`` is the muscle-tendon lengthening speed, m/s. The normalized
    velocity is ``vMT cos(alpha) / (lopt vmax)`` (OpenSim's
    ``calcFiberVelocity`` with zero tendon velocity).
    """
    sym = _is_casadi(lMT, vMT)
    lm = fixed_width_fiber_length(lMT, p)
    phi = fixed_width_pennation_angle(lm, p)
    cos = ca.cos if sym else np.cos
    vN = vMT * cos(phi) / (p.optimal_fiber_length * p.max_contraction_velocity)
    return lm, phi, vN


def rigid_tendon_active_force(lMT, vMT, p: ThelenParameters, activation=1.0):
    """Active fibre force along the tendon (N) with a rigid tendon.

    OpenSim's ``Thelen2003Muscle::calcInextensibleTendonActiveFiberForce``:
    ``Fmax a fal fv cos(alpha)`` with ``a`` clamped to
    ``[minimum_activation, 1]``, the fibre length clamped at its minimum for
    ``fal``, and 0 when the fibre is not longer than its minimum.
    StaticOptimization calls it with ``a = 1``: the force a muscle makes per
    unit activation.

    Parameters
    ----------
    lMT : muscle-tendon (path) length, m
    vMT : path lengthening speed, m/s
    p : ThelenParameters
    activation : float or expression
    """
    sym = _is_casadi(lMT, vMT, activation)
    if sym:
        a = ca.fmin(ca.fmax(activation, p.minimum_activation), 1.0)
    else:
        a = np.clip(activation, p.minimum_activation, 1.0)
    lm, phi, vN = rigid_tendon_state(lMT, vMT, p)
    lmin = p.minimum_fiber_length
    lclamp = ca.fmax(lm, lmin) if sym else np.maximum(lm, lmin)
    fal = thelen_active_force_length(lclamp / p.optimal_fiber_length, p.KshapeActive)
    fv = thelen_fv(vN, a, p.Af, p.Flen, p.fv_linear_extrap_threshold)
    cos = ca.cos if sym else np.cos
    force = p.max_isometric_force * a * fal * fv * cos(phi)
    return _where(lm > lmin, force, 0.0 * force, sym)


def rigid_tendon_active_forces(lMT: np.ndarray, vMT: np.ndarray, params, activation=1.0) -> np.ndarray:
    """:func:`rigid_tendon_active_force` of many muscles at once (NumPy), the same numbers.

    Parameters
    ----------
    lMT : (N, m) float
        Muscle-tendon (path) lengths, m, one column per muscle.
    vMT : (N, m) float
        Path lengthening speeds, m/s.
    params : sequence of m ThelenParameters or MillardParameters
    activation : float or (m,) or (N, m) float
        Clamped to ``[minimum_activation, 1]`` per muscle.

    Returns
    -------
    (N, m) float
        Active fibre force along the tendon, N (0 where the fibre is not
        longer than its minimum).
    """
    params = list(params)
    lMT = np.asarray(lMT, dtype=float)
    vMT = np.asarray(vMT, dtype=float)
    if lMT.ndim != 2 or lMT.shape != vMT.shape or lMT.shape[1] != len(params):
        raise ValueError(f"expected lMT and vMT of shape (N, {len(params)}), got {lMT.shape} and {vMT.shape}")
    if any(isinstance(p, MillardParameters) for p in params):
        act = np.broadcast_to(np.asarray(activation, dtype=float), lMT.shape)
        out = np.zeros(lMT.shape)
        thelen = [j for j, p in enumerate(params) if not isinstance(p, MillardParameters)]
        if thelen:
            out[:, thelen] = rigid_tendon_active_forces(lMT[:, thelen], vMT[:, thelen], [params[j] for j in thelen],
                                                        act[:, thelen])
        for j, p in enumerate(params):
            if isinstance(p, MillardParameters):
                out[:, j] = p.active_force(lMT[:, j], vMT[:, j], act[:, j])
        return out

    def col(get) -> np.ndarray:
        return np.array([get(p) for p in params], dtype=float)

    lopt = col(lambda p: p.optimal_fiber_length)
    h = col(lambda p: p.parallelogram_height)
    lmin = col(lambda p: p.minimum_fiber_length)
    a = np.clip(activation, col(lambda p: p.minimum_activation), 1.0)
    # fibre length and pennation of the fixed-width model (fixed_width_fiber_length, _pennation_angle)
    at = lMT - col(lambda p: p.tendon_slack_length)
    lm = np.where(at >= col(lambda p: p.minimum_fiber_length_along_tendon), np.sqrt(h * h + at * at),
                  lmin + 0.0 * at)
    max_pen = col(lambda p: p.maximum_pennation_angle)
    with np.errstate(divide="ignore", invalid="ignore"):
        sin = h / lm
        ok = (lm > lmin) & (sin < col(lambda p: math.sin(p.maximum_pennation_angle)))
        phi = np.where(ok, np.arcsin(np.clip(sin, -1.0, 1.0)), max_pen)
    phi = np.where(col(lambda p: p.pennation_angle_at_optimal) <= 2.220446049250313e-16, 0.0 * lm, phi)
    vN = vMT * np.cos(phi) / (lopt * col(lambda p: p.max_contraction_velocity))
    fal = thelen_active_force_length(np.maximum(lm, lmin) / lopt, col(lambda p: p.KshapeActive))
    fv = thelen_fv(vN, a, col(lambda p: p.Af), col(lambda p: p.Flen), col(lambda p: p.fv_linear_extrap_threshold))
    force = col(lambda p: p.max_isometric_force) * a * fal * fv * np.cos(phi)
    return np.where(lm > lmin, force, 0.0 * force)
