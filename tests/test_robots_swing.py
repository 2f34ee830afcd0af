"""Swing-foot trajectories of a footstep plan (no pinocchio needed)."""

import numpy as np
import pytest

from zmpbench.geometry import foot_polygon
from zmpbench.robots.swing import CLEARANCE_M, foot_motion, swings
from zmpbench.scenarios import get_scenario


@pytest.mark.parametrize("scenario", ["straight", "turn", "stop-and-go", "variable-timing"])
def test_a_foot_swings_exactly_while_the_reference_supports_the_other_alone(scenario):
    reference = get_scenario(scenario)
    plan = reference.plan
    motion = foot_motion(plan, reference.dt_s, reference.n)
    for sw in swings(plan, reference.dt_s):
        support = motion.pose[sw.k0 + 1, 1 - sw.foot]
        expected = foot_polygon(
            type(plan.left)(support[0], support[1], support[3]),
            plan.foot_length_m,
            plan.foot_width_m,
        )
        for k in range(sw.k0, sw.k1):  # the single-support polygon is the stance foot's
            assert np.allclose(reference.polygons[reference.polygon_index[k]], expected)
        assert reference.polygon_index[sw.k1] != reference.polygon_index[sw.k1 - 1]
        assert not motion.stance[sw.k0 + 1 : sw.k1, sw.foot].any()
        assert motion.stance[[sw.k0, sw.k1], sw.foot].all()
        assert motion.stance[sw.k0 : sw.k1 + 1, 1 - sw.foot].all()


def test_a_swing_lifts_to_the_clearance_and_lands_on_its_footprint_at_rest():
    reference = get_scenario("turn")
    dt = reference.dt_s
    motion = foot_motion(reference.plan, dt, reference.n)
    for sw, step in zip(swings(reference.plan, dt), reference.plan.steps, strict=True):
        path = motion.pose[sw.k0 : sw.k1 + 1, sw.foot]
        assert path[:, 2].max() == pytest.approx(CLEARANCE_M, rel=1e-3)
        assert np.allclose(path[0, [0, 1, 3]], [sw.start.x, sw.start.y, sw.start.yaw])
        assert np.allclose(path[-1], [step.foot.x, step.foot.y, 0.0, step.foot.yaw])
        speed = np.abs(np.diff(path, axis=0)) / dt  # zero at both ends, to O(T^2)
        span = sw.k1 - sw.k0
        scale = np.abs(path[-1] - path[0]).max() / (span * dt) + CLEARANCE_M / (span * dt)
        assert speed[0].max() < 1e-3 * scale and speed[-1].max() < 1e-3 * scale
    standing = motion.pose[: swings(reference.plan, dt)[0].k0]
    assert np.all(standing[:, :, 2] == 0.0)


def test_the_base_heading_is_halfway_between_the_feet_across_the_angle_wrap():
    reference = get_scenario("turn")
    motion = foot_motion(reference.plan, reference.dt_s, reference.n)
    yaw = motion.pose[:, :, 3]
    assert np.allclose(motion.base_yaw, yaw.mean(axis=1))
    wrapped = type(motion)(motion.pose.copy(), motion.stance)
    wrapped.pose[:, 0, 3] = np.pi - 0.1
    wrapped.pose[:, 1, 3] = -np.pi + 0.1  # 0.2 rad apart across +-pi
    assert np.allclose(np.cos(wrapped.base_yaw), -1.0)


@pytest.mark.parametrize("clearance_m", [0.0, 0.025, 0.1])
def test_every_swing_peaks_at_the_clearance_it_is_given(clearance_m):
    reference = get_scenario("straight")
    dt = reference.dt_s
    motion = foot_motion(reference.plan, dt, reference.n, clearance_m)
    for sw in swings(reference.plan, dt):
        height = motion.pose[sw.k0 : sw.k1 + 1, sw.foot, 2]
        # the peak at s = 1/2 is sampled to O((T / span)^2) of the clearance
        assert abs(height.max() - clearance_m) <= 1e-3 * clearance_m
        assert height.min() >= 0.0
    assert np.all(motion.pose[motion.stance][:, 2] == 0.0)  # a standing foot is on z = 0
