"""Linear model predictive control of the ZMP (Wieber 2006 style), re-solved every tick.

Multi-rate horizon. The prediction runs on the jerk model over intervals
tau = [dt, Tm - dt, Tm, ..., Tm] (Tm = ``mpc_dt_s``, ``horizon`` intervals of Tm in all,
so the samples fall on t + dt, t + Tm, ..., t + N Tm): the first interval is the control
tick itself, so the first planned jerk is exactly what is applied before the next solve
(with Tm = dt the horizon is N intervals of dt). Applying a 0.1 s plan's first jerk for
5 ms instead makes the receding-horizon loop unstable for small jerk weights.

The QP over both axes is

    min  sum_j tau_j/Tm [ q_zmp/2 |z_j - z_ref,j|^2 + r_jerk/2 |J_j|^2 + q_vel/2 |v_j - v_ref,j|^2 ]
    s.t. H_j z_j <= h_j - margin_m        for every predicted sample j (constraints=True)

plus, with ``terminal="riccati"`` (the default), the cost-to-go 1/2 e^T S e of the
state's distance e from rest on the last reference sample, S from the Riccati equation of
the unconstrained infinite-horizon problem on the grid Tm (with no constraint active the
MPC is then the infinite-horizon LQ law on its grid, docs/methods.md#terminal-cost); or,
with ``terminal="capture"``, the capturability condition xi_N = z_N at the horizon's end
(the divergent component of motion xi = c + c'/w rests on the last planned ZMP, so the
CoM can stop there). With neither (as in Wieber 2006) short horizons or light jerk
weights let the receding-horizon loop diverge; the defaults (64 steps of 25 ms,
r_jerk = 1e-8, Riccati cost) were chosen by the mpc experiment's sweep
(docs/methods.md#mpc-defaults). Each configuration's closed loop is summarised by the
spectral radius of its unconstrained law (``spectral_radius`` in the extras,
docs/methods.md#stability).

J is the jerk (``jerk_term="jerk"``, Wieber 2006) or its increment from the previous jerk
(``jerk_term="increment"``, the cost of Kajita 2003 and of the seed), v the CoM velocity
and v_ref the reference ZMP's velocity, and H_j z <= h_j the support polygon of sample j:
a yawed foot rectangle couples x and y, the convex hull of both feet in double support.
The weights tau_j/Tm make the sums approximate integrals.

Condensing and feedback mode: docs/methods.md#mpc-condensing, #mpc-feedback. No unchecked
answer: every answer applied satisfies the QP's optimality conditions, and with
``shortcut`` most ticks need no solve (docs/methods.md#kkt-check). A failed tick
(infeasible, iteration limit, a back end's error) applies the previous plan shifted by the
time since it was computed (zero jerk past its end), counted in ``failed_ticks``.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cho_factor, cho_solve

from zmpbench.errors import ParameterError
from zmpbench.generators.base import OnlineGenerator
from zmpbench.generators.mpc_prediction import (
    PredictionGrid,
    closed_loop_spectral_radius,
    constraint_structure,
    mpc_matrices_direct,
    riccati_cost,
)
from zmpbench.geometry import MAX_EDGES
from zmpbench.model import CartTable
from zmpbench.params import check_choice, check_flag, check_non_negative, check_positive
from zmpbench.qp import QpBackend, backend_package, check_solver, import_backend, make_backend
from zmpbench.qp_check import active_rows, kkt_point
from zmpbench.reference import SupportWindow

#: OSQP settings of the direct back end beyond the tolerances: for this well-conditioned
#: QP a smaller initial step rho and a residual check every other iteration (a check costs
#: about two iterations here) take the median solve from ~55 us to ~37 us on the turn
#: walk; measured in experiments/mpc, not assumed.
OSQP_SETTINGS = {"rho": 0.03, "check_termination": 2}
#: (primal, dual) tolerances of the optimality check: [m] of ZMP, and of the multipliers
#: (cost per metre); far below the solvers' 1e-5 (docs/methods.md#kkt-check)
KKT_TOL = (1e-9, 1e-9)
#: rows that may enter or leave an active set in the checked search from the previous
#: tick's set (before any solve) or a non-converged iterate, each change one small dense
#: solve (~20-60 us at 64 steps); 2 left heavy jerk weights with hundreds of failed ticks,
#: 40 called OSQP (20 ms a call) on 3 % of them (docs/methods.md#kkt-check)
ACTIVE_SET_CHANGES = 120
#: [m] a CoM this far from the window's first reference sample has diverged: its ticks
#: fail without a solve (every back end fails there, slowly; docs/methods.md#kkt-check)
DIVERGED_M = 10.0


class LinearMpc(PredictionGrid, OnlineGenerator):
    """Linear MPC of the ZMP with support-polygon constraints (Wieber 2006 style).

    Parameters
    ----------
    mpc_dt_s : prediction period Tm [s] {> 0, a multiple of the control period}.
    horizon : prediction steps N; the preview is N * Tm / dt samples {integer > 0}.
    q_zmp : weight of ZMP tracking {> 0}.
    r_jerk : weight of the jerk (or jerk increment) term {> 0}.
    q_vel : weight of CoM velocity tracking of the reference ZMP's velocity (0: off)
        {>= 0}.
    jerk_term : "jerk" (Wieber 2006) or "increment" (Kajita 2003's cost)
        {"jerk", "increment"}.
    constraints : keep the ZMP of every predicted sample inside its support polygon
        (false: the polygons are not needed) {true, false}.
    terminal : "none", "capture" (DCM at the horizon's end on the last planned ZMP), or
        "riccati" (terminal cost from the unconstrained infinite-horizon problem on the
        prediction grid; jerk_term "jerk" only) {"none", "capture", "riccati"}.
    margin_m : safety margin [m] inside the polygon's edges {>= 0, < 0.5}.
    solver : "osqp" (direct), "casadi-osqp" (CasADi's conic interface), or any solver
        qpsolvers finds installed (e.g. "proxqp", "daqp", "clarabel", "quadprog",
        "highs"; "qpsolvers-osqp" for OSQP through qpsolvers)
        {"osqp", "casadi-osqp", a qpsolvers solver name}.
    eps : solver tolerance, absolute (and relative where a solver has both, but OSQP's,
        whose relative tolerance is 0: see zmpbench.qp) (the variables are ZMPs in
        metres: 1e-5 is 10 um, against OSQP's default 1e-3) {> 0}.
    max_iter : iteration limit of iterative solvers (with ``shortcut`` a non-converged
        iterate still seeds the checked active-set search, so a longer run buys little;
        the back-end comparison of experiments/mpc sets 4000) {integer > 0}.
    shortcut : before calling the solver, search from the previous tick's active set (the
        empty set: the closed-form unconstrained solution), and after a solver that did
        not converge from the active set of its last iterate, taking a point that
        satisfies the QP's optimality conditions, which makes that tick's answer exact
        (false: the back end alone answers every tick) {true, false}.
    check_tol_m : how far [m] a solver's answer may lie from the point that satisfies the
        optimality conditions on the active set the answer implies; farther is a failed
        tick. The checked point, exact to the check's 1e-9, is what the tick applies, so
        this only bounds how wrong a "solved" answer may be and still name the right
        active set (OSQP at eps = 1e-5 lands up to ~0.1 mm off; docs/methods.md#kkt-check) {> 0}.
    """

    receives = frozenset({"support", "state"})

    def __init__(
        self,
        mpc_dt_s: float = 0.025,
        horizon: int = 64,
        q_zmp: float = 1.0,
        r_jerk: float = 1e-8,
        q_vel: float = 0.0,
        jerk_term: str = "jerk",
        constraints: bool = True,
        terminal: str = "riccati",
        margin_m: float = 0.0,
        solver: str = "osqp",
        eps: float = 1e-5,
        max_iter: int = 400,
        shortcut: bool = True,
        check_tol_m: float = 1e-3,
    ) -> None:
        super().__init__()
        check_positive("mpc_dt_s", mpc_dt_s)
        check_positive("horizon", horizon, integer=True)
        check_positive("q_zmp", q_zmp)
        check_positive("r_jerk", r_jerk)
        check_non_negative("q_vel", q_vel)
        check_choice("jerk_term", jerk_term, ("jerk", "increment"))
        check_choice("terminal", terminal, ("capture", "none", "riccati"))
        if terminal == "riccati" and jerk_term != "jerk":
            raise ParameterError(
                "terminal='riccati' needs jerk_term='jerk' (its state has no previous jerk); "
                "choose one of them"
            )
        check_flag("constraints", constraints)
        check_non_negative("margin_m", margin_m, below=0.5)
        check_solver("solver", solver)  # unknown: refused here; not installed: at set-up
        check_positive("eps", eps)
        check_positive("max_iter", max_iter, integer=True)
        check_flag("shortcut", shortcut)
        check_positive("check_tol_m", check_tol_m)
        self.mpc_dt_s = mpc_dt_s
        self.horizon = int(horizon)
        self.q_zmp = q_zmp
        self.r_jerk = r_jerk
        self.q_vel = q_vel
        self.jerk_term = jerk_term
        self.constraints = constraints
        self.receives = frozenset({"support", "state"} if constraints else {"state"})
        self.terminal = terminal
        self.margin_m = margin_m
        self.solver, self.requires = solver, (backend_package(solver),)  # its import: apart
        self.eps, self.max_iter = eps, int(max_iter)
        self.shortcut, self.check_tol_m = shortcut, check_tol_m

    def setup(self, model: CartTable) -> None:
        super().setup(model)
        intervals = self.prediction_grid(model)
        S = None
        if self.terminal == "riccati":
            S = riccati_cost(model, self.mpc_dt_s, self.q_zmp, self.r_jerk, self.q_vel)
        self.mats = mpc_matrices_direct(
            model, intervals, self.q_zmp, self.r_jerk, self.q_vel, self.jerk_term, S
        )
        M = len(intervals)
        H1 = self.mats.hessian[:M, :M]  # the axes decouple in the cost: P = diag(H1, H1)
        H1_inv = cho_solve(cho_factor(H1), np.eye(M))
        self._P_inv = np.kron(np.eye(2), H1_inv)
        self._free_map = -self._P_inv @ self.mats.gradient_map  # p -> unconstrained minimiser
        P = sp.csc_matrix(self.mats.hessian)
        capture = None
        if self.terminal == "capture":
            capture = self.mats.dcm_z.copy()
            capture[-1] -= 1.0
        rows = constraint_structure(M, MAX_EDGES if self.constraints else 0, capture)
        A, self._lower, self._upper, self._n_poly = rows.A, rows.lower, rows.upper, rows.n_poly
        self._coo_rows, self._coo_cols = rows.coo_rows, rows.coo_cols
        self._csc_order, self._A_values = rows.csc_order, rows.values
        self._backend: QpBackend | None = None  # built at its first solve (:attr:`backend`)
        self._qp_matrices = (P, A)
        self._p = np.zeros(self.mats.gradient_map.shape[1])
        self._A_dense = A.toarray()
        self.spectral_radius = closed_loop_spectral_radius(self, model)

    def import_dependencies(self) -> None:
        import_backend(self.solver)

    @property
    def backend(self) -> QpBackend:
        """The QP back end, built at the first tick that calls it (never, on a walk that
        the shortcut and the active-set search settle); a tick sends it A's values."""
        if self._backend is None:
            P, A = self._qp_matrices
            self._backend = make_backend(self.solver, P, A, self.eps, self.max_iter, OSQP_SETTINGS)
        return self._backend

    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        self.x = np.asarray(x0, dtype=float).copy()
        self.u_prev = np.zeros(2)
        self._solved: tuple[np.ndarray, np.ndarray] | None = None
        self.plan_age = 0
        self._last_H: np.ndarray | None = None
        self.status: Counter[str] = Counter()
        self.failed_ticks = 0
        self.iterations: list[int] = []
        self.shortcut_ticks = 0
        self.rescued_ticks = 0
        self._failing = False  # the previous tick failed: no search until one succeeds
        self._active = (np.zeros(0, int), np.zeros(0, bool))
        self._pending_Ax: np.ndarray | None = None
        self._A, self._B = self.model.A, self.model.B  # B (3, 1) broadcasts over the axes
        self._jerk_z0, self._jerk_x0 = self.mats.jerk_z[0], self.mats.jerk_x[0]

    def qp_vectors(
        self, window: np.ndarray, support: SupportWindow | None
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """(q, lower, upper, Ax or None) of this tick's QP.

        lower is None when every row is one-sided (no terminal equality); both bounds are
        None without constraint rows.
        """
        p, lower, upper, Ax = self.qp_parameters(window, support)
        return self.mats.gradient_map @ p, lower, upper, Ax

    def qp_parameters(
        self, window: np.ndarray, support: SupportWindow | None
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """(p, lower, upper, Ax or None): :meth:`qp_vectors` with the parameter vector p
        (the gradient is ``gradient_map @ p``), so a tick the shortcut settles never forms
        the gradient."""
        idx = self.sample_index
        M = len(idx)
        # the QP is posed in a frame at the window's first reference sample: the problem is
        # translation invariant, and a solver's tolerances then mean the same 186 m down a
        # walk as at its start (eps_rel scales with the size of the iterates)
        origin = window[0]
        self._local_x = local_x = self.x.copy()
        local_x[0] -= origin
        p = self._p  # [x0 (6), z_ref (2M), u_prev (2), v_ref (2M)], preallocated
        p[:6] = local_x.ravel(order="F")  # x axis, then y axis
        np.subtract(window[idx].T, origin[:, None], out=p[6 : 6 + 2 * M].reshape(2, M))
        p[6 + 2 * M : 8 + 2 * M] = self.u_prev
        if self.q_vel > 0:
            v_ref = np.gradient(window, self.model.dt_s, axis=0)[idx]
            p[8 + 2 * M :] = v_ref.T.ravel()
        if self._lower is None:
            return p, None, None, None
        lower, upper, Ax = self._lower, self._upper, None
        n_poly = self._n_poly
        if self.constraints:
            H = support.H[idx]  # (M, E, 2)
            # unused rows read 0 z <= 1 - margin, still always true (margin_m < 0.5)
            np.subtract(support.h[idx].ravel(), H.reshape(-1, 2) @ origin, out=upper[:n_poly])
            if self.margin_m:
                upper[:n_poly] -= self.margin_m
            if self._last_H is None or H.tobytes() != self._last_H_bytes:
                self._A_values[:n_poly] = H[:, :, 0].ravel()
                self._A_values[n_poly : 2 * n_poly] = H[:, :, 1].ravel()
                Ax = self._A_values[self._csc_order]
                self._last_H, self._last_H_bytes = H, H.tobytes()
        if self.terminal == "capture":
            lower[n_poly:] = upper[n_poly:] = -(self.mats.dcm_x @ local_x)
            return p, lower, upper, Ax
        return p, None, upper, Ax  # polygon rows only: one-sided

    def step(
        self,
        window: np.ndarray,
        support: SupportWindow | None = None,
        state: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """One tick; with ``state`` (3, 2), the measured CoM state: feedback mode, which
        returns the generator's plan for tick k and the ZMP command (2,) over tick k."""
        plan = self.x
        if state is not None:  # re-solve from the measured state
            self.x = np.array(state, dtype=float)
        state = self.x
        p, lower, upper, Ax = self.qp_parameters(window, support)
        local = self._local_x  # the state in the QP's frame; jerks are the same in both
        if np.abs(local[0]).max() > DIVERGED_M:
            self.status["diverged (no solve)"] += 1
            if Ax is not None:  # the back end gets the new rows with its next solve
                self._A_dense, self._pending_Ax = None, Ax
            solution = None
        else:
            solution = self.solve_qp(p, lower, upper, Ax)
        self._failing = solution is None
        if solution is not None:
            z = solution.reshape(2, -1).T  # (M, 2)
            jerk = self._jerk_z0 @ z + self._jerk_x0 @ local  # the plan's first jerk
            self._solved = (z, local)  # the whole plan is only needed on a failure
            self.plan_age = 0
        else:
            self.failed_ticks += 1
            jerk = self.fallback_jerk()
        self.plan_age += 1
        self.x = self._A @ state + self._B * jerk
        self.u_prev = jerk
        if plan is state:  # open loop
            return state, None
        return plan, self.x[0] - self.x[2] / self.model.omega2  # C x(k+1)

    def solve_qp(
        self,
        p: np.ndarray,
        lower: np.ndarray | None,
        upper: np.ndarray | None,
        Ax: np.ndarray | None,
    ) -> np.ndarray | None:
        """This tick's checked minimiser (2M,), or None for a failed tick.

        With ``shortcut``, the previous tick's active set is tried first (a point that
        satisfies the optimality conditions is the exact minimiser: no solve). Otherwise
        the back end solves, and its answer is accepted only when the active set it
        implies gives a point that satisfies the optimality conditions within
        ``check_tol_m`` of it; that point is the tick's answer (docs/methods.md#kkt-check).
        """
        if Ax is not None:
            self._A_dense = None  # rebuilt below only if a tick needs it
            self._pending_Ax = Ax
        if self.shortcut and lower is None and not len(self._active[0]):
            # the common tick: the unconstrained minimiser (a precomputed linear map of
            # p), checked against the polygon rows in their structure (two nonzeros each)
            z = self._free_map @ p
            if upper is None or self._rows_hold(z, upper):
                self.shortcut_ticks += 1
                return z
        q = self.mats.gradient_map @ p
        if self._A_dense is None:
            self._A_dense = np.zeros(self._qp_matrices[1].shape)
            self._A_dense[self._coo_rows, self._coo_cols] = self._A_values
        A = self._A_dense
        search = self.shortcut and not self._failing
        if search:
            point = kkt_point(
                self._P_inv, q, A, lower, upper, *self._active, *KKT_TOL, ACTIVE_SET_CHANGES
            )
            if point is not None:
                self.shortcut_ticks += 1
                self._active = (point.active, point.upper)
                return point.x
        result = self.backend.solve(q, lower, upper, self._pending_Ax)
        self._pending_Ax = None
        self.status[result.status] += 1
        if result.iterations >= 0:
            self.iterations.append(result.iterations)
        if not result.ok:
            self._pending_Ax = self._A_values[self._csc_order]  # resend with the next solve
            if search and result.iterate is not None:
                # an iterate is no answer, but its active set is a guess the checked
                # search can start from: what it accepts is the exact minimiser
                guess = active_rows(A, lower, upper, result.iterate, self.check_tol_m)
                point = kkt_point(
                    self._P_inv, q, A, lower, upper, *guess, *KKT_TOL, ACTIVE_SET_CHANGES
                )
                if point is not None:
                    self.rescued_ticks += 1
                    self._active = (point.active, point.upper)
                    return point.x
            return None
        guess = active_rows(A, lower, upper, result.x, self.check_tol_m)
        point = kkt_point(self._P_inv, q, A, lower, upper, *guess, *KKT_TOL, 4)
        if point is None or np.abs(point.x - result.x).max() > self.check_tol_m:
            self.status["failed optimality check"] += 1
            return None
        self._active = (point.active, point.upper)
        return point.x

    def _rows_hold(self, z: np.ndarray, upper: np.ndarray) -> bool:
        """Whether z (2M,) satisfies every polygon row (no other rows: lower is None)."""
        H = self._last_H  # (M, E, 2), the rows' values as last sent
        M = H.shape[0]
        rows = H[:, :, 0] * z[:M, None] + H[:, :, 1] * z[M:, None]
        return bool((rows.ravel() <= upper + KKT_TOL[0]).all())

    def fallback_jerk(self) -> np.ndarray:
        """The last successful plan's jerk (2,) at the current tick; zero past its end."""
        if self._solved is None or self.plan_age >= self.sample_index[-1]:
            return np.zeros(2)
        z, state = self._solved
        slot = int(np.searchsorted(self.interval_start, self.plan_age, side="right")) - 1
        return self.mats.jerk_z[slot] @ z + self.mats.jerk_x[slot] @ state

    @property
    def extras(self) -> dict:
        out = {
            "solver": self.solver,
            "failed_ticks": getattr(self, "failed_ticks", 0),
            "shortcut_ticks": getattr(self, "shortcut_ticks", 0),
            "rescued_ticks": getattr(self, "rescued_ticks", 0),
            "spectral_radius": getattr(self, "spectral_radius", float("nan")),
            "solver_status": dict(getattr(self, "status", {})),
        }
        if getattr(self, "iterations", None):
            out["iterations_median"] = float(np.median(self.iterations))
            out["iterations_max"] = int(np.max(self.iterations))
        return out
