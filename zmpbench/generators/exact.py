"""The exact (infinite-preview) solution: the stable inverse of the discrete jerk model."""

from __future__ import annotations

import numpy as np

from zmpbench.filters import lfilter
from zmpbench.generators.base import OfflineGenerator
from zmpbench.model import CartTable


def exact_com(model: CartTable, zmp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounded CoM trajectory of the jerk model whose ZMP equals ``zmp`` at every sample.

    zmp : (n, k) reference [m], taken as constant before its first and after its last
    sample. Returns (states (n, 3, k), jerk (n, k)).

    With v = c', a = c'' and c = p + a/w^2 substituted into x(k+1) = A x(k) + B u(k), the
    jerk u = (a(k+1) - a(k))/T drops out and the zero dynamics
    y(k+1) = F y(k) + G0 p(k) + G1 p(k+1), y = [v, a], has the plant's zeros z_s and z_u as
    eigenvalues (docs/methods.md#cart-table-model and #exact-solution). The stable mode is
    run forward from its
    steady state, the unstable one backward from the end (the stable inverse, i.e. PZCSA
    with m -> infinity), two first-order recursions. Positions come from c = p + a/w^2, so
    the model ZMP equals the reference to rounding, and the states are a jerk-model
    trajectory (tests check x(k+1) = A x(k) + B u(k)).
    """
    zmp = np.asarray(zmp, dtype=float)
    T, w2 = model.dt_s, model.omega2
    # a(k+1) (1/w2 - T^2/6) = p(k) - p(k+1) + a(k) (1/w2 + T^2/3) + T v(k)
    # v(k+1) = v(k) + T/2 (a(k) + a(k+1))
    alpha = 1.0 / w2 - T * T / 6.0
    row_a = np.array([T, 1.0 / w2 + T * T / 3.0]) / alpha
    g_a = np.array([1.0, -1.0]) / alpha  # on [p(k), p(k+1)]
    F = np.array([[1.0 + T / 2 * row_a[0], T / 2 + T / 2 * row_a[1]], row_a])
    G = np.array([T / 2 * g_a, g_a])  # (2, 2) on [p(k), p(k+1)]
    lam, V = np.linalg.eig(F)
    lam, V = lam.real, V.real
    order = np.argsort(np.abs(lam))  # stable first
    lam, V = lam[order], V[:, order]
    beta = np.linalg.solve(V, G)  # modes: xi(k+1) = lam xi(k) + beta0 p(k) + beta1 p(k+1)

    p0 = zmp[0]
    rel = zmp - p0  # relative coordinates keep magnitudes small on long walks
    n, k = rel.shape
    modes = np.empty((2, n, k))
    # stable mode, forward: xi(k) = lam xi(k-1) + beta1 p(k) + beta0 p(k-1); steady at 0
    ls, (b0s, b1s) = lam[0], beta[0]
    modes[0] = lfilter([b1s, b0s], [1.0, -ls], rel)
    # unstable mode, backward: xi(k) = (xi(k+1) - beta0 p(k) - beta1 p(k+1)) / lam_u
    lu, (b0u, b1u) = lam[1], beta[1]
    rev = rel[::-1]
    steady = (b0u + b1u) * rev[0] / (1.0 - lu)
    zi = (steady - (-b0u / lu) * rev[0])[None, :]  # lfilter state for a steady start
    back = lfilter([-b0u / lu, -b1u / lu], [1.0, -1.0 / lu], rev, zi=zi)
    modes[1] = back[::-1]
    y = np.einsum("ij,jnk->nik", V, modes)  # (n, 2, k): [v, a]
    states = np.empty((n, 3, k))
    states[:, 1] = y[:, 0]
    states[:, 2] = y[:, 1]
    states[:, 0] = zmp + y[:, 1] / w2
    jerk = np.zeros((n, k))
    jerk[:-1] = np.diff(states[:, 2], axis=0) / T
    return states, jerk


class Exact(OfflineGenerator):
    """Exact stable inverse of the jerk model: zero model ZMP error, infinite preview.

    The ground truth for every CoM error: the unique bounded jerk-model trajectory whose
    ZMP equals the reference at every sample (docs/methods.md#exact-solution). It starts at
    rest only
    up to the influence of the future, about exp(-w t_stand) of the first ZMP change.
    """

    #: its ZMP is the reference to rounding, and it is what CoM errors are measured against
    zero_by_construction = {"zmp": "exact solution", "com": "definition"}

    def __init__(self) -> None:
        super().__init__()

    def solve(self, zmp: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, None]:
        states, _ = exact_com(self.model, zmp)
        return states, None
