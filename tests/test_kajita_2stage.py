"""Kajita 2003's two-stage preview control: the multibody ZMP error corrected."""

# ruff: noqa: E402 (the imports follow the skip without pinocchio)

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from zmpbench import make, run
from zmpbench.reference import Reference
from zmpbench.robots import robot_unavailable_reason
from zmpbench.robots.evaluate import multibody_metrics, whole_body
from zmpbench.scenarios import get_scenario

if robot_unavailable_reason("talos"):
    pytest.skip(robot_unavailable_reason("talos"), allow_module_level=True)


def _multibody(generator, reference, model, **params):
    traj = run(make(generator, **params), reference, model)
    assert traj.ok, traj.error
    body = whole_body(traj.com[:, 0, :], reference.plan, model, "talos")
    return traj, multibody_metrics(body, traj, reference, model)[0]


@pytest.mark.parametrize("convention", ["ramped", "stepped"])
def test_two_stage_reduces_the_multibody_zmp_error_of_kajita_preview(talos_model, convention):
    reference = get_scenario(f"straight:{convention}")
    _, single = _multibody("kajita-preview", reference, talos_model)
    traj, double = _multibody("kajita-2stage", reference, talos_model)
    assert double["zmp_multibody_rms_m"] < 0.5 * single["zmp_multibody_rms_m"]
    if convention == "ramped":  # stepped: the max is the ZMP jump, which no CoM follows
        assert double["zmp_multibody_max_m"] < 0.5 * single["zmp_multibody_max_m"]
    else:
        assert double["zmp_multibody_max_m"] < single["zmp_multibody_max_m"]
    first = traj.extras["stage_zmp_error_max_m"][0]  # its own stage-1 error is kajita's
    assert first == pytest.approx(single["zmp_multibody_max_m"], rel=1e-9)


def test_stage_one_is_kajita_preview_and_a_second_pass_corrects_further(talos_model):
    reference = get_scenario("straight")
    plain = run(make("kajita-preview"), reference, talos_model)
    stage1 = make("kajita-2stage")
    stage1.setup(talos_model)
    assert np.allclose(stage1._preview(reference.zmp, reference.x0), plain.com, atol=1e-12)
    _, once = _multibody("kajita-2stage", reference, talos_model)
    _, twice = _multibody("kajita-2stage", reference, talos_model, passes=2)
    assert twice["zmp_multibody_rms_m"] < once["zmp_multibody_rms_m"]


def test_without_a_footstep_plan_it_returns_stage_one_with_a_warning(talos_model):
    reference = get_scenario("straight")
    bare = Reference("csv", reference.dt_s, reference.zmp)
    traj = run(make("kajita-2stage"), bare, talos_model)
    plain = run(make("kajita-preview"), bare, talos_model)
    assert traj.ok and np.allclose(traj.com, plain.com, atol=1e-12)
    assert traj.extras["second_stage"] == "not applied: no footstep plan"
    assert any("no footstep plan" in w for w in traj.extras["warnings"])


def test_an_offline_generator_is_handed_the_plan_known_at_the_start():
    reference = get_scenario("replan-longer@0.5")
    assert reference.known_plan(0) is not reference.plan
    assert reference.known_plan(0) == get_scenario("straight").plan
    assert reference.known_plan(reference.n - 1) is reference.plan


@pytest.mark.parametrize(
    "params", [{"robot": "asimo"}, {"passes": 0}, {"swing_height_m": -0.1}, {"q_e": -1.0}]
)
def test_bad_parameters_are_refused_by_name(params):
    from zmpbench.errors import ParameterError

    with pytest.raises(ParameterError, match=next(iter(params))):
        make("kajita-2stage", **params)
