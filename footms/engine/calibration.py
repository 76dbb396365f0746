"""Calibration of force-element parameters to target kinematics (seed 004), by direct collocation.

Seed 004 calibrates the stiffness and damping of its joint torque functions
so that the simulated stance (heel strike to full forefoot load) follows
target joint angles. footms fits any parameters the generalized forces are
*linear* in (JointResistance / SpringGeneralizedForce / CoordinateLimitForce
stiffness and damping, contact stiffness of a volumetric contact, ...)::

    tau(q, u; theta) = tau_0(q, u) + sum_i theta_i B_i(q, u)

(the basis ``B_i`` comes from the element built with that parameter at 1
and the fitted ones at 0; linearity is checked numerically before the fit).

The optimal-control problem is direct collocation on the equations of motion
of :class:`~footms.engine.forward.ForwardDynamics` in implicit form
(:meth:`~footms.engine.forward.ForwardDynamics.implicit_function`): Radau IIA
collocation of degree ``degree`` on ``intervals_per_sample`` finite elements
per target sample, states ``x = (q_free, u_free)`` and free accelerations at
every collocation point, continuity between elements, the initial
coordinates fixed to the target's (initial speeds free or given), and the
objective the mean squared coordinate error at the target samples (plus an
optional ``regularization`` on the relative parameter change). IPOPT solves it
(CasADi ``nlpsol``, exact Hessian). For stiff contact, where a collocation
grid cannot follow the impact, ``scheme='shooting'`` integrates the same
DAE with IDAS at ``forward_accuracy`` and fits the parameters and initial
speeds as bounded non-linear least squares (single shooting; Gauss-Newton
trust region, scipy's ``least_squares``, the Jacobian by forward
differences of IDAS runs with step sqrt(``forward_accuracy``): one
simulation per unknown, where IDAS' own forward sensitivities cost about 30
on a contact model and IPOPT with L-BFGS on adjoint gradients needed
hundreds of iterations). The fitted model is then simulated
forward (the variable-step integrator) and its RMS error per target
coordinate reported, so the reported fit is that of a real simulation.

Units: SI (s, rad, m, N·m·s/rad ...); the RMS errors are rad or m.
"""
from __future__ import annotations

import copy
import math
import time as _time
from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence

import casadi as ca
import numpy as np
import scipy.optimize

from footms.model import Model

from footms.engine.forces import ForceSet
from footms.engine.forward import ForwardDynamics, ForwardResult

__all__ = ["CalibrationParameter", "CalibrationResult", "calibrate"]


@dataclass
class CalibrationParameter:
    """One parameter to fit: ``attribute`` of force element ``element``.

    ``initial`` (default: the model's value), ``lower``/``upper`` bounds (SI).
    """

    element: str
    attribute: str
    initial: Optional[float] = None
    lower: float = 0.0
    upper: float = math.inf

    @property
    def key(self) -> str:
        """``element.attribute``: the parameter's name in the results."""
        return f"{self.element}.{self.attribute}"


@dataclass
class CalibrationResult:
    """A finished calibration.

    Attributes
    ----------
    parameters : dict of str to float
        Fitted values by ``element.attribute`` (SI).
    initial : dict of str to float
        The starting values.
    rms : dict of str to float
        RMS error per target coordinate of the forward simulation of the
        fitted model against the target (rad or m).
    rms_initial : dict of str to float
        The same for the model with the initial parameters.
    model : Model
        A copy of the model with the fitted values.
    forward : ForwardResult
        The fitted model's simulation on the target times.
    initial_speeds : dict of str to float
        Initial speeds of the free coordinates (fitted or given), rad/s or m/s.
    success : bool
    status : str
        The optimizer's return status (IPOPT, or least squares for shooting).
    iterations : int
    seconds : float
        Wall time of the NLP solve, s.
    """

    parameters: dict[str, float]
    initial: dict[str, float]
    rms: dict[str, float]
    rms_initial: dict[str, float]
    model: Model
    forward: ForwardResult
    initial_speeds: dict[str, float]
    success: bool
    status: str
    iterations: int
    seconds: float
    notes: list[str] = field(default_factory=list)


def _element(model: Model, name: str):
    for el in model.forces:
        if el.name == name:
            return el
    raise ValueError(f"calibration: model '{model.name}' has no force element '{name}'; its force "
                     f"elements: {', '.join(e.name for e in model.forces) or 'none'}")


def _with(el, values: Mapping[str, float]):
    e = copy.deepcopy(el)
    for k, v in values.items():
        if not hasattr(e, k):
            raise ValueError(f"calibration: force element '{el.name}' ({type(el).__name__}) has no "
                             f"parameter '{k}'")
        object.__setattr__(e, k, float(v))
    return e


def _basis(fd: ForwardDynamics, params: Sequence[CalibrationParameter]):
    """(tau_0 (q, u) -> nq, basis (q, u) -> nq x n): the fitted elements' generalized forces."""
    km = fd.km
    u = ca.SX.sym("u", km.nq)
    by_el: dict[str, list[int]] = {}
    for i, p in enumerate(params):
        by_el.setdefault(p.element, []).append(i)
    tau0 = ca.SX.zeros(km.nq, 1)
    cols = [None] * len(params)
    for name, idx in by_el.items():
        el = _element(fd.model, name)
        zero = {params[i].attribute: 0.0 for i in idx}
        base = ForceSet(km, qd=u, elements=[_with(el, zero)]).tau_expr
        tau0 = tau0 + base
        for i in idx:
            one = dict(zero, **{params[i].attribute: 1.0})
            cols[i] = ForceSet(km, qd=u, elements=[_with(el, one)]).tau_expr - base
        # the generalized force must be linear in the fitted parameters: check at random states
        two = {params[i].attribute: 2.0 + i for i in idx}
        t2 = ForceSet(km, qd=u, elements=[_with(el, two)]).tau_expr
        lin = base + sum((2.0 + i) * cols[i] for i in idx)
        f = ca.Function("linearity", [km.q, u], [t2 - lin, t2])
        rng = np.random.default_rng(0)
        q0 = fd.model.default_q()
        for _ in range(3):
            qq = q0 + rng.uniform(-0.2, 0.2, km.nq)
            uu = rng.uniform(-1.0, 1.0, km.nq)
            d, ref = (np.asarray(v).reshape(-1) for v in f(qq, uu))
            if np.abs(d).max() > 1e-9 * max(1.0, np.abs(ref).max()):
                raise ValueError(
                    f"calibration: the force of '{name}' is not linear in "
                    f"{', '.join(params[i].attribute for i in idx)}; only parameters the force is "
                    "linear in (stiffness, damping, ...) can be calibrated")
    B = ca.horzcat(*cols) if cols else ca.SX(km.nq, 0)
    return ca.Function("fitted_forces", [km.q, u], [tau0, B], ["q", "u"], ["tau0", "B"])


def _radau(d: int):
    tau = np.append(0.0, ca.collocation_points(d, "radau"))
    C = np.zeros((d + 1, d + 1))
    for j in range(d + 1):
        coeff = np.zeros(d + 1)
        coeff[j] = 1.0
        poly = np.poly1d([1.0])
        for r in range(d + 1):
            if r != j:
                poly *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        dp = np.polyder(poly)
        for r in range(d + 1):
            C[j, r] = dp(tau[r])
    return tau, C


def calibrate(model: Model, time, target: Mapping[str, np.ndarray], parameters: Sequence[CalibrationParameter],
              *, q0: Optional[Mapping[str, float]] = None, u0: Optional[Mapping[str, float]] = None,
              free_initial_speeds: bool = True, locked: Sequence[str] = (),
              prescribed: Optional[Mapping[str, object]] = None, gravity_scale: float = 1.0,
              ignore: Sequence[str] = (), intervals_per_sample: int = 1, degree: int = 3,
              regularization: float = 0.0, max_iter: int = 300, tol: float = 1e-10,
              forward_accuracy: float = 1e-8, method: str = "cvodes", hessian: str = "exact",
              scheme: str = "collocation", verbose: bool = False) -> CalibrationResult:
    """Fit force-element parameters so the simulated coordinates follow ``target``.

    Parameters
    ----------
    model : Model
        With the force elements to calibrate in ``model.forces``.
    time : (N,) float, s
        Uniform sample times of the target (the simulation spans them).
    target : mapping of str to (N,) float
        Target values of some free coordinates (rad, m).
    parameters : sequence of CalibrationParameter
    q0, u0 : mapping of str to float, optional
        Initial coordinates and speeds (SI) of coordinates without a target
        (targeted coordinates start at their target's first value); defaults
        the model's.
    free_initial_speeds : bool
        Fit the initial speeds of the targeted coordinates too (their start
        from ``u0`` or the target's finite difference); otherwise fixed.
    locked, prescribed, gravity_scale, ignore
        As :class:`~footms.engine.forward.ForwardDynamics`.
    intervals_per_sample, degree : int
        Collocation finite elements per target sample and Radau degree.
    regularization : float
        Weight on ``sum ((theta - theta_initial) / scale)^2``.
    max_iter, tol : IPOPT's iteration limit and tolerance.
    forward_accuracy, method : the final forward simulation's integrator.
    scheme : {'collocation', 'shooting'}
        Direct collocation (smooth models: fast, exact Hessian) or single
        shooting through IDAS (stiff contact, where a collocation grid cannot
        follow the impact; few unknowns, Gauss-Newton least squares; there
        ``max_iter`` bounds the simulations and ``tol`` the relative change
        of the cost and the step, at least 1e-8).
    hessian : {'exact', 'limited-memory'}
        IPOPT's Hessian: exact second derivatives (small models: few
        iterations) or L-BFGS (large models: much cheaper iterations).
    verbose : bool
        Print IPOPT's iterations and a timing line per phase.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ValueError
        Unknown elements, coordinates or parameters; a parameter the force is
        not linear in; a non-uniform time grid.
    """
    t = np.asarray(time, dtype=float).reshape(-1)
    if t.size < 3:
        raise ValueError("calibration: need at least 3 target samples")
    dt = float(t[1] - t[0])
    if not (dt > 0) or np.abs(np.diff(t) - dt).max() > 1e-9:
        raise ValueError("calibration: target times must be uniform and increasing")
    if not parameters:
        raise ValueError("calibration: no parameters to fit")
    keys = [p.key for p in parameters]
    if len(set(keys)) != len(keys):
        raise ValueError(f"calibration: parameters listed twice: {keys}")
    init = []
    for p in parameters:
        el = _element(model, p.element)
        if not hasattr(el, p.attribute):
            raise ValueError(f"calibration: force element '{p.element}' ({type(el).__name__}) has no "
                             f"parameter '{p.attribute}'")
        init.append(float(getattr(el, p.attribute) if p.initial is None else p.initial))
    init = np.asarray(init)
    scale = np.where(np.abs(init) > 0, np.abs(init), 1.0)
    fitted_names = sorted({p.element for p in parameters})
    fd = ForwardDynamics(model, gravity_scale=gravity_scale, locked=locked, prescribed=prescribed,
                         ignore=list(ignore) + fitted_names)
    full = ForwardDynamics(model, gravity_scale=gravity_scale, locked=locked, prescribed=prescribed,
                           ignore=ignore)
    for c in target:
        if c not in fd.free:
            raise ValueError(f"calibration: target coordinate '{c}' is not a free coordinate of model "
                             f"'{model.name}' (free: {', '.join(fd.free)})")
    nf = len(fd.free)
    tgt_idx = [fd.free.index(c) for c in target]
    Y = np.column_stack([np.asarray(target[c], dtype=float).reshape(-1) for c in target])
    if Y.shape[0] != t.size:
        raise ValueError(f"calibration: target curves have {Y.shape[0]} samples, times {t.size}")
    # initial state: targeted coordinates at their first value, speeds from the curves
    q_init = dict(q0 or {})
    u_init = dict(u0 or {})
    for j, c in enumerate(target):
        q_init[c] = float(Y[0, j])
        if c not in u_init:
            u_init[c] = float((-3 * Y[0, j] + 4 * Y[1, j] - Y[2, j]) / (2 * dt))
    qfull, ufull = full.initial_state(q_init, u_init)
    p_vec = full.parameters(t[0], qfull)
    x_start = np.r_[qfull[fd.free_index], ufull[fd.free_index]]
    # warm start: the model with the initial parameters
    model0 = _model_with(model, parameters, init)
    guess = ForwardDynamics(model0, gravity_scale=gravity_scale, locked=locked, prescribed=prescribed,
                            ignore=ignore).simulate(q_init, u_init, (t[0], t[-1]), dt,
                                                    method=method, accuracy=forward_accuracy)

    t_build = _time.perf_counter()
    F = fd.implicit_function()
    Fb = _basis(fd, parameters)
    lo = np.array([p.lower for p in parameters]) / scale
    hi = np.array([p.upper for p in parameters]) / scale
    free_u = tgt_idx if free_initial_speeds else []
    if scheme not in ("collocation", "shooting"):
        raise ValueError(f"calibration: scheme '{scheme}': use collocation or shooting")
    ts = _time.perf_counter()
    notes = []
    if scheme == "collocation":
        s_val, u_start, stats, success, note = _collocation(
            F, Fb, nf, fd.nq, p_vec, x_start, t, Y, tgt_idx, init, scale, lo, hi, free_u, guess,
            fd.free_index, intervals_per_sample, degree, regularization, max_iter, tol, hessian,
            verbose, t_build)
    else:
        s_val, u_start, stats, success, note = _shooting(
            F, Fb, nf, p_vec, x_start, t, Y, tgt_idx, init, scale, lo, hi, free_u, regularization,
            max_iter, tol, forward_accuracy, verbose)
    if note:
        notes.append(note)
    seconds = _time.perf_counter() - ts
    fitted = s_val * scale
    model1 = _model_with(model, parameters, fitted)
    u_fit = dict(u_init)
    for k, c in enumerate(fd.free):
        u_fit[c] = float(u_start[k])
    fwd = ForwardDynamics(model1, gravity_scale=gravity_scale, locked=locked, prescribed=prescribed,
                          ignore=ignore).simulate(q_init, u_fit, (t[0], t[-1]), dt, method=method,
                                                  accuracy=forward_accuracy)

    def rms(res):
        return {c: float(np.sqrt(np.mean((res.coordinate(c) - Y[:, j]) ** 2))) for j, c in enumerate(target)}

    return CalibrationResult(
        parameters=dict(zip(keys, map(float, fitted))), initial=dict(zip(keys, map(float, init))),
        rms=rms(fwd), rms_initial=rms(guess), model=model1, forward=fwd,
        initial_speeds={c: float(u_fit[c]) for c in fd.free}, success=success,
        status=str(stats.get("return_status", "")), iterations=int(stats.get("iter_count", 0)),
        seconds=seconds, notes=notes)


def _collocation(F, Fb, nf, nq, p_vec, x_start, t, Y, tgt_idx, init, scale, lo, hi, free_u, guess,
                 free_index, intervals_per_sample, degree, regularization, max_iter, tol, hessian, verbose,
                 t_build):
    """Radau direct collocation; (scaled parameters, initial speeds, stats, success, note)."""
    dt = float(t[1] - t[0])
    tau_c, C = _radau(degree)
    m = int(intervals_per_sample)
    K = (t.size - 1) * m
    h = dt / m
    opti = ca.Opti()
    s = opti.variable(len(init))
    theta = ca.DM(scale) * s
    X = [opti.variable(2 * nf, degree + 1) for _ in range(K)]
    A = [opti.variable(nf, degree) for _ in range(K)]
    xend = opti.variable(2 * nf)
    opti.subject_to(X[0][:nf, 0] == x_start[:nf])
    for k in range(nf):
        if k not in free_u:
            opti.subject_to(X[0][nf + k, 0] == x_start[nf + k])
    # the dynamics at every collocation point, evaluated in one mapped call
    n_pts = K * degree
    Fm = F.map(n_pts)
    Bm = Fb.map(n_pts)
    T_pts = ca.DM([(k + tau_c[j]) * h for k in range(K) for j in range(1, degree + 1)]).T
    Xp = ca.horzcat(*[X[k][:, 1:] for k in range(K)])
    Ap = ca.horzcat(*A)
    Pp = ca.repmat(ca.DM(p_vec), 1, n_pts)
    qdot, res, P, qf, uf = Fm(T_pts, Xp, Ap, Pp)
    tau0, Bt = Bm(qf, uf)
    for col in range(n_pts):
        Pc = P[:, col * nq:(col + 1) * nq]
        Bc = Bt[:, col * len(init):(col + 1) * len(init)]
        opti.subject_to(res[:, col] - Pc @ (tau0[:, col] + Bc @ theta) == 0)
    for k in range(K):
        for j in range(1, degree + 1):
            col = k * degree + (j - 1)
            xp = sum(C[r, j] * X[k][:, r] for r in range(degree + 1))
            opti.subject_to(xp == h * ca.vertcat(qdot[:, col], Ap[:, col]))
        nxt = X[k + 1][:, 0] if k + 1 < K else xend
        opti.subject_to(nxt == X[k][:, degree])
    # objective at the samples
    err = []
    for i in range(t.size):
        x_i = X[i * m][:, 0] if i * m < K else xend
        err.append(ca.vertcat(*[x_i[tgt_idx[j]] - Y[i, j] for j in range(len(tgt_idx))]))
    E = ca.vertcat(*err)
    J = ca.sumsqr(E) / t.size
    if regularization > 0:
        J = J + regularization * ca.sumsqr(s - 1.0)
    opti.minimize(J)
    for i in range(len(init)):
        if np.isfinite(lo[i]):
            opti.subject_to(s[i] >= lo[i])
        if np.isfinite(hi[i]):
            opti.subject_to(s[i] <= hi[i])
    # initial guess from the warm-start simulation
    opti.set_initial(s, init / scale)
    Xg = np.c_[guess.q[:, free_index], guess.u[:, free_index]]
    Ag = guess.udot[:, free_index]
    tg = guess.time - t[0]
    for k in range(K):
        tk = np.array([(k + tau_c[j]) * h for j in range(degree + 1)])
        opti.set_initial(X[k], np.column_stack([np.interp(tk, tg, Xg[:, i]) for i in range(2 * nf)]).T)
        opti.set_initial(A[k], np.column_stack([np.interp(tk[1:], tg, Ag[:, i]) for i in range(nf)]).T)
    opti.set_initial(xend, Xg[-1])
    if hessian not in ("exact", "limited-memory"):
        raise ValueError(f"calibration: hessian '{hessian}': use exact or limited-memory")
    opti.solver("ipopt", {"print_time": verbose, "ipopt.print_level": 5 if verbose else 0,
                          "ipopt.sb": "yes", "ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol),
                          "ipopt.hessian_approximation": hessian})
    if verbose:
        print(f"calibration: NLP built in {_time.perf_counter() - t_build:.3g} s "
              f"({K} intervals x {degree} points, {2 * nf + nf} unknowns per point)")
    note = ""
    try:
        sol = opti.solve()
        s_val = np.asarray(sol.value(s)).reshape(-1)
        u_start = np.asarray(sol.value(X[0][nf:, 0])).reshape(-1)
        stats = sol.stats()
        success = bool(stats.get("success", True))
    except RuntimeError as e:
        s_val = np.asarray(opti.debug.value(s)).reshape(-1)
        u_start = np.asarray(opti.debug.value(X[0][nf:, 0])).reshape(-1)
        stats = opti.stats()
        success = False
        note = f"IPOPT did not converge: {str(e).strip().splitlines()[-1]}"
    return s_val, u_start, stats, success, note


def _shooting(F, Fb, nf, p_vec, x_start, t, Y, tgt_idx, init, scale, lo, hi, free_u, regularization,
              max_iter, tol, accuracy, verbose):
    """Single shooting through IDAS, solved as bounded non-linear least squares.

    The residuals (coordinate errors at the target samples, / sqrt(N)) and their Jacobian with respect
    to the few unknowns (scaled parameters, free initial speeds) come from IDAS and its forward
    sensitivities; a Gauss-Newton trust-region method with bounds (scipy's ``least_squares``,
    ``trf``) takes the steps: a handful of iterations where L-BFGS needed hundreds.
    Returns (scaled parameters, initial speeds, stats, success, note).
    """
    npar = len(init)
    x = ca.MX.sym("x", 2 * nf)
    a = ca.MX.sym("a", nf)
    th = ca.MX.sym("theta", npar)
    tt = ca.MX.sym("t")
    qdot, res, P, q, u = F(tt, x, a, ca.DM(p_vec))
    tau0, B = Fb(q, u)
    dae = {"x": x, "z": a, "p": th, "t": tt, "ode": ca.vertcat(qdot, a),
           "alg": res - P @ (tau0 + B @ th)}
    grid = list(np.asarray(t[1:] - t[0], dtype=float))
    integ = ca.integrator("calibration_shooting", "idas", dae, 0.0, grid,
                          {"reltol": accuracy, "abstol": accuracy, "max_num_steps": 20000,
                           "suppress_algebraic": True, "disable_internal_warnings": True})
    w = ca.MX.sym("w", npar + len(free_u))
    s = w[:npar]
    x0 = ca.MX(ca.DM(x_start))
    for k, i in enumerate(free_u):
        x0[nf + i] = w[npar + k]
    out = integ(x0=x0, z0=ca.DM.zeros(nf), p=ca.DM(scale) * s)
    xf = out["xf"]
    err = ca.vertcat(*[ca.vec(xf[tgt_idx[j], :].T - ca.DM(Y[1:, j])) for j in range(len(tgt_idx))])
    r = err / math.sqrt(Y.shape[0])
    if regularization > 0:
        r = ca.vertcat(r, math.sqrt(regularization) * (s - 1.0))
    fr = ca.Function("calibration_residual", [w], [r])
    counts = {"f": 0, "j": 0, "failed": 0}
    big = [None]
    last = [None, None]  # the point and residual of the last counted evaluation
    step = math.sqrt(accuracy)  # forward-difference step: the square root of the residuals' noise

    def fun(wv, count=True):
        counts["f"] += count
        try:
            v = np.asarray(fr(wv)).reshape(-1)
        except RuntimeError:  # the integrator failed at this trial point: reject the step
            v = None
        if v is None or not np.all(np.isfinite(v)):
            counts["failed"] += 1
            return big[0] if big[0] is not None else np.full(fr.size1_out(0), 1e3)
        if big[0] is None:
            big[0] = np.full(v.size, 10.0 * max(1.0, float(np.abs(v).max())))
        if count:
            last[0], last[1] = np.array(wv, dtype=float), v
        return v

    def jac(wv):
        # forward differences, one simulation per unknown (IDAS' own forward sensitivities cost
        # ~30 simulations per Jacobian on a contact model, its adjoints one per residual)
        counts["j"] += 1
        r0 = last[1] if last[0] is not None and np.array_equal(last[0], wv) else fun(wv, count=False)
        J = np.empty((r0.size, wv.size))
        for k in range(wv.size):
            h = step * max(1.0, abs(wv[k]))
            if wv[k] + h > ubw[k]:
                h = -h
            wk = wv.copy()
            wk[k] += h
            J[:, k] = (fun(wk, count=False) - r0) / h
        return J

    lbw = np.r_[np.where(np.isfinite(lo), lo, -np.inf), np.full(len(free_u), -np.inf)]
    ubw = np.r_[np.where(np.isfinite(hi), hi, np.inf), np.full(len(free_u), np.inf)]
    w0 = np.r_[init / scale, x_start[[nf + i for i in free_u]]]
    w0 = np.clip(w0, lbw, ubw)
    note = ""
    tic = _time.perf_counter()
    try:
        sol = scipy.optimize.least_squares(fun, w0, jac=jac, bounds=(lbw, ubw), method="trf", x_scale="jac",
                            ftol=max(tol, 1e-8), xtol=max(tol, 1e-8), gtol=max(tol, 1e-15), max_nfev=int(max_iter),
                            verbose=2 if verbose else 0)
        wv, success, status = sol.x, bool(sol.status > 0), sol.message
        iters = int(sol.njev)
    except RuntimeError as e:
        wv, success, iters = w0, False, 0
        status = note = f"shooting failed: {str(e).strip().splitlines()[-1]}"
    if verbose:
        print(f"calibration (shooting): {counts['f']} simulations, {counts['j']} Jacobians "
              f"({counts['failed']} failed trial points) in {_time.perf_counter() - tic:.3g} s")
    stats = {"return_status": status, "iter_count": iters, "success": success}
    u_start = np.asarray(x_start[nf:], dtype=float).copy()
    for k, i in enumerate(free_u):
        u_start[i] = wv[npar + k]
    return wv[:npar], u_start, stats, success, note


def _model_with(model: Model, parameters: Sequence[CalibrationParameter], values) -> Model:
    m = model.copy()
    for p, v in zip(parameters, values):
        for i, el in enumerate(m.forces):
            if el.name == p.element:
                m.forces[i] = _with(el, {p.attribute: float(v)})
    return m
