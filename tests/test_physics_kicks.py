"""Kicks in physics (zmpbench.robots.kicks) and the resumable replay they run on
(zmpbench.robots.replay.Replay): the change of momentum of a kick in contact, a resumed
replay against the uninterrupted one, the bisection's monotonicity on a short walk, and the
kick table's sentence."""

# ruff: noqa: E402 (the imports follow the skip without mujoco or pinocchio)

import copy
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

from zmpbench import CartTable, make, run
from zmpbench.robots import robot_unavailable_reason
from zmpbench.robots.kicks import PhysicsKicks
from zmpbench.robots.physics import build
from zmpbench.robots.replay import Replay

if robot_unavailable_reason("talos"):
    pytest.skip(robot_unavailable_reason("talos"), allow_module_level=True)

ROOT = Path(__file__).parent.parent
KICK_PLAN = ROOT / "experiments" / "plans" / "kick-straight.toml"


def _momentum(pm, data):
    """Linear momentum (3,) [N s] of the whole robot at the state of ``data`` (a copy is
    brought up to date: MjData's kinematics are those of the start of the last step)."""
    now = copy.copy(data)
    mujoco.mj_forward(pm.model, now)
    mujoco.mj_subtreeVel(pm.model, now)
    return pm.robot.mass_kg * now.subtree_linvel[0].copy()


def _contact_force_xy(pm, data):
    """Horizontal contact force (2,) [N] on both soles over the last step of ``data``."""
    after = copy.copy(data)
    mujoco.mj_rnePostConstraint(pm.model, after)
    return after.cfrc_ext[pm.sole_bodies, 3:5].sum(axis=0)


def test_a_kick_standing_changes_the_momentum_by_m_dv_and_the_contact_impulse(talos):
    """Standing, one simulation step per tick: over the kick's step the momentum changes
    by m dv + h (F_c + m g) against h (F_c' + m g) without the kick (F_c, F_c' the contact
    forces of that step in each run; the joint servos are internal), so the two runs'
    momenta after it differ by m dv + h (F_c - F_c'), and by m dv within
    h (|F_c,xy| + |F_c',xy|) (to 0.1 % of m dv: the contact forces are read back from
    MuJoCo's ``cfrc_ext``)."""
    pm = build(talos)
    h = pm.model.opt.timestep
    q = np.repeat(talos.q_nominal[None], 400, axis=0)
    replay = Replay(pm, q, h, "open")
    k = 200
    _, at_kick = replay.run(stop_at=k)
    dv = np.array([0.3, -0.2])
    _, free = replay.run(at_kick, stop_at=k + 1)
    _, kicked = replay.run(at_kick, kick=(k, dv), stop_at=k + 1)
    change = (_momentum(pm, kicked.data) - _momentum(pm, free.data))[:2]
    m = talos.mass_kg
    force, force_free = _contact_force_xy(pm, kicked.data), _contact_force_xy(pm, free.data)
    tolerance = 1e-3 * m * np.linalg.norm(dv)
    np.testing.assert_allclose(change, m * dv + h * (force - force_free), atol=tolerance)
    bound = h * (np.linalg.norm(force) + np.linalg.norm(force_free))
    assert 0.0 < bound < 0.1 * m * np.linalg.norm(dv)  # the bound says something
    assert np.linalg.norm(change - m * dv) <= bound + tolerance
    # before the kick's step, the two runs are one
    np.testing.assert_allclose(
        _momentum(pm, at_kick.data), _momentum(pm, replay.run(stop_at=k)[1].data), atol=1e-9
    )


def test_a_resumed_replay_is_the_uninterrupted_one(talos):
    """Stopping at a tick and resuming there gives the samples of a run that never stopped
    (the stabilizer's state and MjData carried over), and leaves the Resume unchanged."""
    pm = build(talos)
    n = 300
    q = np.repeat(talos.q_nominal[None], n, axis=0)
    com = np.zeros((n, 2)) + 0.0
    zmp = np.zeros((n, 2))
    data = mujoco.MjData(pm.model)
    data.qpos[:] = pm.qpos(talos.q_nominal)
    mujoco.mj_forward(pm.model, data)
    com[:] = data.subtree_com[0, :2] + [0.01, 0.0]  # the stabilizer has work to do
    zmp[:] = com
    replay = Replay(pm, q, 0.005, "admittance", com, zmp)
    whole, _ = replay.run()
    _, middle = replay.run(stop_at=120)
    before = middle.delta.copy(), middle.record["com"].copy()
    resumed, _ = replay.run(middle)
    resumed_again, _ = replay.run(middle)
    assert not whole.fell and not resumed.fell
    for a, b in ((whole, resumed), (resumed, resumed_again)):
        np.testing.assert_allclose(a.com, b.com, atol=1e-12)
        np.testing.assert_allclose(a.cop, b.cop, atol=1e-9)
        np.testing.assert_allclose(a.base, b.base, atol=1e-12)
    np.testing.assert_array_equal(middle.delta, before[0])
    np.testing.assert_array_equal(middle.record["com"], before[1])
    assert resumed.sim_steps == whole.sim_steps


def test_the_largest_kick_bisection_is_monotone_on_a_short_walk(talos):
    """On the kick experiment's short walk, forward at the middle of the 4th step's single
    support, bisected coarsely: the robot survives the kick found and falls one
    resolution above it."""
    from zmpbench.loop import bisect_largest
    from zmpbench.planfiles import load_footsteps
    from zmpbench.plans import build_reference
    from zmpbench.push import Push, kick_direction, kick_time

    model = CartTable(com_height_m=talos.com_height_m)
    plan = load_footsteps(KICK_PLAN)
    reference = build_reference(plan, model.dt_s, name="kick-straight")
    push = Push("forward", "single", 4)
    t_s, direction = kick_time(plan, push), kick_direction(plan, push)
    com = run(make("exact"), reference, model).com[:, 0, :]
    tick = int(np.ceil(t_s / model.dt_s - 1e-9))
    kicks = PhysicsKicks(com, reference, model, "talos", tick, direction)
    assert kicks.calm_ok
    resolution = 0.25
    kick_max, trials = bisect_largest(kicks.survives, 1.0, resolution)
    assert 0.0 < kick_max < 1.0 and trials >= 2
    assert kicks.survives(kick_max)
    assert not kicks.survives(kick_max + resolution)


def _kick_rows(physics, cart):
    from zmpbench.results import to_frame

    rows = []
    for i, (p, c) in enumerate(zip(physics, cart, strict=True)):
        rows.append(
            {"experiment": "physics", "scenario": "file:kick-straight-0:ramped",
             "generator": ("exact", "kajita-preview", "mpc")[i], "params": "{}",
             "status": "ok", "robot": "talos", "stabilizer": "kajita-iros2010-v1",
             "loop": "stabilizer", "push_direction": "forward", "push_phase": "single",
             "push_step": 4, "kick_t_s": 4.85, "kick_max_m_s": p,
             "kick_max_cart_table_m_s": c, "kick_trials": 6,
             "extras": '{"kick_bracket_m_s": [1.0, 0.05]}'}
        )  # fmt: skip
    return to_frame(rows)


@pytest.mark.parametrize(
    ("physics", "cart", "words"),
    [
        ((0.41, 0.44, 0.41), (0.34, 0.34, 0.34), "0.41-0.44 m/s in physics against 0.34 m/s"),
        ((0.41, 0.44, 0.41), (0.34, 0.34, 0.34), "more than on the cart-table for each of the 3"),
        ((0.20, 0.25, 0.20), (0.34, 0.34, 0.34), "less than on the cart-table for each of the 3"),
        ((0.40, 0.30, 0.34), (0.34, 0.34, 0.34), "more than on the cart-table for 1, less for 1"),
        ((0.41, 0.44, 0.41), (0.34, 0.34, 0.34), "bisected in [0, 1] m/s to 0.05 m/s"),
    ],
)
def test_the_kick_sentence_says_what_the_rows_hold(physics, cart, words, tmp_path):
    from zmpbench.report.blocks import Table, Text
    from zmpbench.report.context import SectionContext
    from zmpbench.report.sections.physics import build
    from zmpbench.report.spec import ReportSpec

    rows = _kick_rows(physics, cart)
    blocks = build(rows, SectionContext("physics", "t", "d", tmp_path), ReportSpec())
    text = " ".join(b.text for b in blocks if isinstance(b, Text))
    assert words in text
    table = next(b.frame for b in blocks if isinstance(b, Table) and "Kicks" in b.title)
    np.testing.assert_allclose(
        table["physics / cart-table"], np.array(physics) / np.array(cart), rtol=1e-12
    )


def test_a_run_s_push_table_is_its_own_and_is_checked_with_its_key(tmp_path):
    """A run's ``push`` replaces the file's for that run only; a bad key in it names the
    run."""
    from zmpbench.errors import ExperimentError
    from zmpbench.experiments import load_experiment

    head = 'title = "t"\nscenarios = ["straight"]\nrobot = "talos"\nphysics = ["admittance"]\n'
    runs = (
        '[[runs]]\ngenerator = "exact"\n'
        '[[runs]]\ngenerator = "exact"\n'
        'push = { directions = ["outward"], phases = ["single"], max_m_s = 1.0, '
        "resolution_m_s = 0.05 }\n"
    )
    path = tmp_path / "kicks.toml"
    path.write_text(head + runs)
    jobs = load_experiment(path).jobs
    assert [job.push for job in jobs][0] is None
    pushed = [job for job in jobs if job.push is not None]
    assert len(pushed) == 1 and pushed[0].push.direction == "outward"
    assert pushed[0].push.resolution_m_s == 0.05 and pushed[0].loop == "stabilizer"
    path.write_text(head + '[[runs]]\ngenerator = "exact"\npush = { speed = 1 }\n')
    with pytest.raises(ExperimentError, match=r"runs\[0\]\.push\.speed: unknown key"):
        load_experiment(path)


def test_generate_physics_gives_the_scenario_s_kick_to_the_simulated_robot(tmp_path, capsys):
    """``--disturb kick@T:VX,VY`` with ``--physics``: the simulated walk is the unkicked
    one up to the kick's tick, and one tick later its CoM has moved by about
    VX (T_tick - h) more (the kick over the first step of the tick); other disturbances
    are refused with one line."""
    import pandas as pd

    from zmpbench.cli import main

    base = ["generate", "exact", "--footsteps", str(KICK_PLAN), "--robot", "talos", "--physics"]
    free, kicked = tmp_path / "free.csv", tmp_path / "kicked.csv"
    assert main([*base, "--out", str(free)]) == 0
    assert main([*base, "--disturb", "kick@5:0.3,0", "--out", str(kicked)]) == 0
    assert "kicked at 5.000 s by (0.3, 0) m/s" in capsys.readouterr().out
    a, b = pd.read_csv(free), pd.read_csv(kicked)
    k = int(np.flatnonzero(a["t"].to_numpy() >= 5.0 - 1e-9)[0])
    np.testing.assert_allclose(b["com_x"][: k + 1], a["com_x"][: k + 1], atol=1e-9)
    h, dt = 1e-3, float(a["t"][1] - a["t"][0])
    expected = 0.3 * (dt - h)
    assert abs((b["com_x"][k + 1] - a["com_x"][k + 1]) - expected) < 0.2 * expected
    bad = main([*base, "--disturb", "noise:0.001,0", "--out", str(tmp_path / "bad.csv")])
    err = capsys.readouterr().err.strip()
    assert bad == 2 and "kicks only; remove noise" in err and "\n" not in err
