"""The seed paper's method: PZCSA with low-pass-filter compensation of ZMP and CoM errors.

On top of :mod:`zmpbench.generators.pzcsa` (seed section 3, Fig. 2):

    e(k)   = p_r(k) - p_d(k)                                       seed eq. (7)
    E_l/E  = T (1 + z^-1) / ((T + 2 sigma) + (T - 2 sigma) z^-1)   seed eq. (8), Tustin
    e_l''  = w^2 (e_l - e)                                         seed eq. (9), sign fixed
    c_hat  = c_d + e_l                                             seed eq. (10)
    p_hat  = c_hat - (c_d'' + e_l'') / w^2                         seed eq. (11)

Sign of eq. (9): as printed, e_l'' = w^2 (e - e_l), which makes eq. (11) give
p_hat = p_d + 2 e_l - e instead of the claimed p_hat = p_r. With e_l'' = w^2 (e_l - e),
p_hat = c_d + e_l - c_d''/w^2 - e_l + e = p_d + e = p_r, the property the seed states;
this module follows that sign.

What the construction does not give: w^2 (e_l - e) is not the second derivative of the
filtered e_l, so the emitted positions c_hat realize a ZMP other than p_hat. The metrics
report both (claimed and realized ZMP error). The emitted velocity is c_d' + e_l' with
e_l' = (e - e_l)/sigma, the derivative of the continuous filter 1/(sigma s + 1) (the
seed does not define a compensated velocity).

``compensation="consistent"`` (not in the seed) emits the same positions c_hat with the
compensation's true derivatives instead, the central differences of e_l:

    c_hat'(k)  = c_d'(k)  + (e_l(k+1) - e_l(k-1)) / (2 T)
    c_hat''(k) = c_d''(k) + (e_l(k+1) - 2 e_l(k) + e_l(k-1)) / T^2

so that p_hat = c_hat - c_hat''/w^2 is the ZMP the positions realize, up to PZCSA's own
jerk-model gap (docs/methods.md#metrics, (10.6)), and its claimed error shows the
compensation term instead of hiding it. The state of tick k + 1, computed during tick k,
needs e_l(k+2), hence p_d(k+2), which reads p_r up to k + m + 2: this variant declares a
preview of m + 2, one sample more than the seed's. At
tick 0 the first and second differences would need e_l(1), unknown before the first
window: the emitted velocity and acceleration there are the initial state's.
(docs/methods.md#lpf-compensation)

Feedback mode: in open loop e = p_r - p_d is a function of the reference alone (the
PZCSA error identity), and so is the compensation e_l; the pattern therefore keeps running
unfed, as in open loop, and gives e_l and the generator's plan. PZCSA's LQR acts on the
measured state less the compensation (the PZCSA rows [c_d, c_d', c_d''] of a copy of the
state become the measured [c, c', c''] minus what the compensation adds to the emitted
state at that tick: c_hat - c_d, and so on), and the command is its end-of-tick ZMP
p_d(k+1) from that state shifted by the compensation e_l(k+1): two updates per tick. Not
p_hat: the seed's p_hat is p_r whatever the state (eq. (11) by construction), so
commanding it would cancel the LQR's correction and run the plant open loop on the
reference. Nor e_l from the fed state: there e = p_r - p_d contains the LQR's correction,
which the filter then removes after sigma, and the loop diverges. The shift e_l leaves
out the compensation's acceleration term, e_l''/w^2.
"""

from __future__ import annotations

import numpy as np

from zmpbench.filters import lfilter
from zmpbench.generators.linear import RowSpace
from zmpbench.generators.pzcsa import HongPzcsa, pzcsa_batch
from zmpbench.model import CartTable
from zmpbench.params import check_choice, check_positive

COMPENSATIONS = ("seed", "consistent")


def tustin_lowpass(dt_s: float, sigma_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the Tustin discretisation of 1/(sigma s + 1) (seed eq. (8))."""
    b = np.array([dt_s, dt_s])
    a = np.array([dt_s + 2.0 * sigma_s, dt_s - 2.0 * sigma_s])
    return b / a[0], a / a[0]


def compensate(
    model: CartTable,
    sigma_s: float,
    com_d: np.ndarray,
    zmp_r: np.ndarray,
    compensation: str = "seed",
) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised compensation of a PZCSA trajectory: (CoM (n, 3, 2), p_hat (n, 2)).

    com_d : (n, 3, 2) PZCSA states; zmp_r : (n, 2) reference. Filter history is zero.
    With ``compensation="consistent"`` both carry one more sample, n + 1 (e_l(k+1) is
    needed at k = n - 1), and the n first samples are returned.
    """
    w2, T = model.omega2, model.dt_s
    e = zmp_r - model.zmp(com_d)
    b, a = tustin_lowpass(T, sigma_s)
    e_l = lfilter(b, a, e)
    out = np.array(com_d, dtype=float)
    out[:, 0] += e_l
    if compensation == "seed":
        out[:, 1] += (e - e_l) / sigma_s
        out[:, 2] += w2 * (e_l - e)
    else:
        # samples 1 .. n - 1 (of n + 1); tick 0 keeps the initial state's derivatives
        out[1:-1, 1] += (e_l[2:] - e_l[:-2]) / (2.0 * T)
        out[1:-1, 2] += (e_l[2:] - 2.0 * e_l[1:-1] + e_l[:-2]) / T**2
        out = out[:-1]
    return out, model.zmp(out)


class _Later:
    """A :class:`RowSpace` seen ``shift`` ticks later: its window rows j + shift, as a
    window of ``n_window`` rows, and given expressions for the named states (else the
    space's own); lets PZCSA's recursion be composed with itself."""

    def __init__(
        self,
        space: RowSpace,
        shift: int,
        n_window: int,
        states: dict[str, np.ndarray] | None = None,
    ) -> None:
        self._space, self._shift, self._n, self._states = space, shift, n_window, states

    def state(self, *names: str) -> np.ndarray:
        if self._states is None:
            return self._space.state(*names)
        rows = [self._states[name] for name in names]
        return rows[0] if len(names) == 1 else np.vstack(rows)

    def window(self, j: int | slice) -> np.ndarray:
        return self._space.window(np.arange(self._n)[j] + self._shift)


class PzcsaLpf(HongPzcsa):
    """PZCSA with the seed's low-pass-filter compensation of ZMP and CoM errors.

    Parameters
    ----------
    m : order of the PZCSA series (reads m + 1 future samples; m + 2 when consistent)
        {integer > 0}.
    r : LQR jerk weight {> 0}.
    sigma : time constant [s] of the low-pass filter (seed: 0.0831 s, numerically h/g)
        {> 0}.
    compensation : "seed" (the compensating acceleration w^2 (e_l - e) of seed eq. (9),
        so p_hat = p_r by construction) or "consistent" (the true second difference of
        e_l, so p_hat is the ZMP the positions realize) {"seed", "consistent"}.
    """

    state_names = (
        ["c_hat", "cd_hat", "cdd_hat", "p_hat"] + HongPzcsa.state_names + ["p_r", "e", "e_l"]
    )

    def __init__(
        self, m: int = 320, r: float = 1e-6, sigma: float = 0.0831, compensation: str = "seed"
    ) -> None:
        super().__init__(m=m, r=r)
        check_positive("sigma", sigma)
        check_choice("compensation", compensation, COMPENSATIONS)
        self.sigma = sigma
        self.compensation = compensation

    @property
    def zero_by_construction(self) -> dict[str, str]:  # type: ignore[override]
        """The seed's acceleration makes p_hat = p_r (eq. (11)): claimed and model ZMP are
        the reference by the definition of its output; the consistent variant's are
        measured."""
        seed = self.compensation == "seed"
        return {"zmp": "definition", "zmp_claimed": "definition"} if seed else {}

    def preview(self, model: CartTable) -> int:
        return self.m + (2 if self.compensation == "consistent" else 1)

    def _next_rows(self, space: RowSpace) -> dict[str, np.ndarray]:
        consistent = self.compensation == "consistent"
        # PZCSA reads a window of m + 2 rows; the consistent variant's has one more
        now = _Later(space, 0, self.m + 2) if consistent else space
        rows = super()._next_rows(now)  # PZCSA at k + 1
        w2 = self.model.omega2
        b, a = tustin_lowpass(self.model.dt_s, self.sigma)
        p_r = space.window(1)  # p_r(k + 1)
        e = p_r - rows["pd"]
        e_l = b[0] * e + b[1] * space.state("e") - a[1] * space.state("e_l")
        rows.update(p_r=p_r, e=e, e_l=e_l, c_hat=rows["c"] + e_l)
        if consistent:
            ahead = super()._next_rows(_Later(space, 1, self.m + 2, rows))  # PZCSA at k + 2
            e_next = space.window(2) - ahead["pd"]
            e_l_next = b[0] * e_next + b[1] * e - a[1] * e_l
            T = self.model.dt_s
            rows["cd_hat"] = rows["cd"] + (e_l_next - space.state("e_l")) / (2.0 * T)
            rows["cdd_hat"] = rows["cdd"] + (e_l_next - 2.0 * e_l + space.state("e_l")) / T**2
        else:
            rows["cd_hat"] = rows["cd"] + (e - e_l) / self.sigma
            rows["cdd_hat"] = rows["cdd"] + w2 * (e_l - e)
        rows["p_hat"] = rows["c_hat"] - rows["cdd_hat"] / w2
        return rows

    def setup(self, model: CartTable) -> None:
        super().setup(model)
        index = {name: i for i, name in enumerate(self.state_names)}
        core = [index["c"], index["cd"], index["cdd"]]
        self._pd, self._e_l = index["pd"], index["e_l"]
        # p_d(k+1) of the fed state less that of the pattern: linear in state - c_hat rows
        self._pd_on_core = self.M[self._pd, core].copy()  # (3,)

    def _feedback_tick(
        self, s: np.ndarray, state: np.ndarray, window: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pattern runs on, unfed (its compensation is a function of the reference);
        PZCSA's CoM rows := measured less the compensation, that is the pattern's PZCSA rows
        plus (state - s[:3]), give p_d(k+1) = the pattern's + M[pd, core] (state - s[:3])."""
        self._s = self.M @ s + self.N @ window  # the pattern and its filter, open loop
        p_d = self._s[self._pd] + self._pd_on_core @ (state - s[:3])
        return s[:3], p_d + self._s[self._e_l]

    def _initial_rows(self, x0: np.ndarray, zmp0: np.ndarray) -> dict[str, np.ndarray]:
        rows = super()._initial_rows(x0, zmp0)
        b, _ = tustin_lowpass(self.model.dt_s, self.sigma)
        e = zmp0 - rows["pd"]
        e_l = b[0] * e  # filter history zero before tick 0
        rows.update(p_r=zmp0, e=e, e_l=e_l, c_hat=x0[0] + e_l)
        if self.compensation == "consistent":  # e_l(1) is not known yet: x0's derivatives
            rows.update(cd_hat=x0[1], cdd_hat=x0[2])
        else:
            rows.update(
                cd_hat=x0[1] + (e - e_l) / self.sigma,
                cdd_hat=x0[2] + self.model.omega2 * (e_l - e),
            )
        rows["p_hat"] = rows["c_hat"] - rows["cdd_hat"] / self.model.omega2
        return rows

    def batch(self, zmp: np.ndarray) -> np.ndarray:
        zmp = np.asarray(zmp, dtype=float)
        if self.compensation == "consistent":  # one sample more: e_l(k + 1) at the end
            zmp = np.vstack([zmp, zmp[-1:]])
        com_d = pzcsa_batch(self.model, self.design, zmp)
        return compensate(self.model, self.sigma, com_d, zmp, self.compensation)[0]
