import numpy as np
import pytest
import scipy.signal

from zmpbench import make, run
from zmpbench.generators.pzcsa_lpf import tustin_lowpass


@pytest.mark.parametrize("spec", ["ramped", "stepped"])
def test_claimed_zmp_equals_reference_and_com_is_pzcsa_plus_lowpassed_error(
    model, ramped, stepped, spec
):
    ref = ramped if spec == "ramped" else stepped
    lpf = run(make("pzcsa-lpf"), ref, model)
    base = run(make("hong-pzcsa"), ref, model)
    assert lpf.ok and base.ok
    # seed eq. (11) with the corrected sign of eq. (9): p_hat = p_r
    assert np.abs(lpf.zmp_claimed - ref.zmp).max() < 1e-9
    # seed eqs. (7), (8), (10): c_hat = c_d + LPF(p_r - p_d)
    e = ref.zmp - base.zmp_claimed
    b, a = tustin_lowpass(model.dt_s, 0.0831)
    e_l = scipy.signal.lfilter(b, a, e, axis=0)
    assert np.abs(lpf.com[:, 0] - (base.com[:, 0] + e_l)).max() < 1e-9
    # the acceleration correction is w^2 (e_l - e)
    assert np.abs(lpf.com[:, 2] - (base.com[:, 2] + model.omega2 * (e_l - e))).max() < 1e-9


def test_printed_sign_of_eq9_would_break_eq11(model, ramped):
    """With e_l'' = w^2 (e - e_l) as printed, p_hat = p_d + 2 e_l - e, not p_r."""
    base = run(make("hong-pzcsa"), ramped, model)
    e = ramped.zmp - base.zmp_claimed
    b, a = tustin_lowpass(model.dt_s, 0.0831)
    e_l = scipy.signal.lfilter(b, a, e, axis=0)
    c_hat = base.com[:, 0] + e_l
    printed = c_hat - (base.com[:, 2] + model.omega2 * (e - e_l)) / model.omega2
    assert np.abs(printed - (base.zmp_claimed + 2 * e_l - e)).max() < 1e-9
    assert np.abs(printed - ramped.zmp).max() > 1e-3


def test_tustin_filter_has_unit_dc_gain_and_time_constant(model):
    b, a = tustin_lowpass(model.dt_s, 0.0831)
    assert b.sum() / a.sum() == pytest.approx(1.0)
    step = scipy.signal.lfilter(b, a, np.ones(2000))
    k63 = np.argmax(step >= 1 - np.exp(-1))
    assert k63 * model.dt_s == pytest.approx(0.0831, abs=model.dt_s)


def test_realized_zmp_differs_from_the_claim(model, ramped):
    """The construction's p_hat = p_r is algebra: the emitted positions realize another ZMP."""
    from zmpbench.metrics import realized_zmp

    lpf = run(make("pzcsa-lpf"), ramped, model)
    realized = realized_zmp(model, lpf.com[:, 0])
    assert np.abs(ramped.zmp[1:-1] - realized).max() > 1e-3
