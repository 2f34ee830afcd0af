"""The prediction of the linear MPC (:mod:`zmpbench.generators.mpc`): the multi-rate
horizon, the condensed QP matrices (in numpy, and as written with CasADi, which a test
holds equal), the Riccati terminal cost, and the spectral radius of the unconstrained
receding-horizon loop (docs/methods.md#stability)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from zmpbench.model import CartTable
from zmpbench.params import ticks_per

if TYPE_CHECKING:  # annotation only: the generator builds on this module
    from zmpbench.generators.mpc import LinearMpc


def horizon_intervals(dt_s: float, ratio: int, horizon: int) -> np.ndarray:
    """Interval lengths [s] of the multi-rate horizon (see the module docstring)."""
    if ratio == 1:
        return np.full(horizon, dt_s)
    return np.array([dt_s, (ratio - 1) * dt_s] + [ratio * dt_s] * (horizon - 1))


class PredictionGrid:
    """The multi-rate prediction grid of an MPC with ``mpc_dt_s`` and ``horizon``: its
    preview, and at set-up the intervals, each predicted sample's window index and the
    tick each interval starts at (shared by ``mpc`` and ``mpc-stepping``)."""

    mpc_dt_s: float
    horizon: int

    def preview(self, model: CartTable) -> int:
        """horizon * mpc_dt_s / dt_s samples."""
        return self.horizon * ticks_per("mpc_dt_s", self.mpc_dt_s, model)

    def prediction_grid(self, model: CartTable) -> np.ndarray:
        """The intervals [s] (M,); sets ``sample_index`` and ``interval_start`` (M,)."""
        ratio = ticks_per("mpc_dt_s", self.mpc_dt_s, model)
        intervals = horizon_intervals(model.dt_s, ratio, self.horizon)
        self.sample_index = np.rint(np.cumsum(intervals) / model.dt_s).astype(int)
        self.interval_start = np.r_[0, self.sample_index[:-1]]
        return intervals


@dataclass(frozen=True)
class MpcMatrices:
    """The condensed QP of one horizon, variables [z_x (M), z_y (M)].

    hessian (2M, 2M); gradient_map (2M, n_p) with gradient = gradient_map @ p for
    p = [x0 (x axis, y axis), z_ref (M, x then y), previous jerk (2), v_ref (M, x then y)];
    jerk_z (M, M), jerk_x (M, 3) per axis: planned jerks = jerk_z z + jerk_x x0;
    dcm_z (M,), dcm_x (3,) per axis: DCM c + c'/w at the horizon's end = dcm_z z + dcm_x x0.
    """

    hessian: np.ndarray
    gradient_map: np.ndarray
    jerk_z: np.ndarray
    jerk_x: np.ndarray
    dcm_z: np.ndarray
    dcm_x: np.ndarray
    intervals: np.ndarray


def riccati_cost(
    model: CartTable, Tm: float, q_zmp: float, r_jerk: float, q_vel: float
) -> np.ndarray:
    """S (3, 3): the cost-to-go 1/2 x^T S x of the unconstrained infinite-horizon problem
    on the grid of period Tm [s] with the MPC's stage cost (jerk term "jerk"), from the
    discrete algebraic Riccati equation (docs/methods.md#terminal-cost).

    The stage cost of one interval is q_zmp/2 (C x+)^2 + r_jerk/2 u^2 + q_vel/2 (x+_2)^2
    with x+ = A x + B u, a quadratic in (x, u) with a cross term.
    """
    from scipy.linalg import solve_discrete_are

    grid = CartTable(model.com_height_m, model.gravity, Tm)
    A, B = grid.A, grid.B
    C = np.array([[1.0, 0.0, -1.0 / model.omega2]])
    V = np.array([[0.0, 1.0, 0.0]])
    Q = q_zmp * (C @ A).T @ (C @ A) + q_vel * (V @ A).T @ (V @ A)
    N = q_zmp * (C @ A).T @ (C @ B) + q_vel * (V @ A).T @ (V @ B)
    R = r_jerk + q_zmp * (C @ B) ** 2 + q_vel * (V @ B) ** 2
    return solve_discrete_are(A, B, Q, R, s=N)


def mpc_matrices(
    model: CartTable,
    intervals: np.ndarray,
    q_zmp: float,
    r_jerk: float,
    q_vel: float,
    jerk_term: str,
    terminal_cost: np.ndarray | None = None,
) -> MpcMatrices:
    """Write the MPC cost with CasADi and extract its constant matrices.

    terminal_cost : S (3, 3), adds 1/2 (x_N - x_r)^T S (x_N - x_r) per axis, x_r the rest
        state [z_ref,N, 0, 0] on the last reference sample (None: no terminal cost).
    """
    import casadi as ca  # only the MPC's set-up needs it

    M, w2 = len(intervals), model.omega2
    Tm = float(intervals.max())
    C = ca.DM([[1.0, 0.0, -1.0 / w2]])
    x0 = ca.SX.sym("x0", 3, 2)
    Z = ca.SX.sym("z", M, 2)  # decision: predicted ZMPs
    z_ref = ca.SX.sym("z_ref", M, 2)
    u_prev = ca.SX.sym("u_prev", 1, 2)
    v_ref = ca.SX.sym("v_ref", M, 2)
    x, jerks, cost = x0, [], 0
    previous = u_prev
    for j, tau in enumerate(intervals):
        tau = float(tau)
        A = ca.DM([[1, tau, tau * tau / 2], [0, 1, tau], [0, 0, 1]])
        B = ca.DM([tau**3 / 6, tau**2 / 2, tau])
        u = (Z[j, :] - ca.mtimes(C, ca.mtimes(A, x))) / float(ca.mtimes(C, B))
        x = ca.mtimes(A, x) + ca.mtimes(B, u)
        jerk_cost = u if jerk_term == "jerk" else u - previous
        previous = u
        cost += (
            tau
            / Tm
            * (
                q_zmp / 2 * ca.sumsqr(Z[j, :] - z_ref[j, :])
                + r_jerk / 2 * ca.sumsqr(jerk_cost)
                + q_vel / 2 * ca.sumsqr(x[1, :] - v_ref[j, :])
            )
        )
        jerks.append(u)
    if terminal_cost is not None:
        S = ca.DM(terminal_cost)
        for axis in range(2):
            e = x[:, axis] - ca.vertcat(z_ref[M - 1, axis], 0, 0)
            cost += 0.5 * ca.mtimes(e.T, ca.mtimes(S, e))
    U = ca.vertcat(*jerks)  # (M, 2)
    z = ca.vec(Z)
    p = ca.vertcat(ca.vec(x0), ca.vec(z_ref), ca.vec(u_prev), ca.vec(v_ref))
    hessian, gradient = ca.hessian(cost, z)
    gradient_at_zero = ca.substitute(gradient, z, ca.DM.zeros(z.shape))
    dcm = x[0, 0] + x[1, 0] / np.sqrt(w2)  # divergent component at the horizon's end
    evaluate = ca.Function(
        "mpc_matrices",
        [],
        [
            hessian,
            ca.jacobian(gradient_at_zero, p),
            ca.jacobian(U[:, 0], Z[:, 0]),
            ca.jacobian(U[:, 0], x0[:, 0]),
            ca.jacobian(dcm, Z[:, 0]),
            ca.jacobian(dcm, x0[:, 0]),
        ],
    )
    H, G, Jz, Jx, Dz, Dx = (np.array(m.full()) for m in evaluate.call([]))
    return MpcMatrices(H, G, Jz, Jx, Dz[0], Dx[0], np.asarray(intervals, dtype=float))


def mpc_matrices_direct(
    model: CartTable,
    intervals: np.ndarray,
    q_zmp: float,
    r_jerk: float,
    q_vel: float,
    jerk_term: str,
    terminal_cost: np.ndarray | None = None,
) -> MpcMatrices:
    """The matrices of :func:`mpc_matrices`, built by the same recursion in numpy.

    Every term of the cost is the square of a linear form in w = [z (M), x0 (3),
    z_ref (M), u_prev (1), v_ref (M)] of one axis; the forms' outer products, weighted,
    sum to the axis's quadratic, whose (z, z) block is the Hessian and (z, p) block the
    gradient map. Same result as the CasADi formulation (a test compares them) at a
    fraction of the set-up time (CasADi's symbolic Hessian grows with M^2: 0.7 s at 64
    steps).
    """
    M, w2 = len(intervals), model.omega2
    Tm = float(np.max(intervals))
    C = np.array([1.0, 0.0, -1.0 / w2])
    n = 3 * M + 4  # w = [z, x0, z_ref, u_prev, v_ref]
    iz, ix, ir, iu, iv = 0, M, M + 3, 2 * M + 3, 2 * M + 4
    X = np.zeros((3, n))  # the state as linear forms in w
    X[:, ix : ix + 3] = np.eye(3)
    forms, weights = [], []
    previous = np.zeros(n)
    previous[iu] = 1.0
    jerks = []
    for j, tau in enumerate(intervals):
        tau = float(tau)
        A = np.array([[1, tau, tau * tau / 2], [0, 1, tau], [0, 0, 1]])
        B = np.array([tau**3 / 6, tau**2 / 2, tau])
        AX = A @ X
        u = -(C @ AX)
        u[iz + j] += 1.0
        u /= C @ B
        X = AX + np.outer(B, u)
        jerk = u if jerk_term == "jerk" else u - previous
        previous = u
        z_err = np.zeros(n)
        z_err[iz + j], z_err[ir + j] = 1.0, -1.0
        v_err = X[1].copy()
        v_err[iv + j] -= 1.0
        weight = tau / Tm
        forms += [z_err, jerk, v_err]
        weights += [weight * q_zmp, weight * r_jerk, weight * q_vel]
        jerks.append(u)
    L = np.array(forms)
    Q = L.T @ (np.array(weights)[:, None] * L)  # the sum of the weighted squares
    if terminal_cost is not None:
        E = X.copy()
        E[0, ir + M - 1] -= 1.0  # distance from rest on the last reference sample
        Q += E.T @ terminal_cost @ E
    U = np.array(jerks)
    H1, G1 = Q[:M, :M], Q[:M, M:]  # per axis; columns x0 (3), z_ref (M), u_prev, v_ref (M)
    H = np.kron(np.eye(2), H1)
    # the two axes' columns in the layout [x0 (x, y), z_ref (x, y), u_prev (x, y), v_ref]
    G = np.zeros((2 * M, 6 + 4 * M + 2))
    for axis in range(2):
        rows = slice(axis * M, (axis + 1) * M)
        G[rows, 3 * axis : 3 * axis + 3] = G1[:, 0:3]
        G[rows, 6 + axis * M : 6 + (axis + 1) * M] = G1[:, 3 : 3 + M]
        G[rows, 6 + 2 * M + axis] = G1[:, 3 + M]
        G[rows, 8 + 2 * M + axis * M : 8 + 2 * M + (axis + 1) * M] = G1[:, 4 + M :]
    dcm = X[0] + X[1] / np.sqrt(w2)
    return MpcMatrices(
        H,
        G,
        U[:, iz : iz + M],
        U[:, ix : ix + 3],
        dcm[iz : iz + M],
        dcm[ix : ix + 3],
        np.asarray(intervals, dtype=float),
    )


def closed_loop_spectral_radius(gen: LinearMpc, model: CartTable) -> float:
    """Spectral radius of the unconstrained receding-horizon loop on the control grid.

    Without polygon rows the MPC's first jerk is a linear map of the state x (3,) and the
    previous jerk (the reference enters additively), u = F_x x + F_u u_prev, with the
    capture rows (terminal="capture") kept as equalities. The loop
    [x; u_prev]+ = [[A + B F_x, B F_u], [F_x, F_u]] [x; u_prev] over one tick dt is
    stable iff this (4, 4) matrix's spectral radius is below 1
    (docs/methods.md#stability).
    """
    mats = gen.mats
    M = len(mats.intervals)
    P = mats.hessian[:M, :M]  # the axes decouple without polygon rows
    G = mats.gradient_map
    rhs = -np.column_stack([G[:M, 0:3], G[:M, 6 + 2 * M]])  # x axis: state, previous jerk
    if gen.terminal == "capture":
        E = mats.dcm_z.copy()
        E[-1] -= 1.0
        K = np.block([[P, E[:, None]], [E[None, :], np.zeros((1, 1))]])
        b = np.vstack([rhs, np.r_[-mats.dcm_x, 0.0][None, :]])
        z_map = np.linalg.solve(K, b)[:M]
    else:
        z_map = np.linalg.solve(P, rhs)
    F = mats.jerk_z[0] @ z_map + np.r_[mats.jerk_x[0], 0.0]  # (4,)
    A, B = model.A, model.B[:, 0]
    loop = np.zeros((4, 4))
    loop[:3, :3] = A + np.outer(B, F[:3])
    loop[:3, 3] = B * F[3]
    loop[3] = F
    return float(np.abs(np.linalg.eigvals(loop)).max())


@dataclass
class ConstraintRows:
    """The constraint matrix of the MPC's QP (2M columns: z_x then z_y) with its fixed
    sparsity, and the bound vectors to fill per tick (None without rows): ``coo_rows``,
    ``coo_cols``, ``values`` its entries in the order they are filled, ``csc_order`` the
    entry of each csc value, ``n_poly`` the polygon rows (the first ones)."""

    A: sp.csc_matrix
    lower: np.ndarray | None
    upper: np.ndarray | None
    coo_rows: np.ndarray | None = None
    coo_cols: np.ndarray | None = None
    csc_order: np.ndarray | None = None
    values: np.ndarray | None = None
    n_poly: int = 0


def constraint_structure(M: int, edges: int, capture: np.ndarray | None) -> ConstraintRows:
    """Rows E j + e: edge e (of ``edges`` per sample) of sample j's polygon on (z_x,j,
    z_y,j), values filled from the polygons per tick; then, with ``capture`` (M,) (the
    capturability row dcm_z - e_last), one equality row per axis on capture . z."""
    rows, cols, values = [], [], []
    n_poly = M * edges
    if n_poly:
        r = np.arange(n_poly)
        j = np.repeat(np.arange(M), edges)
        rows += [r, r]
        cols += [j, M + j]
        values += [np.zeros(n_poly), np.zeros(n_poly)]
    if capture is not None:
        for axis in range(2):
            rows.append(np.full(M, n_poly + axis))
            cols.append(axis * M + np.arange(M))
            values.append(capture)
    m = n_poly + (2 if capture is not None else 0)
    if m == 0:
        return ConstraintRows(sp.csc_matrix((0, 2 * M)), None, None)
    rows, cols, values = np.concatenate(rows), np.concatenate(cols), np.concatenate(values)
    order = sp.csc_matrix((np.arange(1.0, len(rows) + 1), (rows, cols)), shape=(m, 2 * M))
    csc_order = order.data.astype(int) - 1  # coo entry of each csc entry
    A = sp.csc_matrix((values[csc_order], order.indices, order.indptr), shape=order.shape)
    lower, upper = np.full(m, -np.inf), np.full(m, np.inf)
    return ConstraintRows(A, lower, upper, rows, cols, csc_order, values, n_poly)
