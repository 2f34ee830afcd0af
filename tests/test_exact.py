import numpy as np
import pytest

from zmpbench import make, run
from zmpbench.generators.exact import exact_com
from zmpbench.metrics import trajectory_metrics
from zmpbench.scenarios import all_scenario_ids, get_scenario


@pytest.mark.parametrize("spec", [s for s in all_scenario_ids() if "paper" not in s])
def test_exact_zmp_equals_reference_and_is_a_jerk_trajectory(model, spec):
    ref = get_scenario(spec)
    states, jerk = exact_com(model, ref.zmp)
    assert np.abs(model.zmp(states) - ref.zmp).max() <= 1e-9
    # x(k+1) = A x(k) + B u(k) with the returned jerk
    predicted = np.einsum("ij,njk->nik", model.A, states[:-1]) + model.B[None] * jerk[:-1, None]
    assert np.abs(states[1:] - predicted).max() < 1e-10
    # starts at rest above the initial reference
    assert np.abs(states[0, 0] - ref.zmp[0]).max() < 1e-4
    assert np.abs(states[0, 1:]).max() < 1e-3


def test_exact_on_the_long_walk(model):
    ref = get_scenario("paper-500s:ramped")
    states, _ = exact_com(model, ref.zmp)
    assert np.abs(model.zmp(states) - ref.zmp).max() <= 1e-9
    assert np.abs(states[-1, 0] - ref.zmp[-1]).max() < 1e-4  # ends at rest


def test_consistency_gap_is_the_jerk_model_floor(model, ramped):
    """For a jerk-model trajectory D2c/T^2 - c'' = (T/6)(u_k - u_{k-1}) exactly."""
    states, jerk = exact_com(model, ramped.zmp)
    traj = run(make("exact"), ramped, model)
    metrics = trajectory_metrics(traj, ramped, model, states)
    floor = model.dt_s / 6.0 * np.abs(np.diff(jerk[:-1], axis=0)) / model.omega2
    assert metrics["consistency_max_m"] == pytest.approx(
        np.linalg.norm(floor, axis=1).max(), rel=1e-6
    )
    assert metrics["zmp_max_m"] <= 1e-9
    assert metrics["com_max_m"] == 0.0


def test_exact_is_translation_invariant(model, ramped):
    a, _ = exact_com(model, ramped.zmp)
    b, _ = exact_com(model, ramped.zmp + [100.0, -50.0])
    assert np.abs(b[:, 0] - a[:, 0] - [100.0, -50.0]).max() < 1e-9
