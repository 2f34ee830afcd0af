"""The QP pieces of ``mpc-stepping`` (:mod:`zmpbench.generators.mpc_stepping`): the cost
blocks in the reference that the condensed MPC matrices leave out, and the checked solve
(docs/methods.md#mpc-stepping)."""

from __future__ import annotations

import warnings
from collections import Counter
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from zmpbench.generators.mpc_prediction import MpcMatrices
from zmpbench.qp import solver_options
from zmpbench.qp_check import active_rows, kkt_point

#: (primal, dual) tolerances of the optimality check, as ``mpc``'s
KKT_TOL = (1e-9, 1e-9)
#: no rows held: the first guess after the previous tick's active set
NO_ROWS = (np.zeros(0, int), np.zeros(0, bool))


def reference_blocks(
    mats: MpcMatrices, q_zmp: float, S: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(R_rr (M, M), R_rx (M, 3)): the blocks of the MPC cost in the reference r that the
    condensed matrices leave out, per axis: J = ... + 1/2 r^T R_rr r + r^T R_rx x0.

    The stage cost q_zmp/2 tau_j/Tm (z_j - r_j)^2 gives diag(q_zmp tau_j/Tm); the terminal
    cost 1/2 e^T S e with e = x_N - [r_{M-1}, 0, 0] gives S_00 on r_{M-1}^2 and
    -S_0. Phi_x on r_{M-1} x0, where x_N = Phi_x x0 + Phi_z z (the prediction's state at
    the horizon's end, rebuilt from the planned jerks)."""
    intervals = mats.intervals
    M, Tm = len(intervals), float(intervals.max())
    Phi_x = np.eye(3)
    for j, tau in enumerate(intervals):
        A = np.array([[1, tau, tau * tau / 2], [0, 1, tau], [0, 0, 1]])
        B = np.array([tau**3 / 6, tau**2 / 2, tau])
        Phi_x = A @ Phi_x + np.outer(B, mats.jerk_x[j])
    R_rr = np.diag(q_zmp * intervals / Tm)
    R_rr[M - 1, M - 1] += S[0, 0]
    R_rx = np.zeros((M, 3))
    R_rx[M - 1] = -S[0] @ Phi_x
    return R_rr, R_rx


def checked_solve(
    hessian: Callable[[], np.ndarray],
    P_inv: np.ndarray,
    q: np.ndarray,
    A: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    guess: tuple[np.ndarray, np.ndarray],
    solver: str,
    max_changes: int,
    check_tol_m: float,
    status: Counter,
):
    """The minimiser of 1/2 y^T P y + q^T y s.t. lower <= A y <= upper (P = ``hessian()``,
    formed only for the back end) that satisfies the optimality conditions
    (:func:`zmpbench.qp_check.kkt_point`), and its active set, or (None, guess) for a failed
    tick; ``status`` counts how each tick was settled.

    First the active-set iteration from ``guess`` (the previous tick's rows, those that
    still exist), then from no rows, up to ``max_changes`` changes each; otherwise the
    qpsolvers back end ``solver`` (OSQP with polishing, tolerances 1e-9), whose answer is
    accepted only where the active set it implies gives a checked point within
    ``check_tol_m`` of it (the checked point is returned)."""
    keep = guess[0] < A.shape[0]
    for active in ((guess[0][keep], guess[1][keep]), NO_ROWS):
        point = kkt_point(P_inv, q, A, lower, upper, *active, *KKT_TOL, max_changes)
        if point is not None:
            status["active set"] += 1
            return point.x, (point.active, point.upper)
    import qpsolvers

    box = np.isfinite(lower)
    G = sp.csc_matrix(np.vstack([A, -A[box]]))
    h = np.concatenate([upper, -lower[box]])
    options = solver_options(solver, 1e-9, 20000)
    if solver == "osqp":
        options["polishing"] = True  # an exact active-set point where OSQP finds one
    try:
        problem = qpsolvers.Problem(sp.csc_matrix(hessian()), q, G, h)
        with warnings.catch_warnings():  # its status is counted: no warning per tick
            warnings.simplefilter("ignore")
            found = qpsolvers.solve_problem(problem, solver=solver, **options)
        x = found.x if found.found else None
    except Exception:  # a back end's error is a failed tick
        x = None
    if x is None or not np.all(np.isfinite(x)):
        status["solver failed"] += 1
        return None, guess
    rows = active_rows(A, lower, upper, x, check_tol_m)
    point = kkt_point(P_inv, q, A, lower, upper, *rows, *KKT_TOL, 4)
    if point is None or np.abs(point.x - x).max() > check_tol_m:
        status["failed optimality check"] += 1
        return None, guess
    status["solver"] += 1
    return point.x, (point.active, point.upper)
