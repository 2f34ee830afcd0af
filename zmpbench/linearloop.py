"""The stabilizer loop's unsaturated ticks, solved at once (docs/methods.md#closed-loop).

While the command stays inside the support polygon (so it is applied unprojected) and the
CoM inside the fall test's square, stabilizer mode without noise or delay is linear. Per
axis, with s = (c, c'), the law p = p_plan + g (c + c'/w - xi_plan) and the plant's exact
tick (terms ch = cosh(w_p T), shw = sinh(w_p T) / w_p, wsh = w_p sinh(w_p T)):

    s+ = M s + b r,   r = p_plan - g xi_plan,   b = (1 - ch, -wsh),
    M = [[ch + g (1 - ch), shw + (g / w)(1 - ch)], [wsh (1 - g), ch - (g / w) wsh]].

The recurrence is solved in a real Schur basis of M, an orthogonal change of coordinates
(no loss of conditioning) in which M is upper triangular: two first-order recurrences,
each one ``scipy.signal.lfilter`` over the ticks, both axes at once. The ticks whose
command leaves its polygon or whose CoM leaves its square are then found at once; the
ticks before the first of them are kept, and the scalar loop
(:func:`zmpbench.plant.close_loop`) takes over at it. The result is the scalar loop's,
to rounding: the same recurrence, summed in another order.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from zmpbench.looprecord import DcmLaw, LoopRecord
from zmpbench.projection import SupportProjector

#: the rounding of a double [relative]; T[1, 0] up to 64 of it times |M| is left out, an
#: error per tick of the order of the scalar loop's own rounding
EPS = float(np.finfo(float).eps)


def schur_2x2(m: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(Q, T) with Q orthogonal and T = Q^T m Q upper triangular, for a real 2x2 ``m``
    with real eigenvalues (T[0, 0] is the larger); None for complex ones. Q's first column
    is the unit eigenvector of T[0, 0]."""
    tr, det = m[0, 0] + m[1, 1], m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    disc = 0.25 * tr * tr - det
    if not disc >= 0.0:
        return None
    lam = 0.5 * tr + math.sqrt(disc)
    # (m - lam I) q = 0: q is orthogonal to either row of m - lam I (take the longer)
    rows = m - lam * np.eye(2)
    row = rows[0] if np.hypot(*rows[0]) >= np.hypot(*rows[1]) else rows[1]
    q = np.array([-row[1], row[0]]) if np.hypot(*row) > 0.0 else np.array([1.0, 0.0])
    q = q / np.hypot(*q)
    Q = np.array([[q[0], -q[1]], [q[1], q[0]]])
    return Q, Q.T @ m @ Q


def tick_matrix(law: DcmLaw, terms: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(M, b) of the stabilizer's closed loop over one tick (the module's equations)."""
    ch, shw, wsh = terms
    g, w = law.gain, law.w
    M = np.array([[ch + g * (1 - ch), shw + g / w * (1 - ch)], [wsh * (1 - g), ch - g / w * wsh]])
    return M, np.array([1.0 - ch, -wsh])


def linear_ticks(
    record: LoopRecord,
    k: int,
    k_to: int,
    state: tuple,
    law: DcmLaw,
    projector: SupportProjector,
    terms: tuple[float, float, float],
) -> tuple[tuple, int]:
    """Ticks ``k`` to ``k_to`` - 1 solved at once, kept up to the first whose command
    leaves its polygon or whose CoM leaves its fall square (that tick is the scalar
    loop's), and written to ``record``. state : (c_x, c_y, c'_x, c'_y, p_x, p_y) at tick
    k, p the previous tick's applied ZMP. Returns the state at the first tick not kept
    and that tick (``k`` if none is: also where M has complex modes, or two so close that
    its triangular form is not exact to rounding)."""
    M, b = tick_matrix(law, terms)
    basis = schur_2x2(M)
    if basis is None or k_to <= k:
        return state, k
    Q, T = basis
    if abs(T[1, 0]) > 64 * EPS * np.abs(M).max():  # a near-double root: not triangular
        return state, k
    beta = Q.T @ b
    cx, cy, vx, vy, px, py = state
    z0 = Q.T @ np.array([[cx, cy], [vx, vy]])  # rows: the two coordinates, columns: axes
    p_plan, xi_plan, square = law.arrays
    r = p_plan[k:k_to] - law.gain * xi_plan[k:k_to]  # (m, 2)
    # the second coordinate alone, then the first driven by it: y[j] = lam y[j-1] + u[j]
    u = np.concatenate([z0[1:2], beta[1] * r])
    z2 = scipy.signal.lfilter([1.0], [1.0, -T[1, 1]], u, axis=0)
    u = np.concatenate([z0[0:1], T[0, 1] * z2[:-1] + beta[0] * r])
    z1 = scipy.signal.lfilter([1.0], [1.0, -T[0, 0]], u, axis=0)
    c, v = Q[0, 0] * z1 + Q[0, 1] * z2, Q[1, 0] * z1 + Q[1, 1] * z2  # (m + 1, 2) each
    p = p_plan[k:k_to] + law.gain * (c[:-1] + v[:-1] / law.w - xi_plan[k:k_to])
    normals, offsets = projector.halfplanes
    n, h = normals[k:k_to], offsets[k:k_to]
    inside = np.all(n[..., 0] * p[:, 0:1] + n[..., 1] * p[:, 1:2] <= h, axis=1)
    sq, cc = square[k:k_to], c[:-1]
    standing = (sq[:, 0] < cc[:, 0]) & (cc[:, 0] < sq[:, 1])
    standing &= (sq[:, 2] < cc[:, 1]) & (cc[:, 1] < sq[:, 3])
    kept = inside & standing
    j = len(kept) if kept.all() else int(np.argmin(kept))
    if j == 0:
        return state, k
    rows = record.table[k : k + j]
    rows[:, 0:2], rows[:, 2:4], rows[:, 4:6], rows[:, 6:8] = c[:j], v[:j], p[:j], p[:j]
    rows[:, 8] = 0.0
    (cx, cy), (vx, vy), (px, py) = c[j].tolist(), v[j].tolist(), p[j - 1].tolist()
    return (cx, cy, vx, vy, px, py), k + j
