"""DCM pattern generation with the VRP at the ZMP (Englsberger, Ott and Albu-Schaeffer 2015).

The divergent component of motion xi = c + c'/w of the LIPM c'' = w^2 (c - p) obeys
xi' = w (xi - p) and c' = w (xi - c) (Englsberger et al. 2015; on flat ground
the virtual repellent point is the ZMP raised by the CoM height, so its horizontal part is
p). Per axis, at each tick k, from the window p_0 .. p_N of the reference (p_j at tick
k + j, T the control period, a = exp(-w T)); docs/methods.md#dcm-vrp:

* **Backward plan** from the end of the visible plan, where the DCM rests on its last
  ZMP: xi_N = p_N (2015, the DCM at the end of the preview on the final VRP). Between
  samples the reference is interpolated and the DCM solved in closed form per interval:

  - ``"linear"`` (first-order hold): p(t) = p_j + s (t - t_j), s = (p_{j+1} - p_j)/T,
    xi(t) = p(t) + s/w + exp(w (t - t_{j+1})) (xi_{j+1} - p_{j+1} - s/w), the exact DCM
    of a linearly moving VRP: a ramped double-support transfer (the continuous transfer
    of Englsberger et al. IROS 2014) is followed exactly. IROS 2014 interpolates the DCM
    itself by a polynomial across double support, which leaves the VRP continuous but
    not on a prescribed ramp; where the benchmark prescribes the ZMP, this module keeps
    the exact solution for it;
  - ``"hold"`` (zero-order hold, p = p_j on [t_j, t_{j+1}), a stepped reference jumps at
    its samples): xi(t) = p_j + exp(w (t - t_{j+1})) (xi_{j+1} - p_j), the 2015 paper's
    solution for a constant VRP (over a run of equal samples it compounds to the
    per-step exponential).

  Both give xi_j = a xi_{j+1} + beta0 p_j + beta1 p_{j+1}, so the backward recursion is a
  fixed linear functional of the window, xi_0 = W @ p (:func:`dcm_weights`): one O(N)
  product per tick with weights computed at setup.
* **CoM** from the generator's own state: c' = w (xi - c) integrated exactly over the tick
  with the planned xi(t) of that interval, c_{k+1} = a c_k + g0 p_0 + g1 p_1 + g2 xi_1.
* **Emitted state** at tick k: (c_k, w (xi_0 - c_k), w^2 (c_k - p_0)), the second-order
  LIPM's velocity and acceleration, not the jerk model's. Its model ZMP is the reference
  by construction, so the generator claims no desired ZMP (None): a claimed-ZMP error
  would be zero by definition, not a measurement. The ZMP its positions realize and the
  gap between c'' and the positions' second difference are what they are; the metrics
  report them.

With a preview longer than the walk the samples are those of the exact continuous LIPM
solution for the interpolated ZMP (piecewise constant for ``"hold"``, piecewise linear
through the samples for ``"linear"``). The CoM velocity and acceleration of ``x0`` are not
state of the method (c' follows from c and the plan): a start with another velocity is
emitted with the plan's.

**Feedback mode** (``state`` given to ``step``): the DCM is planned from the window as
always (backward from its end: the plan does not depend on the state), the CoM plan is
re-anchored each tick at the measured c, and the command is the DCM tracking law of
Englsberger et al. 2015 (xi - xi_d decays at the rate ``k_dcm`` = 3 1/s) discretised
exactly for a ZMP held over the tick: with the measured xi = c + c'/w,
xi+ = p + exp(w T) (xi - p), and the command p makes xi+ - xi_1 = exp(-k_dcm T) (xi - xi_0):

    p = (exp(w T) xi - xi_1 - exp(-k_dcm T) (xi - xi_0)) / (exp(w T) - 1)

(xi_0, xi_1 the plan at ticks k, k + 1). On the plan (xi = xi_0) it is the ZMP held over
the tick that carries the planned DCM from xi_0 to xi_1: the reference itself for
``"hold"``, its tick average for ``"linear"``. To O(T) it is the DCM stabilizer
p_0 + (1 + k_dcm/w)(xi - xi_0) (docs/methods.md#closed-loop) with the same gain, so with
equal gains feedback and ``stabilizer`` modes differ by that discretisation only.
"""

from __future__ import annotations

import math
from typing import ClassVar, NamedTuple

import numpy as np

from zmpbench.filters import lfilter
from zmpbench.generators.base import OnlineGenerator
from zmpbench.model import CartTable
from zmpbench.params import check_choice, check_positive

INTERPOLATIONS = ("linear", "hold")


class IntervalCoefficients(NamedTuple):
    """The closed form over one control period T [s] for a given interpolation.

    xi_j = a xi_{j+1} + beta0 p_j + beta1 p_{j+1}                (DCM, backward)
    c_{j+1} = a c_j + g0 p_j + g1 p_{j+1} + g2 xi_{j+1}          (CoM, forward)
    """

    a: float
    beta0: float
    beta1: float
    g0: float
    g1: float
    g2: float


def interval_coefficients(omega: float, dt_s: float, interpolation: str) -> IntervalCoefficients:
    """Coefficients of :class:`IntervalCoefficients` for w = omega [1/s] and T = dt_s [s].

    The CoM step is c(T) = a c(0) + w int_0^T exp(-w (T - tau)) xi(tau) dtau with the
    interval's xi(tau) above; the exponential part of xi contributes (1 - a^2)/2 times its
    amplitude at the interval's end, the rest is the filter's response to p(t) + s/w,
    which is p(T) - a p(0). Each row sums to one (rest is an equilibrium).
    """
    a = math.exp(-omega * dt_s)
    half = (1.0 - a * a) / 2.0
    if interpolation == "hold":
        return IntervalCoefficients(a, 1.0 - a, 0.0, 1.0 - a - half, 0.0, half)
    # the slope term s/w = (p_1 - p_0)/(w T), through the DCM's and the CoM's factors
    ramp_xi, ramp_c = (1.0 - a) / (omega * dt_s), half / (omega * dt_s)
    return IntervalCoefficients(
        a, 1.0 - ramp_xi, ramp_xi - a, ramp_c - a, 1.0 - half - ramp_c, half
    )


def dcm_weights(coef: IntervalCoefficients, n: int) -> np.ndarray:
    """Weights W (n + 1,) with xi_0 = W @ p[0 .. n] for the backward plan ending at xi_n = p_n."""
    powers = coef.a ** np.arange(n + 1)
    weights = np.zeros(n + 1)
    weights[:-1] += coef.beta0 * powers[:-1]
    weights[1:] += coef.beta1 * powers[:-1]
    weights[-1] += powers[-1]
    return weights


def plan_dcm(coef: IntervalCoefficients, zmp: np.ndarray) -> np.ndarray:
    """The planned DCM (n, k) [m] at every sample of a window zmp (n, k) [m], xi_n-1 = p_n-1.

    The backward recursion run as a filter over the reversed window (for inspection and
    tests; a tick needs only xi_0 and xi_1, see :func:`dcm_weights`).
    """
    rev = np.asarray(zmp, dtype=float)[::-1]
    b, den = [coef.beta0, coef.beta1], [1.0, -coef.a]
    zi = ((1.0 - coef.beta0) * rev[0])[None, :]  # makes the first output rev[0]
    xi = lfilter(b, den, rev, zi=zi)
    return xi[::-1]


class DcmVrp(OnlineGenerator):
    """DCM planned backward from the preview's end, VRP = ZMP (Englsberger et al. 2015).

    Parameters
    ----------
    preview_samples : N, future reference samples seen; the plan ends at tick k + N with
        the DCM on that sample's ZMP {integer > 0}.
    interpolation : the reference between samples, ``"linear"`` (first-order hold, the
        default: a ramped double-support transfer is reproduced exactly, and a sample is
        a value the ZMP passes through, as in the benchmark's exact solution) or
        ``"hold"`` (zero-order hold: every sample holds until the next, a stepped
        reference jumps at its samples; read against samples the ZMP passes through,
        the hold is late by T/2, and so is the CoM) {"linear", "hold"}.
    """

    #: the emitted acceleration is w^2 (c - p_ref): the model ZMP is the reference
    zero_by_construction = {"zmp": "definition"}
    #: besides the window: the measured state, in feedback mode (None in open loop)
    receives = frozenset({"state"})
    #: rate [1/s] at which the DCM error decays in feedback mode (Englsberger et al.
    #: 2015's DCM tracking gain; the closed loop's stabilizer default k_xi)
    k_dcm: ClassVar[float] = 3.0

    def __init__(self, preview_samples: int = 320, interpolation: str = "linear") -> None:
        super().__init__()
        check_positive("preview_samples", preview_samples, integer=True)
        check_choice("interpolation", interpolation, INTERPOLATIONS)
        self.preview_samples = int(preview_samples)
        self.interpolation = interpolation
        self._c = np.zeros(2)

    def preview(self, model: CartTable) -> int:
        return self.preview_samples

    def setup(self, model: CartTable) -> None:
        super().setup(model)
        n = self.preview_samples
        w, w2 = model.omega, model.omega2
        coef = interval_coefficients(w, model.dt_s, self.interpolation)
        # A tick is one linear map of the window and the CoM c_k (rows of the output):
        # [c_k, c_k', c_k'', c_{k+1}] = M @ window + [1, -w, w^2, a] c_k
        M = np.zeros((4, n + 1))
        M[1] = w * dcm_weights(coef, n)  # c' = w (xi_0 - c)
        M[2, 0] = -w2  # c'' = w^2 (c - p_0)
        M[3, 1:] = coef.g2 * dcm_weights(coef, n - 1)  # xi_1, planned from the same window
        M[3, :2] += [coef.g0, coef.g1]
        self._M = M
        self._on_com = np.array([[1.0], [-w], [w2], [coef.a]])
        self.coef = coef
        # feedback mode: the command is alpha xi + W @ window, xi = c + c'/w measured, with
        # W = (d xi_0 - xi_1) / (g - 1) over the window (module docstring), one row beside M
        growth, decay = math.exp(w * model.dt_s), math.exp(-self.k_dcm * model.dt_s)
        xi_1 = np.r_[0.0, dcm_weights(coef, n - 1)]
        command = (decay * dcm_weights(coef, n) - xi_1) / (growth - 1.0)
        self._M_feedback = np.vstack([M, command])
        self._alpha = (growth - decay) / (growth - 1.0)
        self._alpha_w = self._alpha / w  # on the measured c'

    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        self._c = np.array(x0[0], dtype=float)

    def step(
        self, window: np.ndarray, state: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """One tick; with ``state`` (3, 2), the measured CoM state: feedback mode, which
        returns the plan for tick k (the CoM re-anchored at the measured c of tick k - 1)
        and the ZMP command (2,) of the DCM law (module docstring)."""
        if state is None:
            out = self._M @ window
            out += self._on_com * self._c
            self._c = out[3]
            return out[:3], None
        state = np.asarray(state, dtype=float)
        out = self._M_feedback @ window
        out[:4] += self._on_com * self._c
        command = out[4] + self._alpha * state[0] + self._alpha_w * state[1]
        self._c = out[3] + self.coef.a * (state[0] - self._c)  # from the measured c
        return out[:3], command
