"""The optimality check of a QP answer (docs/methods.md#kkt-check): from the active set an
answer implies, the minimiser of that equality-constrained problem in closed form,
accepted only where stationarity, primal feasibility, the multipliers' signs and
complementarity hold to tolerances far below the solvers'."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dposv


@dataclass
class KktPoint:
    """A point that satisfies a QP's optimality conditions, and the active set it used.

    x (n,): the minimiser; active (k,): indices of the rows held at a bound; upper (k,):
    True where the row is held at its upper bound (equality rows count as upper);
    changes: how many rows entered or left the set given.
    """

    x: np.ndarray
    active: np.ndarray
    upper: np.ndarray
    changes: int


def kkt_point(
    P_inv: np.ndarray,
    q: np.ndarray,
    A: np.ndarray,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    active: np.ndarray,
    at_upper: np.ndarray,
    feas_tol: float,
    dual_tol: float,
    max_changes: int,
) -> KktPoint | None:
    """The minimiser of 1/2 x^T P x + q^T x s.t. lower <= A x <= upper, found and checked
    from a guess of its active set (docs/methods.md#kkt-check), or None.

    The rows ``active`` (held at the upper bound where ``at_upper``, else at the lower) are
    made equalities and the equality-constrained problem is solved in closed form
    (Schur complement on P_inv (n, n) = P^-1): x = x_free - P^-1 A_a^T y with
    x_free = -P^-1 q, the unconstrained minimiser. The result is accepted when the
    optimality conditions hold: stationarity P x + q + A_a^T y = 0 (by construction; the
    residual of the held rows is checked), primal feasibility (every row within
    ``feas_tol`` of its bounds), and dual feasibility (a row held at its upper bound has
    y >= -dual_tol, at its lower y <= dual_tol; equality rows are free); complementarity
    holds by construction (rows not held have y = 0). Otherwise the most violated row
    enters the set, or the row of the most negative multiplier leaves it, at most
    ``max_changes`` times (0: accept or reject the guess as it is). A row with lower ==
    upper is always held.
    """
    x_free = -P_inv @ q
    m = A.shape[0]
    if m == 0:
        return KktPoint(x_free, np.zeros(0, int), np.zeros(0, bool), 0)
    if lower is None and not len(active):  # the common tick: is z_free feasible?
        if (A @ x_free <= upper + feas_tol).all():
            return KktPoint(x_free, np.zeros(0, int), np.zeros(0, bool), 0)
    lo = np.full(m, -np.inf) if lower is None else lower
    equality = np.isfinite(lo) & (lo == upper)
    eq_rows = np.flatnonzero(equality)
    # no row held, two-sided rows (one-sided ones were tested above): is x_free feasible?
    if lower is not None and not len(eq_rows) and not len(active):
        r = A @ x_free
        if np.maximum(r - upper, lo - r).max() <= feas_tol:
            return KktPoint(x_free, np.zeros(0, int), np.zeros(0, bool), 0)
    held = dict.fromkeys(eq_rows.tolist(), True)
    for r, u in zip(np.asarray(active).tolist(), np.asarray(at_upper).tolist(), strict=True):
        held.setdefault(int(r), bool(u))
    changes = 0
    columns: dict[int, np.ndarray] = {}  # row -> P^-1 a_row, computed once per call
    while True:
        rows = np.fromiter(held, int, len(held))
        ups = np.fromiter(held.values(), bool, len(held))
        if len(rows):
            Aa = A[rows]
            bound = np.where(ups, upper[rows], lo[rows])
            for row in held:
                if row not in columns:
                    columns[row] = P_inv @ A[row]
            M_inv = np.array([columns[row] for row in held]).T  # P^-1 A_a^T
            S = Aa @ M_inv
            rhs = Aa @ x_free - bound
            _, y, info = dposv(S, rhs)  # S = A_a P^-1 A_a^T: positive definite, or
            if info != 0:  # semi-definite for dependent held rows
                y = np.linalg.lstsq(S, rhs, rcond=None)[0]
            x = x_free - M_inv @ y
            if np.abs(Aa @ x - bound).max(initial=0.0) > feas_tol:
                return None  # held rows that cannot all hold
        else:
            y = np.zeros(0)
            x = x_free
        r = A @ x
        excess = np.maximum(r - upper, lo - r)
        worst = int(np.argmax(excess))
        if excess[worst] > feas_tol:
            if changes >= max_changes or worst in held:
                return None
            held[worst] = bool(r[worst] > upper[worst])
            changes += 1
            continue
        sign = np.where(ups, -y, y)  # > 0: the multiplier has the wrong sign
        sign[equality[rows]] = -np.inf
        if len(rows) and sign.max() > dual_tol:
            if changes >= max_changes:
                return None
            del held[int(rows[int(np.argmax(sign))])]
            changes += 1
            continue
        return KktPoint(x, rows, ups, changes)


def active_rows(
    A: np.ndarray, lower: np.ndarray | None, upper: np.ndarray | None, x: np.ndarray, tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """(rows, at_upper) of the rows within ``tol`` of a bound at x: a solver's active set."""
    if upper is None or A.shape[0] == 0:
        return np.zeros(0, int), np.zeros(0, bool)
    r = A @ x
    near_upper = r >= upper - tol
    near_lower = np.zeros_like(near_upper) if lower is None else r <= lower + tol
    rows = np.flatnonzero(near_upper | near_lower)
    return rows, near_upper[rows]
