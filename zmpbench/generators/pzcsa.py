"""LQR + pole-zero cancelation by series approximation (PZCSA), Hong et al. 2008.

The seed paper (section 2, Fig. 1) describes it; docs/methods.md#pzcsa reconstructs it.
An LQR on the jerk model closes the loop r -> p_d:

    G(z) = k z^-1 (1 - z_s z^-1)(1 - z_u z^-1) / A(z^-1)

with three stable poles (roots of A), the plant's stable zero z_s and unstable zero z_u.
The feedforward F(z) = z A(z^-1) / (k (1 - z_s z^-1)) * S_m(z) cancels the poles and z_s
exactly and z_u by the anticipative series S_m(z) = -sum_{n=1..m} z_u^-n z^n (seed eq. (5)
truncated), so that G F = 1 - z_u^-m z^m:

    p_d(k) = p_r(k) - z_u^-m p_r(k + m)

(the PZCSA error identity, a reconstruction: docs/methods.md#pzcsa)

It reads m + 1 future samples. References are taken relative to the initial ZMP (rest
above the initial reference is then an equilibrium, and the error no longer depends on
where the world origin is); the error still grows with the distance walked from the
start, the defect the seed's Figs. 3-4 show. Both readings agree for a walk that starts
at the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from zmpbench.filters import lfilter, ss2tf
from zmpbench.generators.linear import LinearPreviewGenerator, RowSpace
from zmpbench.model import CartTable
from zmpbench.params import check_positive


@dataclass(frozen=True)
class PzcsaDesign:
    """The designed loop and its feedforward for one model.

    K (3,) state feedback, K1 reference gain (unit static gain of r -> p_d), A_cl (3, 3),
    poles (3,), zeros (z_s, z_u), gain k and den = [1, a1, a2, a3] of G(z) as above, and
    the series weights omega (m,) on p_r(k+1+n), n = 1..m (the extra 1 is the advance z).
    """

    K: np.ndarray
    K1: float
    A_cl: np.ndarray
    poles: np.ndarray
    z_s: float
    z_u: float
    k: float
    den: np.ndarray
    omega: np.ndarray


def design_pzcsa(model: CartTable, m: int, r: float, unit_dc_gain: bool = False) -> PzcsaDesign:
    """LQR (cost sum (p_r - p_d)^2 + r u^2) and the PZCSA feedforward of order m.

    Poles and zeros are computed from the designed loop (eigenvalues of A - B K and the
    roots of the numerator of C (zI - A_cl)^-1 B K1), not taken from constants.
    unit_dc_gain divides the series by its DC gain 1 - z_u^-m
    (docs/methods.md#unit-dc-gain-ablation).
    """
    A, B, C = model.A, model.B, model.C
    P = scipy.linalg.solve_discrete_are(A, B, C.T @ C, np.array([[r]]))
    K = np.linalg.solve(np.array([[r]]) + B.T @ P @ B, B.T @ P @ A)
    A_cl = A - B @ K
    K1 = 1.0 / float((C @ np.linalg.solve(np.eye(3) - A_cl, B))[0, 0])
    num, den = ss2tf(A_cl, B * K1, C)
    num = num[0]
    if abs(num[0]) > 1e-12 * np.abs(num).max():
        raise ValueError("closed loop has a direct feedthrough; expected a one-sample delay")
    k = float(num[1])
    zeros = np.sort(np.roots(num[1:]).real)
    z_s, z_u = float(zeros[0]), float(zeros[1])
    poles = np.sort(np.linalg.eigvals(A_cl).real)
    a = 1.0 / z_u
    omega = -(a ** np.arange(1, m + 1))
    if unit_dc_gain:
        omega = omega / (1.0 - a**m)
    return PzcsaDesign(K[0], K1, A_cl, poles, z_s, z_u, k, np.asarray(den, float), omega)


def pzcsa_batch(model: CartTable, design: PzcsaDesign, zmp: np.ndarray) -> np.ndarray:
    """Vectorised PZCSA over a whole reference: CoM states (n, 3, 2), start at rest.

    The same filter chain as the online generator, computed with convolutions and linear
    filters (:func:`zmpbench.filters.lfilter`) instead of a state recursion (used to
    cross-check the online path and for long runs). The reference is padded with its last value.
    """
    zmp = np.asarray(zmp, dtype=float)
    n = zmp.shape[0]
    m = design.omega.shape[0]
    rel = zmp - zmp[0]
    padded = np.vstack([rel, np.repeat(rel[-1:], m + 1, axis=0)])
    # w(k) = sum_n omega_n p(k + n), for k = 0 .. n (w(k + 1) feeds r(k))
    w = np.stack(
        [
            np.correlate(padded[:, i], np.r_[0.0, design.omega], mode="valid")[: n + 1]
            for i in range(2)
        ],
        axis=1,
    )
    v = lfilter(design.den, [1.0], w)  # A(z^-1) w, history 0
    r = lfilter([1.0 / design.k], [1.0, -design.z_s], v)
    r = r[1:]  # r(k) uses w(k + 1): the advance z^1
    # closed loop x(k+1) = A_cl x(k) + B K1 r(k), x(0) = 0 (relative rest)
    states = np.empty((n, 3, 2))
    Bk = model.B[:, 0] * design.K1
    for row in range(3):
        e = np.zeros(3)
        e[row] = 1.0
        num, den = ss2tf(design.A_cl, Bk[:, None], e[None, :])
        states[:, row] = lfilter(num[0], den, r)
    states[:, 0] += zmp[0]
    return states


class HongPzcsa(LinearPreviewGenerator):
    """LQR + pole-zero cancelation by series approximation (Hong et al. 2008), m terms.

    Parameters
    ----------
    m : order of the series approximation of 1/(1 - z_u z^-1) (seed eq. (5)); the
        generator reads m + 1 future samples {integer > 0}.
    r : weight of the squared jerk in the LQR cost (the seed's 1e-6) {> 0}.
    """

    state_names = ["c", "cd", "cdd", "pd", "w0", "w1", "w2", "r_prev", "origin"]
    unit_dc_gain = False

    def __init__(self, m: int = 320, r: float = 1e-6) -> None:
        super().__init__()
        check_positive("m", m, integer=True)
        check_positive("r", r)
        self.m = int(m)
        self.r = r

    def preview(self, model: CartTable) -> int:
        return self.m + 1

    def _design(self, model: CartTable) -> None:
        self.design = design_pzcsa(model, self.m, self.r, self.unit_dc_gain)

    @property
    def extras(self) -> dict:
        d = self.design
        # DC gain of r -> p_d: (1 - z_u) S_m(1), that is 1 - z_u^-m (1 with unit_dc_gain)
        dc_gain = float((1.0 - d.z_u) * d.omega.sum())
        return {
            "z_u": d.z_u,
            "z_s": d.z_s,
            "poles": d.poles.tolist(),
            "K": d.K.tolist(),
            "dc_gain": dc_gain,
        }

    def _next_rows(self, space: RowSpace) -> dict[str, np.ndarray]:
        d, B, C = self.design, self.model.B, self.model.C
        x = space.state("c", "cd", "cdd")
        origin = space.state("origin")
        # w(k+1) = sum_n omega_n (p_r(k+1+n) - p_0): relative to the initial ZMP
        w_next = d.omega @ space.window(slice(2, None)) - d.omega.sum() * origin
        v = w_next + d.den[1:] @ space.state("w0", "w1", "w2")  # A(z^-1) w
        r = d.z_s * space.state("r_prev") + v / d.k  # 1 / (k (1 - z_s z^-1))
        e1 = np.array([1.0, 0.0, 0.0])
        x_next = d.A_cl @ x + np.outer((np.eye(3) - d.A_cl) @ e1, origin) + B * d.K1 * r
        return {
            "c": x_next[0],
            "cd": x_next[1],
            "cdd": x_next[2],
            "pd": (C @ x_next)[0],
            "w0": w_next,
            "w1": space.state("w0"),
            "w2": space.state("w1"),
            "r_prev": r,
            "origin": origin,
        }

    def _initial_rows(self, x0: np.ndarray, zmp0: np.ndarray) -> dict[str, np.ndarray]:
        zero = np.zeros(2)
        return {
            "c": x0[0],
            "cd": x0[1],
            "cdd": x0[2],
            "pd": self.model.zmp(x0),
            "w0": zero,
            "w1": zero,
            "w2": zero,
            "r_prev": zero,
            "origin": zmp0,
        }

    def batch(self, zmp: np.ndarray) -> np.ndarray:
        """Vectorised run from rest over a whole reference: CoM states (n, 3, 2)."""
        return pzcsa_batch(self.model, self.design, zmp)
