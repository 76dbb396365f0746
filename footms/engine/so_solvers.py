"""The per-frame problems of static optimization, and the solvers that solve them.

Every frame ``k`` asks for controls ``x`` (muscle activations, then actuator
controls) with ``B_k x = tau_k`` (generalized forces of the free coordinates)
and ``lb <= x <= ub``, minimizing ``sum |x|^p``, with an elastic slack on the
equalities so an infeasible frame still returns its best fit (reported by
:func:`footms.analyses.static_optimization.static_optimization`).
:func:`solve_frames` picks IPOPT (any exponent, batched or per frame with warm
start) or a CasADi QP plugin (PIQP, qpOASES, OSQP, ProxQP; exponent 2).

Units: controls dimensionless; ``tau`` in N·m (rotational) or N.
"""
from __future__ import annotations

import time as _time
from dataclasses import replace
from typing import Any, Optional

import casadi as ca
import numpy as np

from footms.util.settings import check_setting

#: the options object of :class:`footms.analyses.static_optimization.SOOptions` (exponent, solver,
#: tolerances, ...); typed loosely so the engine does not import the analysis
SOOptions = Any

__all__ = ["CONIC_SOLVERS", "SolverFailure", "solve_frames"]


class SolverFailure(RuntimeError):
    """A solver did not succeed: ``solver`` name, ``status`` and the failing ``frame`` (None: a batch)."""

    def __init__(self, solver: str, status: object, frame: Optional[int] = None):
        self.solver, self.status, self.frame = solver, str(status), frame
        at = "the batched static optimization" if frame is None else f"frame {frame}"
        super().__init__(f"{solver} failed on {at}: {status}")


#: CasADi QP plugins footms can use for exponent 2
CONIC_SOLVERS = ("piqp", "qpoases", "osqp", "proxqp")
_CONIC = CONIC_SOLVERS  # short name used below


def _slack_sizes(n: int, nc: int) -> int:
    return n + 2 * nc


def _solve_ipopt_batched(B, tau, lb, ub, opts: SOOptions, x0=None):
    N, nc, n = B.shape
    m = _slack_sizes(n, nc)
    mask = np.any(B != 0.0, axis=0)
    Adm = _qp_matrices(B, mask)
    z = ca.MX.sym("z", N * m)
    Z = ca.reshape(z, m, N)
    X = Z[:n, :]
    S = Z[n:, :]
    p = opts.exponent
    cost = ca.sumsqr(X) if p == 2 else ca.sum1(ca.sum2((X ** 2 + 1e-16) ** (p / 2)))
    f = cost + opts.slack_weight * ca.sum1(ca.sum2(S))
    g = ca.mtimes(Adm, z)
    solver = ca.nlpsol("so_batch", "ipopt", {"x": z, "f": f, "g": g}, _ipopt_opts(opts, p))
    lbz = np.concatenate([lb, np.zeros(2 * nc)])
    ubz = np.concatenate([ub, np.full(2 * nc, np.inf)])
    if x0 is None:
        x0 = _initial_guess(lb, ub)
    z0 = np.tile(np.concatenate([x0, np.zeros(2 * nc)]), N)
    sol = solver(x0=z0, lbx=np.tile(lbz, N), ubx=np.tile(ubz, N), lbg=tau.reshape(-1), ubg=tau.reshape(-1))
    stats = solver.stats()
    if not stats.get("success", False):
        raise SolverFailure("IPOPT", stats.get("return_status"))
    Zs = np.asarray(sol["x"]).reshape(N, m)
    return Zs[:, :n], {"iterations": stats.get("iter_count"), "status": stats.get("return_status")}


def _ipopt_opts(opts: SOOptions, p: float) -> dict:
    o = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": opts.tol,
        "ipopt.max_iter": opts.max_iter,
        "ipopt.jac_c_constant": "yes",
        "ipopt.jac_d_constant": "yes",
    }
    if p == 2:
        o["ipopt.hessian_constant"] = "yes"
    return o


def _initial_guess(lb, ub):
    x0 = np.clip(np.zeros_like(lb), lb, ub)
    return x0


def _solve_ipopt_frames(B, tau, lb, ub, opts: SOOptions, progress=None, x0=None):
    N, nc, n = B.shape
    x = ca.SX.sym("x", n)
    s = ca.SX.sym("s", 2 * nc)
    Bp = ca.SX.sym("B", nc, n)
    tp = ca.SX.sym("tau", nc)
    p = opts.exponent
    cost = ca.sumsqr(x) if p == 2 else ca.sum1((x ** 2 + 1e-16) ** (p / 2))
    f = cost + opts.slack_weight * ca.sum1(s)
    g = Bp @ x + s[:nc] - s[nc:] - tp
    io = _ipopt_opts(opts, p)
    io.pop("ipopt.jac_c_constant")  # the Jacobian changes with the parameters between solves
    io.pop("ipopt.jac_d_constant")
    io.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-3,
               "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6})
    solver = ca.nlpsol("so_frame", "ipopt",
                       {"x": ca.vertcat(x, s), "p": ca.vertcat(ca.vec(Bp), tp), "f": f, "g": g}, io)
    lbz = np.concatenate([lb, np.zeros(2 * nc)])
    ubz = np.concatenate([ub, np.full(2 * nc, np.inf)])
    z = np.concatenate([x0 if x0 is not None else _initial_guess(lb, ub), np.zeros(2 * nc)])
    lam_x = np.zeros_like(z)
    lam_g = np.zeros(nc)
    X = np.zeros((N, n))
    iters = 0
    for k in range(N):
        par = np.concatenate([B[k].reshape(-1, order="F"), tau[k]])
        sol = solver(x0=z, lam_x0=lam_x, lam_g0=lam_g, p=par, lbx=lbz, ubx=ubz, lbg=0.0, ubg=0.0)
        st = solver.stats()
        if not st.get("success", False):
            raise SolverFailure("IPOPT", st.get("return_status"), k)
        iters += int(st.get("iter_count", 0))
        z = np.asarray(sol["x"]).ravel()
        lam_x = np.asarray(sol["lam_x"]).ravel()
        lam_g = np.asarray(sol["lam_g"]).ravel()
        X[k] = z[:n]
        if progress is not None:
            progress("solve", k + 1, N)
    return X, {"iterations": iters, "status": "Solve_Succeeded"}


def _conic_opts(plugin: str, opts: SOOptions) -> dict:
    if plugin == "piqp":
        t = max(opts.tol, 1e-12)
        return {"piqp": {"eps_abs": t, "eps_rel": t, "eps_duality_gap_abs": t * 1e-2,
                         "eps_duality_gap_rel": t * 1e-2}, "error_on_fail": False}
    if plugin == "qpoases":
        return {"printLevel": "none", "error_on_fail": False}
    if plugin == "osqp":
        return {"osqp": {"verbose": False, "eps_abs": max(opts.tol, 1e-9), "eps_rel": max(opts.tol, 1e-9),
                         "max_iter": 200000, "polish": True}, "error_on_fail": False}
    if plugin == "proxqp":
        return {"proxqp": {"eps_abs": max(opts.tol, 1e-9)}, "error_on_fail": False}
    return {"error_on_fail": False}


def _block_pattern(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the nonzeros of one frame's block ``[B_k (mask) | I | -I]``, column-major."""
    nc = mask.shape[0]
    eye = np.eye(nc, dtype=bool)
    cols, rows = np.nonzero(np.hstack([mask, eye, eye]).T)
    return rows, cols


def _sparsity(nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray) -> ca.Sparsity:
    """A CasADi pattern from column-major sorted (rows, cols)."""
    colind = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=ncol))])
    return ca.Sparsity(nrow, ncol, colind.tolist(), rows.tolist())


def _qp_blocks(B, mask) -> tuple[ca.Sparsity, np.ndarray]:
    """The batched equality matrix: block k is ``[B_k | I | -I]`` on the diagonal ((N nc) x (N m)).

    Every block has the pattern of ``mask`` (the controls that act on a coordinate at some
    frame), so the pattern is one block repeated (``diagcat``, fast to build); the nonzeros
    (column-major) are returned as a numpy vector, for :meth:`casadi.Function.buffer` or a DM.
    """
    N, nc, n = B.shape
    m = _slack_sizes(n, nc)
    rows, cols = _block_pattern(mask)
    block = _sparsity(nc, m, rows, cols)
    eye = np.broadcast_to(np.eye(nc), (N, nc, nc))
    full = np.concatenate([B, eye, -eye], axis=2)  # (N, nc, m)
    return ca.diagcat(*([block] * N)), np.ascontiguousarray(full[:, rows, cols]).reshape(-1)


def _qp_matrices(B, mask) -> ca.DM:
    """:func:`_qp_blocks` as a DM (for IPOPT's batched problem)."""
    sp, nz = _qp_blocks(B, mask)
    return ca.DM(sp, nz.tolist())


def _diagonal(diag: np.ndarray) -> tuple[ca.Sparsity, np.ndarray]:
    """Pattern and nonzeros of a square matrix with ``diag`` on its diagonal, its zeros left out."""
    nz = np.flatnonzero(diag)
    return _sparsity(diag.size, diag.size, nz, nz), diag[nz]


def _diagonal_dm(diag: np.ndarray) -> ca.DM:
    """:func:`_diagonal` as a DM."""
    sp, nz = _diagonal(diag)
    return ca.DM(sp, nz.tolist())


def _call_buffered(solver: ca.Function, inputs: dict, n_x: int) -> tuple[np.ndarray, dict]:
    """``solver(**inputs)['x']`` (``n_x`` values) and its stats, numpy memory passed straight to CasADi."""
    buf, run = solver.buffer()
    keep = []
    for name, v in inputs.items():
        v = np.ascontiguousarray(v, dtype=float).reshape(-1)
        keep.append(v)
        buf.set_arg(solver.index_in(name), memoryview(v))
    x = np.zeros(n_x)
    buf.set_res(solver.index_out("x"), memoryview(x))
    run()
    return x, buf.stats()


def _solve_conic(B, tau, lb, ub, opts: SOOptions, plugin: str, batch: bool, progress=None):
    if opts.exponent != 2:
        raise ValueError(f"solver {plugin!r} solves quadratic costs only; use solver='ipopt' "
                         f"for activation exponent {opts.exponent}")
    N, nc, n = B.shape
    m = _slack_sizes(n, nc)
    mask = np.any(B != 0.0, axis=0)
    gk = np.concatenate([np.zeros(n), np.full(2 * nc, opts.slack_weight)])
    hk = np.concatenate([np.full(n, 2.0), np.zeros(2 * nc)])  # the Hessian's diagonal per frame
    lbz = np.concatenate([lb, np.zeros(2 * nc)])
    ubz = np.concatenate([ub, np.full(2 * nc, np.inf)])
    if batch:
        Asp, a = _qp_blocks(B, mask)
        Hsp, h = _diagonal(np.tile(hk, N))
        solver = ca.conic("so_qp", plugin, {"h": Hsp, "a": Asp}, _conic_opts(plugin, opts))
        x, st = _call_buffered(solver, {"h": h, "a": a, "g": np.tile(gk, N), "lbx": np.tile(lbz, N),
                                        "ubx": np.tile(ubz, N), "lba": tau, "uba": tau}, N * m)
        if not st.get("success", True):
            raise SolverFailure(plugin, st.get("return_status"))
        Z = x.reshape(N, m)
        if progress is not None:
            progress("solve", N, N)
        return Z[:, :n], {"status": str(st.get("return_status", "")), "iterations": st.get("iter_count")}
    Hd = _diagonal_dm(hk)
    Asp = ca.Sparsity.dense(nc, m)
    solver = ca.conic("so_qp", plugin, {"h": Hd.sparsity(), "a": Asp}, _conic_opts(plugin, opts))
    X = np.zeros((N, n))
    z = np.concatenate([_initial_guess(lb, ub), np.zeros(2 * nc)])
    eye = np.eye(nc)
    for k in range(N):
        Ak = ca.DM(np.hstack([B[k], eye, -eye]))
        sol = solver(h=Hd, a=Ak, g=gk, lbx=lbz, ubx=ubz, lba=tau[k], uba=tau[k], x0=z)
        st = solver.stats()
        if not st.get("success", True):
            raise SolverFailure(plugin, st.get("return_status"), k)
        z = np.asarray(sol["x"]).ravel()
        X[k] = z[:n]
        if progress is not None:
            progress("solve", k + 1, N)
    return X, {"status": "ok", "iterations": None}


def solve_frames(B, tau, lb, ub, options: Optional[SOOptions] = None, progress=None):
    """Solve ``min sum |x|^p  s.t.  B_k x = tau_k, lb <= x <= ub`` for every frame k.

    Parameters
    ----------
    B : array (N, n_constraints, n_controls)
        Generalized force (N·m or N) per unit control.
    tau : array (N, n_constraints)
        Required generalized forces.
    lb, ub : array (n_controls,)
        Control bounds.
    options : SOOptions

    Returns
    -------
    X : ndarray (N, n_controls)
    info : dict
        Solver name, status, iterations, seconds.
    """
    if options is None:
        raise ValueError("solve_frames needs the options (footms.analyses.static_optimization.SOOptions)")
    opts = options
    check_setting("so.activation_exponent", opts.exponent)
    B = np.asarray(B, dtype=float)
    tau = np.asarray(tau, dtype=float)
    lb = np.asarray(lb, dtype=float)
    ub = np.asarray(ub, dtype=float)
    if B.ndim != 3 or tau.shape != B.shape[:2] or lb.shape != (B.shape[2],) or ub.shape != lb.shape:
        raise ValueError(f"shapes: B {B.shape}, tau {tau.shape}, lb {lb.shape}, ub {ub.shape}")
    solver = opts.solver.lower()
    if solver == "auto":
        solver = "piqp" if opts.exponent == 2 else "ipopt"
    batch = opts.batch and solver != "qpoases"  # qpOASES is dense: frame by frame
    opts = replace(opts, batch=batch)
    tic = _time.perf_counter()
    if B.shape[0] == 0:
        return np.zeros((0, B.shape[2])), {"solver": solver, "seconds": 0.0}
    if solver == "ipopt":
        if opts.batch:
            X, info = _solve_ipopt_batched(B, tau, lb, ub, opts)
            if progress is not None:
                progress("solve", B.shape[0], B.shape[0])
        else:
            X, info = _solve_ipopt_frames(B, tau, lb, ub, opts, progress)
    elif solver in _CONIC:
        X, info = _solve_conic(B, tau, lb, ub, opts, solver, opts.batch, progress)
    else:
        raise ValueError(f"unknown solver {opts.solver!r}; use 'auto', 'ipopt' or one of {', '.join(_CONIC)}")
    X = np.clip(X, lb, ub)  # remove interior-point round-off outside the bounds (~1e-9)
    info.update(solver=f"{solver} ({'batched' if opts.batch else 'per frame'})",
                seconds=_time.perf_counter() - tic)
    return X, info
