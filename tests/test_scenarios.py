import numpy as np
import pytest

from zmpbench.errors import ScenarioError
from zmpbench.metrics import support_violation
from zmpbench.scenarios import (
    SCENARIOS,
    Foot,
    FootstepPlan,
    Step,
    all_scenario_ids,
    build_reference,
    foot_polygon,
    get_scenario,
    reference_from_array,
)


@pytest.mark.parametrize("spec", list(all_scenario_ids()))
def test_every_scenario_is_inside_its_support_and_stands_long_enough(spec):
    ref = get_scenario(spec)
    assert ref.zmp.shape == (ref.n, 2)
    assert ref.polygon_index.shape == (ref.n,)
    assert ref.standing_samples * ref.dt_s >= 2.4  # longer than the longest preview (2 s)
    viol = support_violation(ref, ref.zmp, np.arange(ref.n))
    assert viol.max() < 1e-12
    assert np.allclose(ref.x0[0], ref.zmp[0]) and np.all(ref.x0[1:] == 0)


def test_conventions_differ_only_in_double_support(ramped, stepped):
    assert ramped.n == stepped.n
    differ = np.any(np.abs(ramped.zmp - stepped.zmp) > 1e-12, axis=1)
    # at most the 0.1 s transfers (20 samples) of the 11 transfers differ
    assert 0 < differ.sum() <= 11 * 20
    assert np.allclose(ramped.zmp[-1], [2.7, 0.0])
    # stepped ZMP only takes foot centres and the midpoints
    jumps = np.abs(np.diff(stepped.zmp, axis=0)).sum(axis=1) > 0
    assert jumps.sum() == 11


def test_straight_matches_its_description(ramped):
    plan = ramped.plan
    xs = [s.foot.x for s in plan.steps]
    assert len(plan.steps) == 10
    assert np.allclose(np.diff(xs[:-1]), 0.3)
    assert all(abs(abs(s.foot.y) - 0.1) < 1e-12 for s in plan.steps)
    assert all(s.single_support_s + s.double_support_s == pytest.approx(0.8) for s in plan.steps)


def test_paper_walk_lasts_about_500_s():
    ref = get_scenario("paper-500s:stepped")
    assert 495 <= ref.n * ref.dt_s <= 505


def test_turn_feet_are_yawed_polygons():
    ref = get_scenario("turn")
    yaws = [s.foot.yaw for s in ref.plan.steps]
    assert max(yaws) > 1.0
    poly = foot_polygon(Foot(0, 0, np.pi / 2), 0.2, 0.1)
    assert np.allclose(np.ptp(poly, axis=0), [0.1, 0.2])


def test_scenario_ids_and_versions():
    assert get_scenario("straight-v1:stepped").name == "straight-v1:stepped"
    assert get_scenario("straight").name == "straight-v1:ramped"
    with pytest.raises(ScenarioError, match="known scenarios"):
        get_scenario("nowhere")
    with pytest.raises(ScenarioError, match="version"):
        get_scenario("straight-v9")
    with pytest.raises(ScenarioError, match="convention"):
        get_scenario("straight:wobbly")
    assert set(SCENARIOS) >= {
        "straight",
        "paper-500s",
        "side-step",
        "turn",
        "stop-and-go",
        "variable-timing",
    }


def test_bad_plans_are_rejected():
    with pytest.raises(ScenarioError, match="single_support_s"):
        FootstepPlan(Foot(0, 0.1), Foot(0, -0.1), (Step(Foot(0.3, 0.1), single_support_s=-1),))
    with pytest.raises(ScenarioError, match="at least one step"):
        FootstepPlan(Foot(0, 0.1), Foot(0, -0.1), ())
    plan = FootstepPlan(Foot(0, 0.1), Foot(0, -0.1), (Step(Foot(0.3, 0.1)),))
    with pytest.raises(ScenarioError, match="convention"):
        build_reference(plan, convention="smooth")


def test_reference_from_array_checks_its_input():
    t = np.arange(10) * 0.01
    z = np.zeros((10, 2))
    assert reference_from_array(t, z).dt_s == pytest.approx(0.01)
    t_bad = t.copy()
    t_bad[5] += 0.003
    with pytest.raises(ScenarioError, match="not uniform"):
        reference_from_array(t_bad, z)
    with pytest.raises(ScenarioError, match="at least 3"):
        reference_from_array(t[:2], z[:2])
    z_nan = z.copy()
    z_nan[3, 1] = np.nan
    with pytest.raises(ScenarioError, match="non-finite"):
        reference_from_array(t, z_nan)
