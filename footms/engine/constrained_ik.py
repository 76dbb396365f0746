"""IK with point-height constraints, soft rhythms and contact penalties (the seed-000 rhythms).

:class:`ConstrainedIK` solves, frame by frame, OpenSim's IK objective

    sum_i (w_i / W) |x_i(q) - x_i^obs|^2 + sum_j w_j (q_j - q_j^ref)^2
      + sum_k w_k c_k(q)^2          (soft rhythms: point heights, couplers)
      + sum_p w_c min(0, g_p(q))^2  (contact: points outside ellipsoids)

over the *independent* coordinates only, subject to

* the model's CoordinateCouplerConstraints (dependent coordinates follow
  from the independent ones, as in :class:`footms.engine.KinematicModel`);
* hard :class:`footms.model.rhythms.PointHeightConstraint`\\ s ``c(q) = 0``,
  each solved for its dependent coordinate at every evaluation by Newton's
  method (the implicit function; the marker Jacobian is the total
  derivative ``dx/dz = J_z - J_h C_h^-1 C_z``).

The unknowns are the coordinates that are neither locked, coupler-driven nor
driven by a hard height constraint. The minimiser is Levenberg-Marquardt on
the total Jacobian. Units SI (m, rad), ground frame.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import casadi as ca
import numpy as np
import scipy.linalg as sla

from footms.engine.constraints import coupler_value
from footms.engine.kinematic_model import KinematicModel
from footms.model import Model
from footms.model.constraints import CoordinateCouplerConstraint
from footms.model.rhythms import EllipsoidContact, PointHeightConstraint

__all__ = ["ConstrainedIK", "ConstrainedIKSolver", "FrameResult", "ConstraintSolveError", "height_expr", "contact_expr",
           "height_function", "unobservable_coordinates"]


def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A @ B without BLAS: these products are small, and a multi-threaded BLAS on a busy machine makes
    them several times slower than a plain loop (measured: 6x on a loaded 2-core machine)."""
    return np.einsum("ij,jk->ik", A, B)


class ConstraintSolveError(RuntimeError):
    """Newton's method found no pose satisfying the hard point-height constraints."""


@dataclass
class FrameResult:
    """One solved frame.

    Attributes
    ----------
    q : (nq,) float
        Every coordinate (dependent ones completed), rad or m.
    iterations : int
    converged : bool
    cost : float
        The objective at ``q``.
    constraint_error : float
        Largest |c(q)| of the hard height constraints, m.
    contacts_active : int
        Contact points inside their ellipsoid (g < 0).
    contact_depth : float
        Deepest penetration max(-g), m (0 when none).
    active_contacts : list of str
        Names of the contact pairs with a point inside.
    """

    q: np.ndarray
    iterations: int
    converged: bool
    cost: float
    constraint_error: float = 0.0
    contacts_active: int = 0
    contact_depth: float = 0.0
    active_contacts: list = field(default_factory=list)


def height_expr(km: KinematicModel, c: PointHeightConstraint, q_of: Optional[ca.SX] = None) -> ca.SX:
    """``(h(point), h(control))`` (2x1 SX, m) of a height constraint (see :mod:`footms.model.rhythms`)."""
    def pt(bp):
        return km.point_expr(bp.body, bp.location)

    A, B = pt(c.base_a), pt(c.base_b)
    R, _ = km.poses[c.reference_body]
    d = R @ ca.DM(np.asarray(c.reference_direction, float).reshape(3, 1))
    u = (B - A) / ca.norm_2(B - A)

    def h(P):
        return c.sign * ca.dot(ca.cross(P - A, u), d)

    out = ca.vertcat(h(pt(c.point)), h(pt(c.control)))
    if q_of is not None:
        out = ca.substitute(out, km.q, q_of)
    return out


def contact_expr(km: KinematicModel, c: EllipsoidContact) -> ca.SX:
    """``g`` (n x 1 SX, m) of each contact point: about its distance outside the ellipsoid (negative inside)."""
    Ra, pa = km.poses[c.body_a]
    Rb, pb = km.poses[c.body_b]
    Rl = ca.DM(np.asarray(c.rotation, float))
    inv_r = ca.DM(1.0 / np.asarray(c.radii, float))
    r_mean = float(np.mean(c.radii))
    cen = ca.DM(np.asarray(c.centre, float).reshape(3, 1))
    rows = []
    for p in np.asarray(c.points, float).reshape(-1, 3):
        x = pa + Ra @ ca.DM(p.reshape(3, 1))  # ground
        y = Rl.T @ (Rb.T @ (x - pb) - cen)  # ellipsoid axes
        rows.append(r_mean * (ca.norm_2(inv_r * y) - 1.0))
    return ca.vertcat(*rows) if rows else ca.SX(0, 1)


def height_function(model: Model, constraints: Sequence[PointHeightConstraint],
                    kinematic_model: Optional[KinematicModel] = None):
    """A numeric function ``Q (N, nq) -> (N, n, 2)``: (h(point), h(control)) of each constraint, m.

    The couplers are applied first (the heights of the completed pose).
    """
    km = kinematic_model if kinematic_model is not None else KinematicModel(model)
    qc = km.completed_q_expr if km.dependent_names else None
    expr = ca.vertcat(*[height_expr(km, c, qc) for c in constraints]) if constraints else ca.SX(0, 1)
    f = ca.Function("heights", [km.q], [expr])

    def evaluate(Q):
        (out,) = km.evaluate_many(f, Q)
        return out.reshape(out.shape[0], len(constraints), 2)
    return evaluate


def unobservable_coordinates(J: np.ndarray, names: Sequence[str], tol: float = 1e-3) -> list[str]:
    """Columns of a Jacobian that add (almost) nothing to the others: pivoted QR, |R_kk| < tol |R_00|.

    Parameters
    ----------
    J : (m, n) float
        d residuals / d coordinates.
    names : n str
    tol : float
        Relative tolerance on the diagonal of R.
    """
    if J.size == 0:
        return list(names)
    _, R, piv = sla.qr(J, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    n = J.shape[1]
    rank_ok = np.zeros(n, dtype=bool)
    if d.size and d[0] > 0:
        k = int(np.sum(d > tol * d[0]))
        rank_ok[piv[:k]] = True
    return [names[i] for i in range(n) if not rank_ok[i]]


class ConstrainedIK:
    """Per-frame IK over the independent coordinates with height constraints and penalties.

    Parameters
    ----------
    model : Model
    marker_names : sequence of str
        Model markers to track.
    marker_weights : sequence of float
        One weight (>= 0) per marker; normalised by the sum over the markers seen in a frame.
    coordinate_tasks : sequence of (name, weight)
        Coordinates pulled to a reference value (per rad^2 or m^2); on independent coordinates.
    height_constraints : sequence of PointHeightConstraint
        Hard ones (``weight`` None) drive their dependent coordinate; soft ones add a penalty.
    soft_couplers : sequence of (CoordinateCouplerConstraint, weight)
        Couplers not enforced in the model whose error ``s f(q_ind) - q_dep`` is penalised (per rad^2).
    contacts : sequence of EllipsoidContact
    contact_weight : float
        Penalty weight per m^2 of penetration.
    step_tolerance : float
        Convergence on the largest coordinate step, rad or m.
    max_iterations : int
    kinematic_model : KinematicModel, optional
        Reuse compiled functions.
    max_step : float
        Largest change of any coordinate in one iteration (rad or m): a trust region that keeps
        each frame near its warm start instead of jumping to a far minimum.
    """

    def __init__(self, model: Model, marker_names: Sequence[str], marker_weights: Sequence[float],
                 coordinate_tasks: Sequence[tuple[str, float]] = (),
                 height_constraints: Sequence[PointHeightConstraint] = (),
                 soft_couplers: Sequence[tuple[CoordinateCouplerConstraint, float]] = (),
                 contacts: Sequence[EllipsoidContact] = (), contact_weight: float = 1e3,
                 step_tolerance: float = 1e-7, max_iterations: int = 60,
                 kinematic_model: Optional[KinematicModel] = None, max_step: float = 0.2) -> None:
        self.model = model
        self.max_step = float(max_step)
        self.km = km = kinematic_model if kinematic_model is not None else KinematicModel(model)
        names = model.coordinate_names
        self.nq = len(names)
        self.marker_names = list(marker_names)
        unknown = [m for m in self.marker_names if m not in model.markers]
        if unknown:
            raise KeyError(f"model '{model.name}' has no marker(s) {', '.join(unknown)}")
        self.weights = np.asarray(marker_weights, float)
        if self.weights.shape != (len(self.marker_names),) or (self.weights < 0).any():
            raise ValueError("one non-negative weight per marker is needed")
        coords = model.coordinates
        self.default_q = model.default_q()
        locked = np.array([c.locked for c in coords], dtype=bool)
        dep = set(km.dependent_names)
        hard = [c for c in height_constraints if c.hard]
        soft = [c for c in height_constraints if not c.hard]
        hdep = [c.dependent_coordinate for c in hard]
        bad = [n for n in hdep if n not in names or n in dep or locked[names.index(n)]]
        if bad or len(set(hdep)) != len(hdep):
            raise ValueError("each hard height constraint needs its own unlocked independent coordinate; "
                             f"problem with: {', '.join(bad) or ', '.join(hdep)}")
        self.hard, self.soft, self.contacts = hard, soft, list(contacts)
        self.hdep = np.array([names.index(n) for n in hdep], dtype=int)
        is_h = np.zeros(self.nq, dtype=bool)
        is_h[self.hdep] = True
        self.free = np.flatnonzero(~locked & ~np.array([n in dep for n in names]) & ~is_h)
        self.free_names = [names[i] for i in self.free]
        on_dep = [n for n, _ in coordinate_tasks if n in dep or n in hdep]
        if on_dep:
            raise ValueError(f"coordinate task(s) on driven coordinate(s) {', '.join(on_dep)}")
        self.task_index = np.array([names.index(n) for n, _ in coordinate_tasks], dtype=int)
        self.task_weight = np.array([float(w) for _, w in coordinate_tasks], dtype=float)
        keep = ~locked[self.task_index] if self.task_index.size else np.zeros(0, bool)
        self.task_index, self.task_weight = self.task_index[keep], self.task_weight[keep]
        self.contact_weight = float(contact_weight)
        self.step_tolerance = float(step_tolerance)
        self.max_iterations = int(max_iterations)
        self._build([(c, float(w)) for c, w in soft_couplers])

    # ------------------------------------------------------------------ functions
    def _build(self, soft_couplers) -> None:
        km = self.km
        q = km.q
        qc = km.completed_q_expr if km.dependent_names else q
        mk = self.model.markers
        pts = [km.point_expr(mk[n].body, mk[n].location) for n in self.marker_names]
        x = ca.vertcat(*pts) if pts else ca.SX(0, 1)
        if km.dependent_names:
            x = ca.substitute(x, q, qc)
        rows = []
        for c in self.soft:
            h = height_expr(km, c, qc if km.dependent_names else None)
            rows.append(math.sqrt(c.weight) * (h[0] - c.ratio * h[1] - c.offset))
        for c, w in soft_couplers:
            full = dict(km.qs)
            if km.dependent_names:
                full = {n: qc[i] for i, n in enumerate(km.coordinate_names)}
            rows.append(math.sqrt(w) * (coupler_value(c, full) - full[c.dependent_coordinate]))
        s = ca.vertcat(*rows) if rows else ca.SX(0, 1)
        g_rows, self.contact_owner = [], []
        for k, c in enumerate(self.contacts):
            g = contact_expr(km, c)
            if km.dependent_names:
                g = ca.substitute(g, q, qc)
            g_rows.append(g)
            self.contact_owner += [k] * g.shape[0]
        g = ca.vertcat(*g_rows) if g_rows else ca.SX(0, 1)
        self.contact_owner = np.asarray(self.contact_owner, dtype=int)
        self._f = ca.Function("cik_all", [q], [x, ca.jacobian(x, q), s, ca.jacobian(s, q)])
        # contact gaps apart, their Jacobian only when a point is inside (most evaluations have none)
        self._fg = ca.Function("cik_gaps", [q], [g])
        self._fgJ = ca.Function("cik_gaps_jac", [q], [ca.jacobian(g, q)])
        self._ng = int(g.shape[0])
        if self.hard:
            rows_c = []
            for cc in self.hard:
                hh = height_expr(km, cc, qc if km.dependent_names else None)
                rows_c.append(hh[0] - cc.ratio * hh[1] - cc.offset)
            c = ca.vertcat(*rows_c)
            self._fc = ca.Function("cik_constraints", [q], [c, ca.jacobian(c, q)])
        if km.dependent_names:
            self._complete = ca.Function("cik_complete", [q], [qc])
        self.n_markers = len(self.marker_names)

    # ------------------------------------------------------------------ helpers
    def satisfy(self, q: np.ndarray, tol: float = 1e-12, max_iter: int = 30) -> tuple[np.ndarray, np.ndarray]:
        """``q`` with the hard constraints' dependent coordinates solved (Newton); returns (q, S).

        ``S`` (n_hard, n_free) = d q_hdep / d q_free at the solution (implicit function theorem).
        Raises ConstraintSolveError when Newton's method does not converge.
        """
        q = np.array(q, float)
        if not self.hard:
            return q, np.zeros((0, self.free.size))
        h = self.hdep
        for _ in range(max_iter):
            c, Jc = self._fc(q)
            c = np.asarray(c, float).ravel()
            Jc = np.asarray(Jc, float)
            Ch = Jc[:, h]
            if np.max(np.abs(c)) < tol:
                break
            try:
                step = np.linalg.solve(Ch, -c)
            except np.linalg.LinAlgError:
                raise ConstraintSolveError("the height constraints are singular in their dependent coordinates "
                                           "at this pose") from None
            lim = np.max(np.abs(step))
            if lim > 0.3:
                step *= 0.3 / lim
            q[h] += step
        else:
            c, Jc = self._fc(q)
            c = np.asarray(c, float).ravel()
            Jc = np.asarray(Jc, float)
            if np.max(np.abs(c)) > 1e-9:
                names = ", ".join(cc.name for cc in self.hard)
                raise ConstraintSolveError(f"no pose satisfies the height constraints ({names}): residual "
                                           f"{np.max(np.abs(c)) * 1e3:.3g} mm")
        S = -np.linalg.solve(Jc[:, h], Jc[:, self.free])
        return q, S

    def complete(self, q: np.ndarray) -> np.ndarray:
        """``q`` (nq,) with hard height constraints solved and coupler-driven coordinates filled."""
        q, _ = self.satisfy(q)
        if self.km.dependent_names:
            q = np.asarray(self._complete(q), float).ravel()
        return q

    def _evaluate(self, q, obs, seen_w, refs):
        """(q, cost, residual r, total Jacobian Jz, contact g) at the free coordinates of ``q``."""
        q, S = self.satisfy(q)
        x, Jx, s, Js = (np.asarray(v, float) for v in self._f(q))
        g = self._gaps(q)
        Jg = np.asarray(self._fgJ(q), float) if (g < 0).any() else np.zeros((g.size, self.nq))
        x = x.ravel()
        s, g = s.ravel(), g.ravel()
        f, h = self.free, self.hdep

        def total(J):
            Jz = J[:, f]
            if h.size:
                Jz = Jz + _mm(J[:, h], S)
            return Jz
        sw = np.repeat(np.sqrt(seen_w), 3)
        r_m = sw * (x - obs)
        parts_r, parts_J = [r_m], [sw[:, None] * total(Jx)]
        if self.task_index.size:
            wt = np.sqrt(self.task_weight)
            parts_r.append(wt * (q[self.task_index] - refs))
            Jt = np.zeros((self.task_index.size, f.size))
            for k, i in enumerate(self.task_index):
                pos = np.flatnonzero(f == i)
                if pos.size:
                    Jt[k, pos[0]] = wt[k]
            parts_J.append(Jt)
        if s.size:
            parts_r.append(s)
            parts_J.append(total(Js))
        if g.size:
            act = g < 0
            wc = math.sqrt(self.contact_weight)
            parts_r.append(np.where(act, wc * g, 0.0))
            parts_J.append(np.where(act[:, None], wc * total(Jg), 0.0))
        r = np.concatenate(parts_r)
        J = np.vstack(parts_J)
        return q, float(r @ r), r, J, g

    def _gaps(self, q: np.ndarray) -> np.ndarray:
        """(n_points,) contact gaps g at ``q`` (m; negative inside)."""
        if not self._ng:
            return np.zeros(0)
        return np.asarray(self._fg(q), float).ravel()

    def marker_positions(self, q: np.ndarray, satisfied: bool = False) -> np.ndarray:
        """(n_markers, 3) model markers at ``q`` (hard constraints solved, couplers applied), m.

        ``satisfied``: ``q`` is a solution of :meth:`solve` (its hard constraints already hold), used as it is.
        """
        q = np.asarray(q, float) if satisfied else self.satisfy(np.asarray(q, float))[0]
        x = np.asarray(self._f(q)[0], float).ravel()
        return x.reshape(-1, 3)

    def contact_state(self, q: np.ndarray) -> tuple[int, float, list[str]]:
        """``(points inside, deepest penetration (m), contact names)`` at ``q`` (hard constraints solved)."""
        q, _ = self.satisfy(np.asarray(q, float))
        g = self._gaps(q)
        act = g < 0
        names = sorted({self.contacts[k].name for k in self.contact_owner[act]}) if act.any() else []
        return int(act.sum()), float(-g[act].min()) if act.any() else 0.0, names

    # ------------------------------------------------------------------ solve
    def solve(self, obs: np.ndarray, q0: np.ndarray, q_ref: Optional[np.ndarray] = None,
              damping: float = 1e-6) -> FrameResult:
        """Solve one frame.

        Parameters
        ----------
        obs : (n_markers, 3) float
            Observed markers in ground, m (NaN: missing).
        q0 : (nq,) float
            Initial guess, rad/m.
        q_ref : (n_tasks,) float, optional
            Coordinate-task references (default: the coordinates' defaults).
        damping : float
            Initial Levenberg-Marquardt damping relative to max diag(J'J).
        """
        obs = np.asarray(obs, float).reshape(-1, 3)
        seen = np.isfinite(obs).all(axis=1)
        w = np.where(seen, self.weights, 0.0)
        wt = w.sum()
        seen_w = w / wt if wt > 0 else w
        o = np.where(seen[:, None], obs, 0.0).ravel()
        refs = (self.default_q[self.task_index] if q_ref is None else np.asarray(q_ref, float)) \
            if self.task_index.size else np.zeros(0)
        q = np.array(q0, float)
        locked = [c.locked for c in self.model.coordinates]
        q[locked] = self.default_q[locked]
        try:
            q, cost, r, J, g = self._evaluate(q, o, seen_w, refs)
        except ConstraintSolveError:  # a warm start (extrapolated) where Newton does not reach the rhythms:
            q[self.hdep] = self.default_q[self.hdep]  # start the arch coordinates from neutral instead
            q, cost, r, J, g = self._evaluate(q, o, seen_w, refs)
        f = self.free
        H = _mm(J.T, J)
        grad = np.einsum("ij,i->j", J, r)
        mu = damping * max(float(np.max(np.diag(H))) if H.size else 1.0, 1e-12)
        nu = 2.0
        converged, it = False, 0
        tol = self.step_tolerance
        for it in range(1, self.max_iterations + 1):
            A = H + mu * np.eye(f.size)
            try:
                step = np.linalg.solve(A, -grad)
            except np.linalg.LinAlgError:
                step = np.linalg.lstsq(A, -grad, rcond=None)[0]
            big = float(np.max(np.abs(step))) if step.size else 0.0
            if big > self.max_step:  # trust region: no jump to a far minimum (another branch, a contact exit)
                step *= self.max_step / big
            qn = q.copy()
            qn[f] += step
            try:
                qn, cost_n, rn, Jn, gn = self._evaluate(qn, o, seen_w, refs)
            except ConstraintSolveError:
                mu *= nu
                nu *= 2.0
                continue
            if cost_n <= cost:
                pred = -(2.0 * grad @ step + step @ H @ step)
                rho = (cost - cost_n) / pred if pred > 0 else 1.0
                q, cost, r, J, g = qn, cost_n, rn, Jn, gn
                H = _mm(J.T, J)
                grad = np.einsum("ij,i->j", J, r)
                mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                if np.max(np.abs(step)) < tol:
                    converged = True
                    break
            else:
                mu *= nu
                nu *= 2.0
                if np.max(np.abs(step)) < 1e-3 * tol:
                    converged = True
                    break
        if self.km.dependent_names:
            q = np.asarray(self._complete(q), float).ravel()
        cerr = 0.0
        if self.hard:
            c, _ = self._fc(q)
            cerr = float(np.max(np.abs(np.asarray(c, float))))
        act = g < 0
        names = sorted({self.contacts[k].name for k in self.contact_owner[act]}) if act.any() else []
        return FrameResult(q, it, converged, cost, cerr, int(act.sum()),
                           float(-g[act].min()) if act.any() else 0.0, names)

    def solve_trial(self, observations: np.ndarray, q0: np.ndarray, q_ref: Optional[np.ndarray] = None
                    ) -> list[FrameResult]:
        """Every frame of ``observations`` (N, n_markers, 3), each started from the previous solution.

        ``observations`` in ground, m (NaN: missing); ``q0`` (nq,) float, rad/m,
        the first frame's start; ``q_ref`` (N, n_tasks) float, optional, the
        per-frame coordinate-task references. Returns N :class:`FrameResult`.
        """
        out = []
        q = np.asarray(q0, float)
        for k in range(observations.shape[0]):
            ref = None if q_ref is None else np.asarray(q_ref)[k]
            res = self.solve(observations[k], q, ref)
            out.append(res)
            q = res.q
        return out


class ConstrainedIKSolver:
    """:class:`ConstrainedIK` behind the per-frame interface of :class:`footms.analyses.ik_solver.IKSolver`.

    ``solve(obs, q0, q_ref, damping) -> (q, iterations, converged)``, then
    :meth:`last_marker_positions` and :attr:`last` (the :class:`FrameResult`, with
    the contact state). Used by :func:`footms.analyses.ik.run_ik` when a model has
    point-height constraints, soft couplers or contacts.
    """

    def __init__(self, model: Model, marker_names: Sequence[str], marker_weights: Sequence[float],
                 coordinate_tasks: Sequence[tuple[str, float]] = (), *,
                 height_constraints: Sequence[PointHeightConstraint] = (),
                 soft_couplers: Sequence[tuple[CoordinateCouplerConstraint, float]] = (),
                 contacts: Sequence[EllipsoidContact] = (), contact_weight: float = 1e3,
                 step_tolerance: float = 1e-7, max_iterations: int = 200,
                 kinematic_model: Optional[KinematicModel] = None) -> None:
        self.ik = ConstrainedIK(model, marker_names, marker_weights, coordinate_tasks, height_constraints,
                                soft_couplers, contacts, contact_weight, step_tolerance, max_iterations,
                                kinematic_model)
        self.nq = self.ik.nq
        self.last: Optional[FrameResult] = None

    def marker_positions(self, q: np.ndarray) -> np.ndarray:
        """(n_markers, 3) model markers at ``q`` (hard constraints solved, couplers applied), m, ground frame."""
        return self.ik.marker_positions(q)

    def solve(self, obs: np.ndarray, q0: np.ndarray, q_ref: Optional[np.ndarray] = None,
              damping: float = 1e-6) -> tuple[np.ndarray, int, bool]:
        """One frame: ``(q (nq,), iterations, converged)``; see :meth:`ConstrainedIK.solve`.

        ``obs`` (n_markers, 3) float in ground, m (NaN: missing); ``q0`` (nq,)
        float, rad/m; ``q_ref`` (n_tasks,) float, optional; ``q`` rad/m.
        """
        self.last = self.ik.solve(obs, q0, q_ref, damping=max(damping, 1e-8))
        return self.last.q, self.last.iterations, self.last.converged

    def last_marker_positions(self) -> np.ndarray:
        """(n_markers, 3) model markers at the last solution, m."""
        return self.ik.marker_positions(self.last.q, satisfied=True)
