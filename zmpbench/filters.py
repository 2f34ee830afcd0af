"""Linear recursive filters over the first axis, the arithmetic of ``scipy.signal.lfilter``
(``axis=0``) without importing ``scipy.signal``: that package pulls in ``scipy.stats`` and
parses its docstrings at import, about a second of start-up in every process that solves
the ground truth (every run), for the one function used here.

    a_0 y(k) + a_1 y(k-1) + ... + a_p y(k-p) = b_0 x(k) + ... + b_q x(k-q),

history zero before k = 0, or the initial state ``zi`` of lfilter's transposed direct form
(its first max(p, q) outputs shifted by ``zi``). The right side is computed with shifted
slices, the recursion as a unit lower triangular banded system solved by LAPACK's
``dtbtrs``: forward substitution, y(k) = u(k) - a_1 y(k-1) - ..., no pivoting, O(n p).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg.lapack


def lfilter(b, a, x, zi=None) -> np.ndarray:
    """y = lfilter(b, a, x, axis=0[, zi]) for ``x`` (n, ...) float (the output only, in
    Fortran order where ``x`` is (n,) or (n, k)).

    b, a : numerator and denominator coefficients (``a[0]`` nonzero; both are divided by
    it); zi : lfilter's initial state, (max(len(a), len(b)) - 1, ...) as ``x``'s trailing
    shape. Raises ValueError for an ``a[0]`` of zero or a ``zi`` of another shape.
    """
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    if a[0] == 0.0:
        raise ValueError("lfilter: the leading denominator coefficient a[0] is zero")
    b, a = b / a[0], a / a[0]
    x = np.asarray(x, dtype=float)
    n, rest = x.shape[0], x.shape[1:]
    columns = int(np.prod(rest, dtype=int))
    flat = x.reshape(n, columns)
    u = np.empty((n, columns), order="F")  # LAPACK's order: solved in place, not copied
    np.multiply(flat, b[0], out=u)
    for j in range(1, min(b.size, n)):
        u[j:] += b[j] * flat[:-j]
    if zi is not None:
        order = max(a.size, b.size) - 1
        zi = np.asarray(zi, dtype=float)
        if zi.shape != (order, *rest):
            raise ValueError(f"lfilter: zi has shape {zi.shape}, expected {(order, *rest)}")
        m = min(order, n)
        u[:m] += zi.reshape(order, columns)[:m]
    p = min(a.size - 1, n - 1)
    if p <= 0 or u.size == 0:  # no recursion, or nothing to filter
        return u.reshape(x.shape)
    band = np.zeros((p + 1, n), order="F")
    band[0] = 1.0
    for j in range(1, p + 1):
        band[j, : n - j] = a[j]
    y, info = scipy.linalg.lapack.dtbtrs(band, u, uplo="L", diag="U", overwrite_b=1)
    if info != 0:  # a unit diagonal is never singular: an argument LAPACK refused
        raise ValueError(f"lfilter: LAPACK dtbtrs returned info = {info}")
    return y.reshape(x.shape)


def ss2tf(A, B, C, D=0.0) -> tuple[np.ndarray, np.ndarray]:
    """The transfer function (num, den) of a single-input single-output state space (A, B,
    C, D), as ``scipy.signal.ss2tf`` gives it: den = det(sI - A), num = det(sI - A + B C)
    + (D - 1) den, num of shape (1, order + 1)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    C = np.asarray(C, dtype=float).reshape(1, -1)
    d = float(np.asarray(D, dtype=float).ravel()[0])
    den = np.poly(A)
    num = np.poly(A - B @ C) + (d - 1.0) * den
    return num[None, :], den
