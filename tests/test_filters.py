"""The recursive filters agree with scipy.signal's, which the package no longer imports."""

import re
import subprocess
import sys

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from zmpbench.filters import lfilter, ss2tf


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    poles=st.integers(0, 3),
    zeros=st.integers(0, 3),
    n=st.integers(1, 400),
    trailing=st.sampled_from([(), (1,), (2,), (3, 2)]),
    with_state=st.booleans(),
)
def test_lfilter_is_scipy_signals_to_rounding(seed, poles, zeros, n, trailing, with_state):
    """Stable denominators up to third order, any numerator up to third order, any trailing
    shape, with and without an initial state: the same outputs to rounding, relative to
    their magnitude."""
    rng = np.random.default_rng(seed)
    a = np.atleast_1d(np.poly(rng.uniform(-0.97, 0.97, poles))) * rng.uniform(0.5, 2.0)
    b = rng.normal(size=zeros + 1)
    x = rng.normal(size=(n, *trailing))
    order = max(a.size, b.size) - 1
    if with_state and order > 0:
        zi = rng.normal(size=(order, *trailing))
        expected, _ = scipy.signal.lfilter(b, a, x, axis=0, zi=zi)
        got = lfilter(b, a, x, zi=zi)
    else:
        expected, got = scipy.signal.lfilter(b, a, x, axis=0), lfilter(b, a, x)
    assert got.shape == expected.shape
    assert np.abs(got - expected).max() <= 1e-12 * (1.0 + np.abs(expected).max())


def test_a_first_order_recursion_is_exactly_its_recurrence():
    """y(k) = x(k) + lam y(k-1) is the forward substitution itself: no other rounding."""
    x = np.random.default_rng(3).normal(size=(500, 2))
    y = lfilter([1.0], [1.0, -0.9], x)
    by_hand = np.empty_like(x)
    by_hand[0] = x[0]
    for k in range(1, len(x)):
        by_hand[k] = x[k] + 0.9 * by_hand[k - 1]
    assert np.abs(y - by_hand).max() <= 1e-15 * np.abs(by_hand).max()


@pytest.mark.parametrize(
    ("b", "a", "x", "zi"),
    [
        ([1.0], [1.0, -0.5, 0.06, 0.01], np.zeros((50, 0)), None),  # no columns
        ([1.0], [1.0, -0.5], np.empty((0, 2)), None),  # no samples
        ([2.0], [1.0], np.ones(3), np.zeros(0)),  # order 0, an empty state
        ([1.0, 0.5], [1.0, -0.5, 0.2], np.ones((2, 3)), None),  # fewer samples than the order
    ],
)
def test_lfilter_on_empty_and_short_inputs_is_scipy_signals(b, a, x, zi):
    if zi is None:
        expected, got = scipy.signal.lfilter(b, a, x, axis=0), lfilter(b, a, x)
    else:
        expected, got = scipy.signal.lfilter(b, a, x, axis=0, zi=zi)[0], lfilter(b, a, x, zi=zi)
    assert got.shape == expected.shape
    assert np.abs(got - expected).max(initial=0.0) <= 1e-12 * (1.0 + np.abs(x).max(initial=0.0))


def test_ss2tf_is_scipy_signals():
    rng = np.random.default_rng(7)
    for _ in range(20):
        A, B, C = rng.normal(size=(3, 3)), rng.normal(size=(3, 1)), rng.normal(size=(1, 3))
        num, den = ss2tf(A, B, C)
        ref_num, ref_den = scipy.signal.ss2tf(A, B, C, np.zeros((1, 1)))
        scale = 1.0 + np.abs(ref_num).max() + np.abs(ref_den).max()
        assert num.shape == ref_num.shape and den.shape == ref_den.shape
        assert np.abs(num - ref_num).max() <= 1e-12 * scale
        assert np.abs(den - ref_den).max() <= 1e-12 * scale


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"a": [0.0, 1.0]}, "a[0] is zero"),
        ({"zi": np.zeros((2, 2))}, "zi has shape (2, 2), expected (1, 2)"),
    ],
)
def test_lfilter_names_a_bad_argument(kwargs, message):
    args = {"b": [1.0], "a": [1.0, -0.5], "x": np.ones((5, 2))} | kwargs
    with pytest.raises(ValueError, match=re.escape(message)):
        lfilter(**args)


def test_a_run_does_not_import_scipy_signal():
    """The worker's path (a run of every built-in generator family's module and the
    ground truth) leaves scipy.signal and scipy.stats unimported: a second of start-up."""
    code = (
        "import sys, zmpbench.bench, zmpbench.freshrun, zmpbench.cli\n"
        "from zmpbench import make, run\n"
        "from zmpbench.scenarios import get_scenario\n"
        "ref = get_scenario('straight:ramped', 0.005)\n"
        "for name in ('exact', 'hong-pzcsa', 'pzcsa-lpf', 'dcm-vrp', 'kajita-preview'):\n"
        "    assert run(make(name), ref).ok, name\n"
        "print(sorted(m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
