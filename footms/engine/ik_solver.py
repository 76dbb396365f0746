"""The per-frame IK problem and its solver (:class:`IKSolver`).

Weighted least squares of marker errors plus coordinate tasks (OpenSim's
InverseKinematicsSolver objective, see :mod:`footms.analyses.ik`), minimised
by bounded Levenberg–Marquardt on one compiled CasADi function per model and
marker set. Units: SI (m, rad) in the model's ground frame.
"""
from __future__ import annotations

import math
import warnings
from typing import Optional, Sequence

import numpy as np

from footms.io.errors import FootmsInputError
from footms.engine.compile import cached_function, native_mode
from footms.model import Model
import casadi as ca
from footms.engine import KinematicModel


class IKWarning(UserWarning):
    """A recoverable problem in the IK input (ignored markers, gaps, clipped time range)."""


__all__ = ["IKSolver", "IKWarning"]

#: numpy's LAPACK solve without np.linalg.solve's wrapper (8 us instead of 18 us per Gauss-Newton
#: step of a 23-coordinate model; scipy.linalg's dposv costs 0.35 s to import); np.linalg.solve
#: where numpy lacks it
_GUFUNC_SOLVE = getattr(getattr(np.linalg, "_umath_linalg", None), "solve1", None)


def _solve_square(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x (n,) with ``A x = b`` for a square (n, n) ``A``; NaN entries when ``A`` is singular."""
    if _GUFUNC_SOLVE is None:
        try:
            return np.linalg.solve(A, b)
        except np.linalg.LinAlgError:
            return np.full(b.shape, np.nan)
    return _GUFUNC_SOLVE(A, b)  # the caller silences numpy's floating-point warnings (NaN: singular)


class IKSolver:
    """Per-frame weighted least squares on the compiled CasADi model.

    The objective (see the module docstring) is minimised by
    Levenberg–Marquardt with bounds (an active set for clamped
    coordinates). One compiled CasADi function gives, for q and a frame's
    observations, the objective, its gradient and the Gauss–Newton Hessian
    ``J'WJ`` (sparse products done symbolically) plus the model marker
    positions; it is evaluated into preallocated buffers, so an iteration
    costs one function evaluation and a small dense Cholesky solve.

    Parameters
    ----------
    model : Model
    marker_names : sequence of str
        Model markers to track (all must exist in ``model``).
    marker_weights : sequence of float
        Weight of each marker (>= 0).
    coordinate_tasks : sequence of (coordinate name, weight)
        Coordinates pulled towards a reference value (given per frame to
        :meth:`solve`), weight per rad^2 or m^2.
    kinematic_model : KinematicModel, optional
        Reuse an existing symbolic model.
    step_tolerance : float
        Convergence when the estimated distance to the optimum (largest
        coordinate step divided by one minus the observed linear
        convergence rate) is below this, rad or m.
    max_iterations : int
        Per frame.
    compile : bool, optional
        Native code for the objective (C, cached on disk, see
        :mod:`footms.engine.compile`): True compiles it now when the cache
        lacks it (a few seconds), False never uses it, None (default) as
        ``$FOOTMS_NATIVE`` says (cached native code when there, else a
        background compile for later runs). CasADi's virtual machine runs
        otherwise; results are the same either way.
    """

    def __init__(
        self,
        model: Model,
        marker_names: Sequence[str],
        marker_weights: Sequence[float],
        coordinate_tasks: Sequence[tuple[str, float]] = (),
        kinematic_model=None,
        step_tolerance: float = 1e-6,
        max_iterations: int = 100,
        compile: Optional[bool] = None,
    ) -> None:
        self.model = model
        self.km = kinematic_model if kinematic_model is not None else KinematicModel(model)
        self.marker_names = list(marker_names)
        unknown = [n for n in self.marker_names if n not in model.markers]
        if unknown:
            raise FootmsInputError(f"model '{model.name}' has no marker(s) {', '.join(unknown)}")
        self.weights = np.asarray(marker_weights, dtype=float)
        if self.weights.shape != (len(self.marker_names),) or (self.weights < 0).any():
            raise ValueError("one non-negative weight per marker is needed")
        coords = model.coordinates
        self.nq = len(coords)
        self.default_q = model.default_q()
        self.locked = np.array([c.locked for c in coords], dtype=bool)
        # coupler-driven coordinates are not unknowns: the markers move with the completed pose
        # q_dep = f(q_ind), and every solution reports them as OpenSim's assembled pose does
        dep = set(self.km.dependent_names)
        self.dependent = np.array([c.name in dep for c in coords], dtype=bool)
        self.free = np.flatnonzero(~self.locked & ~self.dependent)
        self._all_free = self.free.size == self.nq
        self.lower = np.array([c.range[0] if c.clamped else -np.inf for c in coords], dtype=float)
        self.upper = np.array([c.range[1] if c.clamped else np.inf for c in coords], dtype=float)
        self._bounded = bool(np.isfinite(self.lower[self.free]).any()
                             or np.isfinite(self.upper[self.free]).any())
        names = model.coordinate_names
        on_dep = [n for n, _ in coordinate_tasks if n in dep]
        if on_dep:
            raise FootmsInputError(
                f"model '{model.name}': coordinate task(s) on {', '.join(on_dep)}, which coordinate couplers "
                "drive (" + ", ".join(f"{model.coupler_of(n).name}" for n in on_dep) + "); footms solves the "
                "independent coordinates only: put the task on the independent coordinate instead")
        idx = np.array([names.index(n) for n, _ in coordinate_tasks], dtype=int)
        w = np.array([float(w) for _, w in coordinate_tasks], dtype=float)
        #: which tasks act (tasks on locked coordinates are dropped, as OpenSim does)
        self.task_active = ~self.locked[idx] if idx.size else np.zeros(0, dtype=bool)
        self.task_index = idx[self.task_active]
        self.task_weight = w[self.task_active]
        self._task_unique = np.unique(self.task_index).size == self.task_index.size
        self.step_tolerance = float(step_tolerance)
        self.max_iterations = int(max_iterations)
        self.compiled = False

        self._build(compile)

    # -- compiled function ------------------------------------------------
    def _build(self, compile: Optional[bool] = None) -> None:
        """Build the evaluation of (cost, gradient, J'J, marker positions) at q.

        Two forms give the same numbers. Compiled to native code, one
        function computes everything (``J'J`` from the sparse Jacobian
        symbolically). On CasADi's virtual machine it is faster to evaluate
        only the marker positions and their sparse Jacobian and to form the
        products with numpy.
        """
        km, nm, nq = self.km, len(self.marker_names), self.nq
        q = km.q
        self._q = np.zeros(nq)
        self._obs = np.zeros(3 * nm)
        self._s = np.zeros(3 * nm)
        self._ref = np.zeros(self.task_index.size)
        self._cost = np.zeros(1)
        self._g = np.zeros(nq)
        self._H = np.zeros((nq, nq))  # symmetric, so CasADi's column-major fill is fine
        self._x = np.zeros(3 * nm)
        self._full = False
        # what the functions are computed from besides the model (the cache key)
        key = (km.digest, "IKSolver", self.marker_names, self.task_index, self.task_weight)

        def markers():  # model marker positions (3 nm) and their Jacobian, of the completed pose
            mk = self.model.markers
            pts = [km.point_expr(mk[n].body, mk[n].location) for n in self.marker_names]
            x = ca.vertcat(*pts) if pts else ca.SX(0, 1)
            if km.dependent_names and nm:
                x = ca.substitute(x, q, km.completed_q_expr)
            return x, (ca.jacobian(x, q) if nm else ca.SX(0, nq))

        mode = native_mode() if compile is None else ("sync" if compile else "off")
        if mode != "off":
            fc = cached_function(lambda: self._full_function(ca, q, *markers()), key + ("full",),
                                 native=True, mode=mode)
            if fc.class_name() == "External":
                self._f, self.compiled, self._full = fc, True, True
                self._bind(fc, (self._q, self._obs, self._s, self._ref),
                           (self._cost, self._g, self._H, self._x))
                return
            if mode == "sync":
                warnings.warn("no C compiler or compilation failed; IK runs on CasADi's "
                              "virtual machine (same results, slower)", IKWarning, stacklevel=3)

        def build():
            x, Jx = markers()
            return ca.Function("footms_ik_markers", [q], [ca.densify(x), Jx])
        f = cached_function(build, key + ("markers",))
        sp = f.sparsity_out(1)
        rows, cols = sp.get_triplet()
        self._jflat = np.asarray(rows, dtype=int) * nq + np.asarray(cols, dtype=int)
        self._jnz = np.zeros(sp.nnz())
        self._J = np.zeros((3 * nm, nq))
        self._f = f
        self._bind(f, (self._q,), (self._x, self._jnz))

    def _full_function(self, ca, q, x, Jx):
        """CasADi Function (q, obs, s, ref) -> (cost, gradient, J'J, x), all dense."""
        nm, nq = len(self.marker_names), self.nq
        obs = ca.SX.sym("obs", 3 * nm)
        s = ca.SX.sym("s", 3 * nm)  # sqrt(w_i / W) per coordinate, 0 when missing
        ref = ca.SX.sym("ref", self.task_index.size)
        r = s * (x - obs)
        J = ca.mtimes(ca.diag(s), Jx) if nm else Jx
        cost = ca.dot(r, r)
        grad = ca.mtimes(J.T, r)
        H = ca.mtimes(J.T, J)
        if self.task_index.size:
            d = ca.vertcat(*[q[int(i)] for i in self.task_index]) - ref
            wt = ca.DM(self.task_weight)
            cost = cost + ca.dot(wt * d, d)
            sel = ca.DM.zeros(nq, self.task_index.size)
            for k, i in enumerate(self.task_index):
                sel[int(i), k] = 1.0
            grad = grad + ca.mtimes(sel, wt * d)
            H = H + ca.mtimes(ca.mtimes(sel, ca.diag(wt)), sel.T)
        return ca.Function("footms_ik_lsq", [q, obs, s, ref],
                           [cost, ca.densify(grad), ca.densify(H), ca.densify(x)])

    def _bind(self, f, args, results) -> None:
        """Evaluate ``f`` straight from/into numpy buffers (CasADi >= 3.6), else via DM calls."""
        self._args, self._results = args, results
        try:
            buf, trigger = f.buffer()
            for i, a in enumerate(args):
                buf.set_arg(i, memoryview(a))
            for i, a in enumerate(results):
                buf.set_res(i, memoryview(a.reshape(-1)))
            self._buf, self._trigger = buf, trigger
        except Exception:  # CasADi without Function.buffer: slower DM calls
            self._buf = self._trigger = None

    def _evaluate_into_buffers(self) -> None:
        if self._trigger is not None:
            self._trigger()
            return
        out = self._f(*self._args)
        for a, o in zip(self._results, out):
            if a is getattr(self, "_jnz", None):
                a[:] = np.asarray(o.nonzeros())
            else:
                a.reshape(-1)[:] = np.asarray(o).reshape(-1, order="F")

    def _call(self, q: np.ndarray) -> None:
        """Objective, gradient and Gauss-Newton Hessian at q into ``_cost``, ``_g``, ``_H``, ``_x``."""
        self._q[:] = q
        self._evaluate_into_buffers()
        if self._full:
            return
        J = self._J
        J.flat[self._jflat] = self._jnz
        s = self._s
        r = s * (self._x - self._obs)
        Js = s[:, None] * J
        self._g[:] = Js.T @ r
        self._H[:] = Js.T @ Js
        cost = float(r @ r)
        if self.task_index.size:
            d = self._q[self.task_index] - self._ref
            cost += float(self.task_weight @ (d * d))
            p = self.task_index
            if self._task_unique:
                self._g[p] += self.task_weight * d
                self._H[p, p] += self.task_weight
            else:
                np.add.at(self._g, p, self.task_weight * d)
                np.add.at(self._H, (p, p), self.task_weight)
        self._cost[0] = cost

    def _set_frame(self, obs: np.ndarray, q_ref: Optional[np.ndarray]) -> None:
        """Load a frame's observations (nm, 3) m and task references into the buffers."""
        seen = np.isfinite(obs).all(axis=1)
        w = np.where(seen, self.weights, 0.0)
        wtot = w.sum()
        s = np.sqrt(w / wtot) if wtot > 0 else np.zeros_like(w)
        self._s[:] = np.repeat(s, 3)
        self._obs[:] = np.where(seen[:, None], obs, 0.0).reshape(-1)
        self._ref[:] = self._task_refs(q_ref)

    def _task_refs(self, q_ref: Optional[np.ndarray]) -> np.ndarray:
        if q_ref is None:
            return self.default_q[self.task_index]
        q_ref = np.asarray(q_ref, dtype=float)
        return q_ref[self.task_active] if q_ref.size == self.task_active.size else q_ref

    def objective(self, q: np.ndarray, obs: np.ndarray, q_ref: Optional[np.ndarray] = None) -> float:
        """OpenSim's IK objective at q (twice Simbody's goal), see the module docstring.

        ``q`` (nq,) float, rad/m; ``obs`` (nm, 3) float in ground, m, NaN for
        missing; ``q_ref`` the task references, rad/m.
        """
        self._set_frame(np.asarray(obs, dtype=float).reshape(-1, 3), q_ref)
        self._call(np.asarray(q, dtype=float))
        return float(self._cost[0])

    def marker_positions(self, q: np.ndarray) -> np.ndarray:
        """Model marker positions (nm, 3) in ground at q, m."""
        self._call(np.asarray(q, dtype=float))
        return self._x.reshape(-1, 3).copy()

    # -- one frame --------------------------------------------------------
    def _reduced(self) -> tuple[float, np.ndarray, np.ndarray]:
        if self._all_free:
            return float(self._cost[0]), self._g.copy(), self._H.copy()
        f = self.free
        return float(self._cost[0]), self._g[f], self._H[np.ix_(f, f)]

    def solve(
        self,
        obs: np.ndarray,
        q0: np.ndarray,
        q_ref: Optional[np.ndarray] = None,
        damping: float = 1e-8,
    ) -> tuple[np.ndarray, int, bool]:
        """Solve one frame.

        Parameters
        ----------
        obs : ndarray (nm, 3)
            Observed marker positions in ground, m (NaN: missing).
        q0 : ndarray (nq,)
            Initial guess, rad/m (locked coordinates are reset to default).
        q_ref : ndarray (n_tasks,), optional
            Reference values of the coordinate tasks (one per task given to
            the constructor), rad/m; default: the coordinates' defaults.
        damping : float
            Initial Levenberg–Marquardt damping relative to max(diag(J'J)).

        Returns
        -------
        q : ndarray (nq,), iterations : int, converged : bool
            After the call :meth:`last_marker_positions` gives the model
            markers at the returned q.
        """
        obs = np.asarray(obs, dtype=float).reshape(-1, 3)
        q = np.array(q0, dtype=float, copy=True)
        q[self.locked] = self.default_q[self.locked]
        bounded = self._bounded
        if bounded:
            q = np.clip(q, self.lower, self.upper)
        self._set_frame(obs, q_ref)
        free, full = self.free, self._all_free
        lo, hi = self.lower[free], self.upper[free]
        self._call(q)
        x_best = self._x.copy()
        cost, g, H = self._reduced()
        if H.size == 0 or not np.any(H):
            self._x_last = x_best
            if self.dependent.any():
                q = self.km.complete(q)[0]
            return q, 0, True
        qf = q.copy() if full else q[free]
        eye = np.eye(H.shape[0])
        hmax = max(float(H.diagonal().max()), 1e-12)
        mu, nu = damping * hmax, 2.0
        mu_small = 1e-3 * hmax
        tol = self.step_tolerance
        converged, it = False, 0
        prev_size, rate = math.inf, 0.0
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # a singular A gives NaN
            for it in range(1, self.max_iterations + 1):
                A = H + mu * eye
                g_use = g
                if bounded:
                    active = ((qf <= lo) & (g > 0)) | ((qf >= hi) & (g < 0))
                    if active.any():
                        A[active, :] = 0.0
                        A[:, active] = 0.0
                        A[active, active] = 1.0
                        g_use = np.where(active, 0.0, g)
                step = _solve_square(A, -g_use)  # A = J'J + mu I: positive definite
                if not math.isfinite(float(step @ step)):  # singular after all: least squares
                    step = np.linalg.lstsq(H + mu * eye, -g_use, rcond=None)[0]
                step = step.ravel()
                if bounded:
                    qf_new = np.clip(qf + step, lo, hi)
                    actual = qf_new - qf
                else:
                    qf_new = qf + step
                    actual = step
                size = float(np.abs(actual).max())
                # Gauss-Newton converges linearly; the distance to the optimum is
                # about size / (1 - rate), rate estimated from successive steps.
                if size / (1.0 - rate) < tol and mu <= mu_small:
                    # The (nearly undamped) step is below tolerance: qf is
                    # converged; skip evaluating the negligible step.
                    converged = True
                    break
                if full:
                    self._call(qf_new)
                else:
                    q[free] = qf_new
                    self._call(q)
                cost_new = float(self._cost[0])
                if cost_new <= cost:
                    predicted = -(2.0 * (g @ actual) + actual @ H @ actual)
                    rho = (cost - cost_new) / predicted if predicted > 0 else 1.0
                    qf = qf_new
                    cost, g, H = self._reduced()
                    x_best = self._x.copy()
                    mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                    nu = 2.0
                    if mu <= mu_small and math.isfinite(prev_size) and prev_size > 0:
                        rate = min(size / prev_size, 0.95)
                    prev_size = size
                    if size * rate / (1.0 - rate) < tol and size < tol:
                        converged = True
                        break
                else:
                    mu *= nu
                    nu *= 2.0
                    if size < 1e-3 * tol:  # no decrease possible at this resolution
                        converged = True
                        break
        if full:
            q = qf
        else:
            q[free] = qf
        if self.dependent.any():
            q = self.km.complete(q)[0]
        self._x_last = x_best
        return q, it, converged

    def last_marker_positions(self) -> np.ndarray:
        """Model markers (nm, 3) in ground, m, at the q the last :meth:`solve` returned."""
        return self._x_last.reshape(-1, 3)

    def squared_errors(self, q: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Squared distance of each model marker to its observation, m^2 (NaN if missing).

        ``q`` (nq,) float, rad/m; ``obs`` (nm, 3) float in ground, m; returns (nm,) float.
        """
        return np.sum((self.marker_positions(q) - np.asarray(obs).reshape(-1, 3)) ** 2, axis=1)
