"""Whole-body validation: robot models, inverse kinematics, multibody ZMP, output files."""

# ruff: noqa: E402 (the imports follow the skip without pinocchio)

import importlib.util
import re
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

pin = pytest.importorskip("pinocchio")

from zmpbench import CartTable, make, run
from zmpbench.bench import Job, evaluate
from zmpbench.cli import main
from zmpbench.errors import MissingDependency, ScenarioError
from zmpbench.generators.base import has_feedback
from zmpbench.metrics import realized_zmp
from zmpbench.registry import get_class as get_generator_class
from zmpbench.robots import get_robot, robot_unavailable_reason
from zmpbench.robots import model as robot_model
from zmpbench.robots.dynamics import multibody_zmp, tangent_differences
from zmpbench.robots.evaluate import whole_body
from zmpbench.robots.ik import solve_motion
from zmpbench.robots.swing import FootMotion, foot_motion
from zmpbench.scenarios import get_scenario, scenario_disturbances

if robot_unavailable_reason("talos"):
    pytest.skip(robot_unavailable_reason("talos"), allow_module_level=True)


@pytest.fixture(scope="module")
def straight_walk(talos, talos_model):
    """kajita-preview on straight at Talos' height, executed by Talos."""
    reference = get_scenario("straight")
    traj = run(make("kajita-preview"), reference, talos_model)
    return reference, traj, whole_body(traj.com[:, 0, :], reference.plan, talos_model, "talos")


def _standing(robot, n):
    """Both soles flat where the nominal posture has them, for n ticks."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_nominal)
    pose = np.zeros((n, 2, 4))
    for i, fid in enumerate(robot.foot_ids):
        pose[:, i, :2] = data.oMf[fid].translation[:2]
    return FootMotion(pose, np.ones((n, 2), dtype=bool))


def test_the_cart_table_height_is_the_nominal_posture_s_com_above_its_soles(talos):
    data = talos.model.createData()
    q = talos.q_nominal
    pin.framesForwardKinematics(talos.model, data, q)
    soles = np.array([data.oMf[f].translation for f in talos.foot_ids])
    assert np.allclose(soles[:, 2], 0.0, atol=1e-12)
    com = pin.centerOfMass(talos.model, data, q)
    assert talos.com_height_m == pytest.approx(com[2] - soles[:, 2].mean(), abs=1e-12)
    assert talos.mass_kg == pytest.approx(pin.computeTotalMass(talos.model))
    assert len(talos.configuration_names) == talos.model.nq
    assert talos.joint_names[0] == "leg_left_1_joint"


def test_every_ik_configuration_puts_the_com_at_the_pattern_and_the_soles_on_plan(
    talos, straight_walk
):
    reference, traj, body = straight_walk
    feet = foot_motion(reference.plan, reference.dt_s, reference.n)
    data = talos.model.createData()
    com_err, sole_err, rot_err = 0.0, 0.0, 0.0
    for k in range(reference.n):
        q = body.motion.q[k]
        com = pin.centerOfMass(talos.model, data, q)
        com_err = max(com_err, np.abs(com[:2] - traj.com[k, 0]).max())
        com_err = max(com_err, abs(com[2] - talos.com_height_m))
        pin.updateFramePlacements(talos.model, data)
        for i, fid in enumerate(talos.foot_ids):
            M = data.oMf[fid]
            if feet.stance[k, i]:  # flat on the ground at its footprint
                yaw = feet.pose[k, i, 3]
                target = pin.utils.rotate("z", yaw)
                sole_err = max(sole_err, np.abs(M.translation - [*feet.pose[k, i, :2], 0]).max())
                rot_err = max(rot_err, np.abs(pin.log3(target @ M.rotation.T)).max())
    assert com_err < 1e-6
    assert sole_err < 1e-6 and rot_err < 1e-6
    assert body.motion.residual_m.max() < 1e-6
    assert body.motion.joint_limit_rad < 1e-6


def test_the_multibody_zmp_of_a_static_posture_is_the_com_s_ground_projection(talos):
    q = talos.q_nominal.copy()
    q[talos.model.joints[talos.model.getJointId("arm_left_1_joint")].idx_q] = 1.2
    q[talos.model.joints[talos.model.getJointId("torso_1_joint")].idx_q] = 0.4
    held = np.tile(q, (50, 1))
    zmp, com = multibody_zmp(talos, held, 0.005, 9.81)
    assert np.allclose(zmp, com[:, :2], atol=1e-12, rtol=0)
    assert abs(com[0, 1]) > 1e-3  # the posture is not symmetric: a real test


def test_the_zmp_formula_agrees_with_the_base_wrench_of_inverse_dynamics(talos, straight_walk):
    """p = (n x f) / f_z from RNEA's free-flyer wrench, an independent derivation."""
    reference, _, body = straight_walk
    q, dt, g = body.motion.q, reference.dt_s, 9.8
    d = tangent_differences(talos, q)
    v, a = (d[:-1] + d[1:]) / (2 * dt), (d[1:] - d[:-1]) / dt**2
    model = talos.model.copy()
    model.gravity.linear[:] = [0.0, 0.0, -g]
    data = model.createData()
    zmp, _ = multibody_zmp(talos, q, dt, g)
    for k in range(600, reference.n - 2, 211):
        tau = pin.rnea(model, data, q[k + 1], v[k], a[k])
        wrench = pin.XYZQUATToSE3(q[k + 1, :7]).act(pin.Force(tau[:6]))  # world, at O
        expected = np.array([-wrench.angular[1], wrench.angular[0]]) / wrench.linear[2]
        assert np.allclose(zmp[k], expected, atol=1e-9)


def _sway_gap(robot, period_s, amplitude_m=0.03, dt=0.005):
    """Max gap [m] between multibody and cart-table ZMP of a lateral sway in place."""
    n = int(round(period_s / dt)) + 1
    t = np.arange(n) * dt
    feet = _standing(robot, n)
    mid = feet.pose[0, :, :2].mean(axis=0)
    com = np.column_stack(
        [
            np.full(n, mid[0]),
            mid[1] + amplitude_m * np.sin(2 * np.pi * t / period_s),
            np.full(n, robot.com_height_m),
        ]
    )
    motion = solve_motion(robot, com, feet)
    zmp, _ = multibody_zmp(robot, motion.q, dt, 9.81)
    cart = realized_zmp(CartTable(robot.com_height_m, 9.81, dt), com[:, :2])
    return np.abs(zmp - cart).max(), np.abs(cart - com[1:-1, :2]).max()


def test_on_a_slow_sway_the_multibody_and_cart_table_zmp_converge(talos):
    fast_gap, fast_swing = _sway_gap(talos, 2.0)
    slow_gap, slow_swing = _sway_gap(talos, 20.0)
    assert fast_gap > 0  # the whole body is not a point mass
    # both ZMPs' deviations from the CoM projection fall as (frequency)^2, the gap with them
    assert slow_swing < fast_swing * (2.0 / 20.0) ** 2 * 1.5
    assert slow_gap < fast_gap * (2.0 / 20.0) ** 2 * 1.5
    assert slow_gap < 1e-4


def test_the_joints_file_round_trips_through_pinocchio_to_the_same_zmp(talos, tmp_path):
    """zmpbench generate --robot: the configurations, read back into a model built afresh
    from the URDF, give the multibody ZMP of the output file."""
    out, joints = tmp_path / "x.csv", tmp_path / "q.csv"
    argv = ["generate", "kajita-preview", "--scenario", "straight", "--robot", "talos"]
    assert main([*argv, "--out", str(out), "--joints-out", str(joints)]) == 0
    frame, written = pd.read_csv(joints), pd.read_csv(out)
    assert list(frame.columns) == ["t", *talos.configuration_names]
    quat = frame[["base_qx", "base_qy", "base_qz", "base_qw"]].to_numpy()
    assert np.allclose(np.linalg.norm(quat, axis=1), 1.0)
    fresh = pin.buildModelFromUrdf(
        str(robot_model.data_root() / talos.spec.urdf), pin.JointModelFreeFlyer()
    )
    assert [str(n) for n in fresh.names[2:]] == list(frame.columns[8:])
    again = replace(talos, model=fresh, mass_kg=pin.computeTotalMass(fresh))
    dt = float(frame["t"].iloc[1] - frame["t"].iloc[0])
    zmp, _ = multibody_zmp(again, frame.to_numpy()[:, 1:], dt, 9.8)
    assert np.allclose(zmp, written[["mb_zmp_x", "mb_zmp_y"]].to_numpy()[1:-1], atol=1e-8)
    assert written[["mb_zmp_x", "mb_zmp_y"]].iloc[[0, -1]].isna().all().all()
    assert np.allclose(frame["t"], written["t"])


def test_generate_refuses_robot_options_it_cannot_honour(tmp_path, capsys):
    out = str(tmp_path / "x.csv")
    csv = tmp_path / "ref.csv"
    pd.DataFrame({"t": np.arange(5) * 0.005, "zmp_x": 0.0, "zmp_y": 0.0}).to_csv(csv)
    assert main(["generate", "exact", "--zmp-csv", str(csv), "--robot", "talos", "--out", out]) == 2
    assert "footstep plan" in capsys.readouterr().err
    args = ["generate", "exact", "--scenario", "straight", "--out", out]
    assert main([*args, "--joints-out", str(tmp_path / "q.csv")]) == 2
    assert "--joints-out goes with --robot" in capsys.readouterr().err
    assert main([*args, "--robot", "asimo"]) == 2
    assert "known robots" in capsys.readouterr().err


def test_a_job_with_a_robot_has_the_multibody_columns(talos, talos_model):
    row = evaluate(Job("t", "straight-v1:ramped", "kajita-preview", {}, talos_model, robot="talos"))
    assert row["status"] == "ok", row["error"]
    assert row["robot"] == "talos"
    assert row["zmp_multibody_max_m"] >= row["zmp_multibody_rms_m"] > 0
    assert row["ik_residual_max_m"] < 1e-6
    assert row["support_violation_multibody_max_m"] >= 0
    assert row["zmp_model_gap_max_m"] > 0 and row["wholebody_ms"] > 0
    plain = Job("t", "straight-v1:ramped", "kajita-preview", {}, talos_model)
    assert plain.key != Job(**{**plain.__dict__, "robot": "talos"}).key


def test_a_job_s_swing_clearance_reaches_the_swing_feet_and_its_row(monkeypatch, talos_model):
    from zmpbench.robots import evaluate as evaluation

    peaks = []

    def recorded(*args):
        motion = foot_motion(*args)
        peaks.append(float(motion.pose[:, :, 2].max()))
        return motion

    monkeypatch.setattr(evaluation, "foot_motion", recorded)
    rows = {}
    for clearance_m in (0.0, 0.1):
        job = Job("t", "straight-v1:ramped", "exact", {}, talos_model, robot="talos",
                  swing_clearance_m=clearance_m)  # fmt: skip
        rows[clearance_m] = row = evaluate(job)
        assert row["status"] == "ok", row["error"]
        assert row["swing_clearance_m"] == clearance_m
        assert abs(peaks[-1] - clearance_m) <= 1e-3 * clearance_m  # the swing foot's peak
    # the foot lifted or not: another whole-body motion, another multibody ZMP
    low, high = rows[0.0]["zmp_multibody_rms_m"], rows[0.1]["zmp_multibody_rms_m"]
    assert abs(high - low) > 1e-6 * high


def test_a_design_model_sets_the_generator_up_and_the_true_one_measures_it(talos_model):
    low = CartTable(com_height_m=0.9 * talos_model.com_height_m)
    job = Job("t", "straight-v1:ramped", "exact", {}, talos_model, design_model=low)
    row = evaluate(job)
    true = evaluate(Job("t", "straight-v1:ramped", "exact", {}, talos_model))
    assert row["design_com_height_m"] == pytest.approx(low.com_height_m)
    assert row["com_height_m"] == pytest.approx(talos_model.com_height_m)
    assert true["zmp_max_m"] < 1e-9 and row["zmp_max_m"] > 1e-3  # model ZMP, true model
    assert job.key != Job("t", "straight-v1:ramped", "exact", {}, talos_model).key


def test_without_pinocchio_a_robot_row_is_skipped_naming_the_extra(monkeypatch, talos_model):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "pinocchio" else real(name, *a),
    )
    assert '".[robots]"' in robot_unavailable_reason("talos")
    with pytest.raises(MissingDependency, match=re.escape('".[robots]"')):
        robot_model.pinocchio_module()
    row = evaluate(Job("t", "straight-v1:ramped", "exact", {}, talos_model, robot="talos"))
    assert row["status"] == "skipped" and '".[robots]"' in row["error"]


def test_a_reference_without_a_plan_or_an_unknown_robot_is_refused(talos_model):
    with pytest.raises(ScenarioError, match="footstep plan"):
        whole_body(np.zeros((10, 2)), None, talos_model, "talos")
    with pytest.raises(ScenarioError, match="known robots: talos"):
        get_robot("asimo")


def test_the_g1_loads_with_its_soles_flat_on_the_ground():
    if robot_unavailable_reason("g1"):
        pytest.skip(robot_unavailable_reason("g1"))
    g1 = get_robot("g1")
    data = g1.model.createData()
    pin.framesForwardKinematics(g1.model, data, g1.q_nominal)
    for fid in g1.foot_ids:
        assert abs(data.oMf[fid].translation[2]) < 1e-12
    assert 0.4 < g1.com_height_m < g1.q_nominal[2]


def _experiment(tmp_path, text):
    from zmpbench.experiments import load_experiment

    path = tmp_path / "x.toml"
    path.write_text(text + '\n[[runs]]\ngenerator = "exact"\n')
    return load_experiment(path)


def test_the_shipped_experiments_run_on_the_robot_at_its_height(talos):
    from zmpbench.experiments import find_experiments_dir, load_experiment

    folder = find_experiments_dir()
    multibody = load_experiment(folder / "multibody.toml")
    assert {j.robot for j in multibody.jobs} == {"talos"}
    assert {j.model.com_height_m for j in multibody.jobs} == {talos.com_height_m}
    assert {"kajita-preview", "kajita-2stage"} <= {j.generator for j in multibody.jobs}
    errors = load_experiment(folder / "model-error.toml")
    scales = {round((j.design_model or j.model).com_height_m / j.model.com_height_m, 6)
              for j in errors.jobs}  # fmt: skip
    assert scales == {0.9, 0.95, 1.0, 1.05, 1.1}
    assert len({j.key for j in errors.jobs}) == len(errors.jobs)
    # the closed-loop rows: the plant at, 10 % below and 10 % above the robot's height, every
    # generator in stabilizer mode and those with feedback in feedback mode, none of them
    # designed at another height
    closed = [j for j in errors.jobs if j.loop != "open"]
    assert all(j.design_model is None for j in closed)
    heights = {scenario_disturbances(j.scenario).height_m for j in closed}
    assert None in heights  # the true plant, for reference
    assert {round(h / talos.com_height_m, 5) for h in heights - {None}} == {0.9, 1.1}
    opened = {j.generator for j in errors.jobs if j.loop == "open"}
    assert {j.generator for j in closed if j.loop == "stabilizer"} == opened
    feedback = {j.generator for j in closed if j.loop == "feedback"}
    assert feedback == {g for g in opened if has_feedback(get_generator_class(g))}


def test_the_robot_and_design_model_keys_are_checked(tmp_path):
    from zmpbench.errors import ExperimentError

    with pytest.raises(ExperimentError, match="robot: unknown robot 'asimo'"):
        _experiment(tmp_path, 'robot = "asimo"')
    with pytest.raises(ExperimentError, match="model.com_height_m: is set by robot"):
        _experiment(tmp_path, 'robot = "talos"\n[model]\ncom_height_m = 0.8')
    with pytest.raises(ExperimentError, match="design_model.com_height_scale"):
        _experiment(tmp_path, "[design_model]\ncom_height_scale = [0.9, -1]")
    with pytest.raises(ExperimentError, match="design_model.height"):
        _experiment(tmp_path, "[design_model]\nheight = 0.9")
    one = _experiment(tmp_path, "[design_model]\ncom_height_scale = 0.9")
    assert all(j.design_model.com_height_m == pytest.approx(0.9 * 0.814) for j in one.jobs)


def test_without_pinocchio_a_robot_experiment_loads_and_says_why_it_is_skipped(
    tmp_path, monkeypatch
):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "pinocchio" else real(name, *a),
    )
    experiment = _experiment(tmp_path, 'robot = "talos"')
    assert experiment.jobs and all(j.robot == "talos" for j in experiment.jobs)
    assert any('".[robots]"' in why for _, why in experiment.skipped)


def test_a_pattern_beyond_the_robot_s_reach_is_refused_not_reported(talos):
    from zmpbench.errors import GeneratorFailure

    n = 300
    feet = _standing(talos, n)
    com = np.zeros((n, 3))
    com[:, :2] = feet.pose[0, :, :2].mean(axis=0)
    com[:, 0] += np.linspace(0.0, 0.5, n)  # the CoM leaves the feet by half a metre
    com[:, 2] = talos.com_height_m
    with pytest.raises(GeneratorFailure, match="cannot follow the pattern"):
        solve_motion(talos, com, feet)


def test_a_subtree_s_part_of_the_gap_is_the_sum_over_its_bodies(talos, straight_walk):
    """The legs' part of the ZMP's departure (pinocchio's backward-pass subtree sums) equals
    the sum, body by body, of each leg body's angular momentum rate about the CoM; the
    roots are the hip joints hanging from the base."""
    from zmpbench.robots.dynamics import leg_roots, multibody_zmp_parts, tangent_differences

    model = talos.model
    roots = leg_roots(talos)
    assert all(model.parents[j] == 1 for j in roots) and len(set(roots)) == 2
    q = straight_walk[2].motion.q[1000:1003]  # three ticks mid-walk: one interior sample
    dt, g = 0.005, 9.8
    zmp, com, parts = multibody_zmp_parts(talos, q, dt, g, roots)
    d = tangent_differences(talos, q)
    v, a = (d[0] + d[1]) / (2 * dt), (d[1] - d[0]) / dt**2
    data = model.createData()
    pin.forwardKinematics(model, data, q[1], v, a)
    fz = talos.mass_kg * g
    for r, root in enumerate(roots):
        total = np.zeros(3)
        for j in range(1, model.njoints):
            k = j
            while k > root:
                k = model.parents[k]
            if k != root:
                continue
            inertia = data.oMi[j].act(model.inertias[j])
            vw, aw = data.oMi[j].act(data.v[j]), data.oMi[j].act(data.a[j])
            rate = inertia * aw + vw.cross(inertia * vw)
            total += rate.angular - np.cross(com[0], rate.linear)
        expected = np.array([-total[1], total[0]]) / fz
        scale = np.abs(expected).max()
        assert np.abs(parts[0, r] - expected).max() <= 1e-2 * scale + 1e-9


def test_jobs_of_one_run_share_the_evaluation_of_one_pattern(
    straight_walk, talos_model, monkeypatch
):
    """Within a run's shared folder the same pattern on the same robot is solved once and
    read back equal; another pattern, or a generator's own use (share=False), solves."""
    from zmpbench.robots import evaluate as evaluate_module
    from zmpbench.shared import shared_folder

    reference, traj, direct = straight_walk
    solved = []
    real = evaluate_module.solve_motion
    monkeypatch.setattr(
        evaluate_module, "solve_motion", lambda *a, **k: solved.append(1) or real(*a, **k)
    )
    com = traj.com[:, 0, :]
    with shared_folder():
        first = whole_body(com, reference.plan, talos_model, "talos", share=True)
        again = whole_body(com.copy(), reference.plan, talos_model, "talos", share=True)
        assert len(solved) == 1
        shifted = com + np.array([1e-4, 0.0])
        other = whole_body(shifted, reference.plan, talos_model, "talos", share=True)
        whole_body(com, reference.plan, talos_model, "talos")
        assert len(solved) == 3
    assert again.seconds == first.seconds  # the stored evaluation, not a new one
    scale = np.abs(direct.zmp).max()
    for body in (first, again):
        assert np.abs(body.zmp - direct.zmp).max() <= 1e-12 * scale
        assert np.abs(body.motion.q - direct.motion.q).max() <= 1e-12
    assert np.abs(other.zmp - direct.zmp).max() > 0
