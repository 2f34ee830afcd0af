"""The physics stage: the MuJoCo model against pinocchio's, standing, the CoP from the
contacts, and a stabilized walk."""

# ruff: noqa: E402 (the imports follow the skip without mujoco or pinocchio)

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

from zmpbench import make, run
from zmpbench.bench import Job, evaluate
from zmpbench.cli import main
from zmpbench.errors import OutOfReach, ScenarioError
from zmpbench.robots import get_robot, robot_unavailable_reason
from zmpbench.robots.evaluate import whole_body
from zmpbench.robots.execution import execute, physics_metrics, signed_margin
from zmpbench.robots.physics import (
    GRAVITY,
    build,
    check_physics,
    contact_wrenches_loop,
    cop,
    foot_wrenches,
    max_stride_m,
)
from zmpbench.robots.replay import simulate
from zmpbench.scenarios import get_scenario

if robot_unavailable_reason("talos"):
    pytest.skip(robot_unavailable_reason("talos"), allow_module_level=True)


@pytest.fixture(scope="module")
def straight(talos_model):
    """exact on straight:ramped at Talos' height and its whole-body motion."""
    reference = get_scenario("straight:ramped")
    traj = run(make("exact"), reference, talos_model)
    body = whole_body(traj.com[:, 0, :], reference.plan, talos_model, "talos")
    return reference, traj, body


def _forward(pm, q):
    data = mujoco.MjData(pm.model)
    data.qpos[:] = pm.qpos(q)
    mujoco.mj_forward(pm.model, data)
    return data


def _sole_poses(pm, data):
    """Per foot, the centre of the sole box's bottom face (3,) and the box's rotation."""
    half = pm.robot.spec.physics.sole_thickness_m / 2
    out = []
    for g in pm.sole_geoms:
        R = data.geom_xmat[g].reshape(3, 3)
        out.append((data.geom_xpos[g] - half * R[:, 2], R))
    return out


@pytest.mark.parametrize("robot_name", ["talos", "g1"])
def test_the_mujoco_model_is_pinocchio_s_on_four_configurations(robot_name, straight):
    """Mass, CoM and both soles agree on the nominal posture and three configurations of a
    walk (double support, left swing, right swing), mapped by joint name."""
    robot = get_robot(robot_name)
    pm = build(robot)
    assert mujoco.mj_getTotalmass(pm.model) == pytest.approx(robot.mass_kg, rel=1e-12)
    configurations = [robot.q_nominal]
    if robot_name == "talos":
        q = straight[2].motion.q
        configurations += [q[600], q[640], q[800]]  # double support, then mid-swings
    else:  # G1: joints moved from the nominal posture, base moved and turned
        rng = np.random.default_rng(1)
        for _ in range(3):
            qq = robot.q_nominal.copy()
            qq[7:] += rng.uniform(-0.2, 0.2, robot.model.nq - 7)
            qq[:3] += rng.uniform(-0.5, 0.5, 3)
            quat = rng.normal(size=4)
            qq[3:7] = quat / np.linalg.norm(quat)
            configurations.append(qq)
    data_pin = robot.model.createData()
    for q in configurations:
        data = _forward(pm, q)
        com = pin.centerOfMass(robot.model, data_pin, q)
        pin.framesForwardKinematics(robot.model, data_pin, q)
        np.testing.assert_allclose(data.subtree_com[0], com, atol=1e-9)
        for (position, R), fid in zip(_sole_poses(pm, data), robot.foot_ids, strict=True):
            np.testing.assert_allclose(position, data_pin.oMf[fid].translation, atol=1e-9)
            np.testing.assert_allclose(R, data_pin.oMf[fid].rotation, atol=1e-9)
        np.testing.assert_allclose(pm.configuration(pm.qpos(q)), q)


def _stand(pm, seconds):
    robot = pm.robot
    data = _forward(pm, robot.q_nominal)
    data.ctrl[pm.actuator_joint] = robot.q_nominal[7:]
    start = data.qpos[:3].copy()
    for _ in range(int(round(seconds / pm.model.opt.timestep))):
        mujoco.mj_step(pm.model, data)
    return data, start


@pytest.fixture(scope="module")
def standing(talos):
    pm = build(talos)
    data, start = _stand(pm, 2.0)
    return pm, data, start


def test_standing_two_seconds_carries_the_weight_and_stays_put(standing, talos):
    pm, data, start = standing
    wrench = foot_wrenches(pm, data)
    weight = talos.mass_kg * GRAVITY
    assert abs(wrench[:, 0].sum() - weight) < 0.01 * weight
    assert np.linalg.norm(data.qpos[:3] - start) < 5e-3
    assert (wrench[:, 0] > 0.3 * weight).all()  # both feet carry


def test_the_vectorized_cop_is_the_contact_by_contact_sum(standing):
    pm, data, _ = standing
    assert data.ncon >= 8  # four corners of each sole box
    np.testing.assert_allclose(foot_wrenches(pm, data), contact_wrenches_loop(pm, data), atol=1e-6)


def _pinocchio_velocity(pm, data):
    """MuJoCo's qvel and qacc in pinocchio's tangent convention: the free joint's linear
    velocity is in world axes in MuJoCo, in the base frame in pinocchio."""
    R = data.xmat[pm.base_body].reshape(3, 3)
    v, a = np.empty(pm.model.nv), np.empty(pm.model.nv)
    w = data.qvel[3:6]
    v[:3], v[3:6] = R.T @ data.qvel[:3], w
    a[:3] = R.T @ data.qacc[:3] - np.cross(w, R.T @ data.qvel[:3])
    a[3:6] = data.qacc[3:6]
    v[6:], a[6:] = data.qvel[pm.dof_joint], data.qacc[pm.dof_joint]
    return v, a


def test_the_cop_from_contacts_is_the_zmp_of_the_base_wrench_standing_still(standing, talos):
    """Standing (nearly still): the CoP of the contact forces equals, within 1 mm, the ZMP
    of the wrench the base must receive, from the centroidal momentum rate of the state
    (pinocchio, p = c - (c_z dP + (dL_y, -dL_x)) / (m g + dP_z)), and lies under each
    sole."""
    pm, data, _ = standing
    mujoco.mj_forward(pm.model, data)  # contact forces and qacc of this very state
    q = pm.configuration(data.qpos)
    v, a = _pinocchio_velocity(pm, data)
    pdata = talos.model.createData()
    rate = pin.computeCentroidalMomentumTimeVariation(talos.model, pdata, q, v, a).vector
    c = pdata.com[0]
    dP, dL = rate[:3], rate[3:]
    fz = talos.mass_kg * GRAVITY + dP[2]
    zmp = c[:2] - (c[2] * dP[:2] + np.array([dL[1], -dL[0]])) / fz
    total, per_foot = cop(foot_wrenches(pm, data))
    np.testing.assert_allclose(total, zmp, atol=1e-3)
    np.testing.assert_allclose(total, c[:2], atol=5e-3)  # nearly static: under the CoM
    for foot, (position, _) in enumerate(_sole_poses(pm, data)):  # each CoP under its sole
        assert signed_margin(per_foot[foot][None], _box(position, talos))[0] > 0


def _box(position, robot):
    hl, hw = robot.spec.sole_length_m / 2, robot.spec.sole_width_m / 2
    return position[:2] + np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])


def test_signed_margin_inside_and_outside_a_square():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    points = np.array([[0.5, 0.5], [0.9, 0.5], [1.5, 0.5], [2.0, 2.0]])
    np.testing.assert_allclose(
        signed_margin(points, square), [0.5, 0.1, -0.5, -np.sqrt(2.0)], atol=1e-12
    )


def test_bad_physics_input_is_refused_before_any_work():
    plan = get_scenario("straight").plan
    with pytest.raises(ScenarioError, match="unknown stabilizer"):
        check_physics("talos", plan, "lqr")
    with pytest.raises(ScenarioError, match="footstep plan"):
        check_physics("talos", None, "open")
    assert max_stride_m(plan) == pytest.approx(0.6)
    with pytest.raises(OutOfReach, match="reach"):
        check_physics("g1", plan, "admittance")


def test_a_stabilized_exact_walk_on_straight_ramped_completes(straight, talos_model):
    reference, traj, _ = straight
    com = traj.com[:, 0, :]
    executed = execute(com, reference, talos_model, "talos", "admittance")
    metrics, extras = physics_metrics(executed, reference, com)
    assert not metrics["fell"]
    assert metrics["steps_completed"] == extras["steps_planned"] == len(reference.plan.steps)
    end = executed.sim.com[-1, :2]
    assert np.linalg.norm(end - com[-1]) < 0.05  # where the plan ends
    assert metrics["tilt_max_deg"] < 10.0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--physics"], "add --robot"),
        (["--robot", "talos", "--stabilizer", "open"], "--stabilizer goes with --physics"),
        (["--robot", "talos", "--physics", "--stabilizer", "lqr"], "unknown stabilizer 'lqr'"),
        (["--robot", "g1", "--physics"], "out of g1's reach"),
    ],
)
def test_generate_physics_refuses_bad_input_with_one_line(argv, message, tmp_path, capsys):
    out = tmp_path / "sim.csv"
    code = main(["generate", "exact", "--scenario", "straight", "--out", str(out), *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert message in err and "\n" not in err
    assert not out.exists()


def test_generate_physics_without_mujoco_names_the_extra(monkeypatch, tmp_path, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "mujoco" else real(name, *a)
    )
    code = main(
        ["generate", "exact", "--scenario", "straight", "--robot", "talos", "--physics",
         "--out", str(tmp_path / "sim.csv")]
    )  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and 'pip install ".[physics]"' in err and "\n" not in err


def test_a_physics_job_out_of_reach_is_unsupported_and_keyed_by_its_mode(talos_model):
    g1 = get_robot("g1")
    job = Job(
        "physics",
        "straight:ramped",
        "exact",
        {},
        replace(talos_model, com_height_m=g1.com_height_m),
        robot="g1",
        physics="admittance",
    )
    row = evaluate(job)
    assert row["status"] == "unsupported" and "reach" in row["error"]  # never retried
    assert replace(job, physics="open").key != job.key != replace(job, physics=None).key


def test_the_physics_experiment_expands_into_both_robots_and_modes():
    from pathlib import Path

    from zmpbench.experiments import load_experiment

    path = Path(__file__).parent.parent / "experiments" / "physics.toml"
    full = load_experiment(path)
    assert {job.physics for job in full.jobs} == {"open", "admittance"}
    g1 = [job for job in full.jobs if job.robot == "g1"]
    assert g1 and all(job.model.com_height_m == get_robot("g1").com_height_m for job in g1)
    kicks = [job for job in full.jobs if job.push is not None]
    assert kicks and all(job.physics == "admittance" and job.loop == "stabilizer" for job in kicks)
    assert {job.push.direction for job in kicks} == {"forward", "outward"}
    quick = load_experiment(path, quick=True)
    assert {job.generator for job in quick.jobs} == {"exact"}
    assert len(quick.jobs) <= 5 and sum(job.push is not None for job in quick.jobs) == 1


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ('physics = ["open"]\n', "needs robot"),
        ('robot = "talos"\nphysics = ["lqr"]\n', "unknown mode 'lqr'"),
        ('robot = "talos"\nphysics = []\n', "must list modes"),
        ('robot = "talos"\n[quick]\ngenerators = ["nope"]\n', "unknown generator 'nope'"),
    ],
)
def test_malformed_physics_keys_fail_with_the_key(tmp_path, text, problem):
    from zmpbench.errors import ExperimentError
    from zmpbench.experiments import load_experiment

    path = tmp_path / "bad.toml"
    head, _, quick = text.partition("[quick]")
    body = 'title = "t"\nscenarios = ["straight"]\n' + head + '[[runs]]\ngenerator = "exact"\n'
    path.write_text(body + (f"[quick]{quick}" if quick else ""))
    with pytest.raises(ExperimentError, match=problem):
        load_experiment(path)


def _physics_rows(spread_mm):
    """Rows of three generators that walked two scenarios under the stabilizer, their CoP
    errors 50 mm apart by ``spread_mm``, and one open-loop fall."""
    rows = []
    for scenario in ("straight-v1:ramped", "turn-v1:ramped"):
        for i, generator in enumerate(("exact", "kajita-preview", "mpc")):
            rows.append(
                {"experiment": "physics", "scenario": scenario, "generator": generator,
                 "params": "{}", "status": "ok", "robot": "talos",
                 "stabilizer": "kajita-iros2010-v1", "fell": False, "steps_completed": 10,
                 "cop_ref_rms_m": 0.05 + i * spread_mm * 1e-3 / 2, "physics_s_per_s": 0.1,
                 "physics_cpu_s_per_s": 0.1}
            )  # fmt: skip
    rows.append({**rows[0], "stabilizer": "open", "fell": True, "fall_time_s": 6.0})
    from zmpbench.results import to_frame

    return to_frame(rows)


@pytest.mark.parametrize(
    ("spread_mm", "verdict"), [(1.0, "not distinguishable"), (20.0, "told apart")]
)
def test_the_section_says_whether_the_generators_are_distinguishable(spread_mm, verdict, tmp_path):
    from zmpbench.report.blocks import Table, Text
    from zmpbench.report.context import SectionContext
    from zmpbench.report.sections.physics import build
    from zmpbench.report.spec import ReportSpec

    blocks = build(
        _physics_rows(spread_mm), SectionContext("physics", "t", "d", tmp_path), ReportSpec()
    )
    text = " ".join(b.text for b in blocks if isinstance(b, Text))
    assert verdict in text
    walks = next(b.frame for b in blocks if isinstance(b, Table) and "complete" in b.title)
    assert set(walks["walked"]) == {"2 of 2", "0 of 1"}


def test_a_kick_changes_the_momentum_as_the_cart_table_s_kick_does(talos):
    """In the air no contact acts: a kick of dv moves the CoM, against the same flight
    without it, by dv (t - t_kick); a sample of tick k is the state one simulation step
    h before it, so by dv (t - t_kick - h)."""
    pm = build(talos)
    q = np.repeat(talos.q_nominal[None], 20, axis=0)
    q[:, 2] += 20.0  # in the air through the standing second (the fall ends the run)
    dv = np.array([0.3, -0.2])
    free = simulate(pm, q, 0.005, "open")
    kicked = simulate(pm, q, 0.005, "open", kick=(1, dv))
    n = min(free.fall_tick, kicked.fall_tick)  # the base has dropped 0.25 m by then
    assert n >= 4
    shift = kicked.com[:n, :2] - free.com[:n, :2]
    np.testing.assert_allclose(shift[:2], 0.0, atol=1e-12)
    elapsed = (np.arange(2, n) - 1) * 0.005  # since the kick's step
    step = pm.model.opt.timestep
    expected = dv * (elapsed[:, None] - step)
    np.testing.assert_allclose(shift[2:], expected, rtol=1e-3)


def test_a_kick_search_refuses_a_kick_outside_the_walk_before_any_work(talos_model):
    from zmpbench.robots.kicks import largest_kick_m_s

    reference = get_scenario("straight:ramped")
    com = np.zeros((reference.n, 2))
    with pytest.raises(ScenarioError, match="outside the walk"):
        largest_kick_m_s(com, reference, talos_model, "talos", 99.0, (1.0, 0.0))
    with pytest.raises(ScenarioError, match="non-zero"):
        largest_kick_m_s(com, reference, talos_model, "talos", 5.0, (0.0, 0.0))


def test_the_section_compares_the_cart_table_generators_apart_from_the_compensated(tmp_path):
    from zmpbench.report.blocks import Text
    from zmpbench.report.context import SectionContext
    from zmpbench.report.sections.physics import build
    from zmpbench.report.spec import ReportSpec
    from zmpbench.results import to_frame

    rows = _physics_rows(1.0)
    second = rows[rows["stabilizer"] != "open"].drop_duplicates("scenario").copy()
    second["generator"], second["cop_ref_rms_m"] = "kajita-2stage", 0.03  # far better
    rows = to_frame(pd.concat([rows, second]).to_dict("records"))
    spec = ReportSpec(compensated="kajita-2stage")
    blocks = build(rows, SectionContext("physics", "t", "d", tmp_path), spec)
    text = " ".join(b.text for b in blocks if isinstance(b, Text))
    assert "told apart" in text  # all of them
    assert "generators on the cart-table (all but `kajita-2stage`) are not distinguishable" in text
