"""The stabilizer loop's plain path: its unsaturated ticks solved at once, the others
stepped one by one (docs/methods.md#linear-stabilizer).

While the command stays inside the support polygon (so it is applied unprojected) and the
CoM inside the fall test's square, stabilizer mode without noise or delay is linear. Per
axis, with s = (c, c'), the law p = p_plan + g (c + c'/w - xi_plan) and the plant's exact
tick (terms ch = cosh(w_p T), shw = sinh(w_p T) / w_p, wsh = w_p sinh(w_p T)):

    s+ = M s + b r,   r = p_plan - g xi_plan,   b = (1 - ch, -wsh),
    M = [[ch + g (1 - ch), shw + (g / w)(1 - ch)], [wsh (1 - g), ch - (g / w) wsh]].

The recurrence is solved in a real Schur basis of M, an orthogonal change of coordinates
(no loss of conditioning) in which M is upper triangular: two first-order recurrences,
each one a linear filter over the ticks (:func:`zmpbench.filters.lfilter`), both axes at
once. The ticks whose command leaves its polygon or whose CoM leaves its square are then
found at once; the ticks before the first of them are kept, and :func:`track` steps on
one tick at a time from it (the projection and the fall test of each) before it solves
again. The result is that of :func:`zmpbench.plant.close_loop` stepping every tick, to
rounding: the same recurrence, summed in another order.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np

from zmpbench.filters import lfilter
from zmpbench.looprecord import FALL_M, ROW, STRIDE, TIMED_CHUNK, DcmLaw, LoopRecord
from zmpbench.projection import SupportProjector, halfplane_projection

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


def triangular_basis(
    law: DcmLaw, terms: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(Q, T, Q^T b) of the tick's (M, b) (:func:`tick_matrix`, :func:`schur_2x2`), or None
    where M has complex modes, or two so close that its triangular form is not exact to
    rounding: then every tick is stepped."""
    M, b = tick_matrix(law, terms)
    basis = schur_2x2(M)
    if basis is None:
        return None
    Q, T = basis
    if abs(T[1, 0]) > 64 * EPS * np.abs(M).max():  # a near-double root: not triangular
        return None
    return Q, T, Q.T @ b


def linear_ticks(
    record: LoopRecord,
    k: int,
    k_to: int,
    state: tuple,
    law: DcmLaw,
    projector: SupportProjector,
    basis: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> tuple[tuple, int]:
    """Ticks ``k`` to ``k_to`` - 1 solved at once in ``basis`` (:func:`triangular_basis`),
    kept up to the first whose command leaves its polygon or whose CoM leaves its fall
    square (that tick is the scalar loop's), and written to ``record``. state : (c_x,
    c_y, c'_x, c'_y, p_x, p_y) at tick k, p the previous tick's applied ZMP. Returns the
    state at the first tick not kept and that tick (``k`` if none is)."""
    if k_to <= k:
        return state, k
    Q, T, beta = basis
    cx, cy, vx, vy, px, py = state
    z0 = Q.T @ np.array([[cx, cy], [vx, vy]])  # rows: the two coordinates, columns: axes
    p_plan, xi_plan, square = law.arrays
    r = p_plan[k:k_to] - law.gain * xi_plan[k:k_to]  # (m, 2)
    # the second coordinate alone, then the first driven by it: y[j] = lam y[j-1] + u[j]
    u = np.concatenate([z0[1:2], beta[1] * r])
    z2 = lfilter([1.0], [1.0, -T[1, 1]], u)
    u = np.concatenate([z0[0:1], T[0, 1] * z2[:-1] + beta[0] * r])
    z1 = lfilter([1.0], [1.0, -T[0, 0]], u)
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


def track(
    record: LoopRecord,
    k_from: int,
    k_to: int,
    state: tuple,
    law: DcmLaw,
    projector: SupportProjector,
    terms: tuple[float, float, float],
    kick_at: int | None,
    kick: tuple[float, float],
) -> tuple[tuple, int]:
    """Ticks ``k_from`` to ``k_to`` - 1 of stabilizer mode without noise, delay, guide or
    viability bounds: :func:`zmpbench.plant.close_loop`'s arithmetic with nothing else per
    tick (the kick between two runs of ticks). The unsaturated runs of ticks are solved at
    once (:func:`linear_ticks`); from a tick a run stops at, the ticks are stepped one by
    one over a span (:data:`TIMED_CHUNK` ticks, doubled while the next solve stops at
    once), each span and each run timed as a whole. state : (c_x, c_y, c'_x, c'_y, p_x,
    p_y) with p the previous tick's applied ZMP; terms : (cosh(wT), sinh(wT) / w,
    w sinh(wT)). Returns the state and the tick it stopped at (``k_to``, or the fall's)."""
    cuts = [k_from, k_to]
    if kick_at is not None and k_from < kick_at < k_to:
        cuts.insert(1, kick_at)
    basis = triangular_basis(law, terms)
    clock = time.perf_counter_ns
    t_start = clock()
    k = k_from
    for a, b in itertools.pairwise(cuts):
        if a == kick_at and a < b:  # (else the tick is not this run's: the caller's)
            cx, cy, vx, vy, px, py = state
            state = (cx, cy, vx + kick[0], vy + kick[1], px, py)
        k, span = a, TIMED_CHUNK
        while k < b:
            solved_to = k
            if basis is not None:
                state, solved_to = linear_ticks(record, k, b, state, law, projector, basis)
            if solved_to > k:
                k, span = solved_to, TIMED_CHUNK
                t = clock()
                record.timed(k, t - t_start)
                t_start = t
                continue
            stop = min(b, k + span)
            state, k, fell = _stepped(record, k, stop, state, law, projector, terms)
            span *= 2
            t = clock()
            record.timed(k, t - t_start)
            t_start = t
            if fell:
                record.ticks = k
                return state, k
    record.ticks = k
    record.timed(k, clock() - t_start)
    return state, k


def _stepped(
    record: LoopRecord,
    a: int,
    b: int,
    state: tuple,
    law: DcmLaw,
    projector: SupportProjector,
    terms: tuple[float, float, float],
) -> tuple[tuple, int, bool]:
    """Ticks ``a`` to ``b`` - 1 of :func:`track` one by one in scalars (the projection and
    the fall test per tick). Returns the state, the tick it stopped at, and whether that
    is a fall."""
    cx, cy, vx, vy, px, py = state
    ch, shw, wsh = terms
    w, gain = law.w, law.gain
    boxes, edges = projector.boxes, projector.edges
    table, put, fall2 = record.table, ROW.pack_into, FALL_M * FALL_M
    for k, (qx, qy, xx, xy, fx_lo, fx_hi, fy_lo, fy_hi), (x_lo, x_hi, y_lo, y_hi) in zip(
        range(a, b), law.tick_rows(a, b), boxes[a:b], strict=True
    ):
        zx, zy = qx + gain * (cx + vx / w - xx), qy + gain * (cy + vy / w - xy)
        if not (fx_lo < cx < fx_hi and fy_lo < cy < fy_hi):
            ox, oy = law.plan[k, 0].tolist()
            if (cx - ox) * (cx - ox) + (cy - oy) * (cy - oy) > fall2:
                record.fall_index = k
                return (cx, cy, vx, vy, px, py), k, True
        if x_lo <= zx <= x_hi and y_lo <= zy <= y_hi:
            px, py, moved = zx, zy, False
        else:
            px, py, moved = halfplane_projection(edges[k], zx, zy)
        put(table, STRIDE * k, cx, cy, vx, vy, zx, zy, px, py, moved)
        dx, dy = cx - px, cy - py
        cx, vx = px + dx * ch + vx * shw, dx * wsh + vx * ch
        cy, vy = py + dy * ch + vy * shw, dy * wsh + vy * ch
    return (cx, cy, vx, vy, px, py), b, False
