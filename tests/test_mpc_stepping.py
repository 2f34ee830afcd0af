"""mpc-stepping (Herdt 2010): its timeline, its cost, and its footsteps undisturbed, after a
kick, in the reachability box, with the applied ZMP in the feet it chose; bad input."""

from __future__ import annotations

import numpy as np
import pytest

from zmpbench.cli import main
from zmpbench.generators.mpc_prediction import riccati_cost
from zmpbench.generators.mpc_stepping import MpcStepping
from zmpbench.generators.stepping_timeline import rotation, timeline, timeline_slots
from zmpbench.loop import run_loop, survived
from zmpbench.metrics import closed_loop_metrics
from zmpbench.model import CartTable
from zmpbench.plans import Foot, FootstepPlan, Step, build_reference
from zmpbench.plant import Lipm
from zmpbench.push import Push, kick_direction, kick_text, kick_time
from zmpbench.runner import OnlineTicks, run
from zmpbench.scenarios import get_scenario

#: a short straight walk: 5 steps of 0.3 m, standing just longer than the 1.6 s preview
PLAN = FootstepPlan(
    left=Foot(0.0, 0.1),
    right=Foot(0.0, -0.1),
    steps=tuple(Step(Foot(0.3 * (i + 1), 0.1 if i % 2 == 0 else -0.1)) for i in range(5)),
    standing_start_s=1.7,
    standing_end_s=1.5,
)


@pytest.fixture(scope="module")
def walk():
    return build_reference(PLAN, 0.005, "ramped", "short-walk")


def planned(reference) -> np.ndarray:
    return np.array([s.foot.xy for s in reference.plan.steps])


def test_timeline_rebuilds_the_ramped_reference_from_the_planned_feet():
    """weights @ planned positions of each sample's feet is the ramped reference ZMP, and
    the sample count is build_reference's, on walks with turns, pauses and timings."""
    for name in ("turn:ramped", "stop-and-go:ramped", "variable-timing:ramped"):
        ref = get_scenario(name, 0.005)
        line = timeline(ref.plan, 0.005)
        xy = np.array([f.xy for f in line.placements])
        feet = np.where(line.feet < 0, 0, line.feet)
        zmp = (line.weights[:, :, None] * xy[feet]).sum(axis=1)
        assert line.n == ref.n
        assert np.abs(zmp - ref.zmp).max() < 1e-12


def test_qp_is_the_mpc_cost_of_the_moved_reference(walk):
    """The QP's quadratic in (z, d) equals the MPC cost simulated step by step with the
    reference moved with the feet, plus the pull toward the plan (differences of two
    points, so the constant drops out)."""
    model = CartTable(dt_s=0.005)
    gen = MpcStepping()
    gen.setup(model)
    ticks = OnlineTicks(gen, "t", walk, gen.preview(model))
    gen.reset(walk.x0.copy(), walk.zmp[0].copy())
    k = 520  # single support of the first step, two footsteps ahead in the horizon
    for i in range(k):
        gen.step(ticks.window(i), **ticks.inputs(i))
    window = ticks.window(k)
    origin, local = window[0], gen.x.copy()
    local[0] -= origin
    local[1] += 0.2  # as after a push
    P, _, q, _, _, _, free = gen.qp(window, origin, local)
    assert len(free) >= 1
    M, F = gen.M, len(free)
    S = riccati_cost(model, gen.mpc_dt_s, gen.q_zmp, gen.r_jerk, 0.0)
    line = gen.timeline
    samples = np.minimum(k + gen.sample_index, line.n - 1)
    C = np.array([1.0, 0.0, -1.0 / model.omega2])

    def cost(y: np.ndarray) -> float:
        z, d = y[: 2 * M].reshape(2, M).T, y[2 * M :].reshape(2, F).T
        offsets = np.zeros((len(line.placements), 2))
        offsets[free] = d
        feet, weights = line.feet[samples], line.weights[samples]
        r = window[gen.sample_index] - origin
        r = r + ((feet >= 0)[:, :, None] * weights[:, :, None] * offsets[feet]).sum(axis=1)
        x, total = local.copy(), 0.0
        for j, tau in enumerate(gen.mats.intervals):
            A = np.array([[1, tau, tau * tau / 2], [0, 1, tau], [0, 0, 1]])
            B = np.array([tau**3 / 6, tau**2 / 2, tau])
            u = (z[j] - C @ A @ x) / (C @ B)
            x = A @ x + np.outer(B, u)
            weight = tau / gen.mpc_dt_s
            total += weight * (gen.q_zmp / 2 * np.sum((z[j] - r[j]) ** 2))
            total += weight * gen.r_jerk / 2 * np.sum(u**2)
        for axis in range(2):
            e = x[:, axis] - np.array([r[-1, axis], 0.0, 0.0])
            total += 0.5 * e @ S @ e
        return total + gen.q_step / 2 * np.sum(d**2)

    rng = np.random.default_rng(1)
    y0, y1 = rng.normal(size=(2, len(q))) * 0.02
    quadratic = (0.5 * y1 @ P @ y1 + q @ y1) - (0.5 * y0 @ P @ y0 + q @ y0)
    c0, c1 = cost(y0), cost(y1)
    # relative to the costs, whose terms (the jerks that hold a pushed state) are large:
    # the condensed prediction's round-off is ~1e-8 of them, a missing term O(1)
    assert abs(quadratic - (c1 - c0)) <= 1e-7 * max(1.0, abs(c0), abs(c1))


def test_undisturbed_it_keeps_the_planned_footsteps(walk):
    traj = run(MpcStepping(), walk)
    assert traj.ok, traj.error
    assert traj.extras["failed_ticks"] == 0
    shift = np.linalg.norm(np.array(traj.extras["footsteps"]) - planned(walk), axis=1)
    assert shift.max() < 1e-3


def kicked(walk, speed_m_s: float):
    push = Push("forward", "single", step=2)
    t_s = kick_time(walk.plan, push)
    kick = kick_text(t_s, kick_direction(walk.plan, push), speed_m_s)
    return run_loop(MpcStepping(), walk, loop="feedback", disturbances=kick), t_s


@pytest.fixture(scope="module")
def after_kick(walk):
    return kicked(walk, 0.5)


def test_after_a_forward_kick_the_next_footstep_moves_forward(walk, after_kick):
    """Kicked forward in the single support of step 2 (on step 1's foot while step 2
    swings), the walk survives, and step 2, the next to land, lands ahead of its plan
    (and not aside)."""
    traj, _ = after_kick
    assert traj.ok, traj.error
    assert survived(traj, walk)
    moved = np.array(traj.extras["footsteps"]) - planned(walk)
    assert moved[1, 0] > 0.02
    assert abs(moved[1, 1]) < 0.25 * moved[1, 0]
    assert np.abs(moved[0]).max() < 1e-3  # the foot that had landed stays put


def test_every_chosen_step_lies_in_the_reachability_box(after_kick):
    traj, _ = after_kick
    gen = MpcStepping()
    chosen = np.array(traj.extras["footsteps"])
    placements, previous, side = timeline_slots(PLAN)
    xy = np.vstack([[placements[0].xy, placements[1].xy], chosen])
    tol = 1e-7  # the optimality check's tolerance on the rows, with margin
    for i in range(len(PLAN.steps)):
        p = previous[2 + i]
        rel = rotation(placements[p].yaw).T @ (xy[2 + i] - xy[p])
        assert abs(rel[0]) <= gen.forward_m + tol
        assert gen.lateral_min_m - tol <= side[2 + i] * rel[1] <= gen.lateral_max_m + tol


def test_the_applied_zmp_lies_in_the_feet_it_chose(walk, after_kick):
    """The plant holds the ZMP in the chosen feet: zero violation against them, while the
    planned feet are left (the ZMP stood on the moved step)."""
    traj, _ = after_kick
    model = CartTable(dt_s=walk.dt_s)
    metrics = closed_loop_metrics(traj, walk, model, Lipm.of(model).omega)
    assert metrics["support_violation_chosen_max_m"] < 1e-9
    assert metrics["support_violation_max_m"] > 0.01
    assert metrics["footstep_shift_max_m"] > 0.02


def write_plan(path, forward_step_m: float = 0.3) -> str:
    lines = ['first_swing = "left"', "standing_start_s = 1.7", "standing_end_s = 1.0"]
    lines += ["left = { x = 0.0, y = 0.1 }", "right = { x = 0.0, y = -0.1 }"]
    for i in range(3):
        y = 0.1 if i % 2 == 0 else -0.1
        lines += ["[[steps]]", f"x = {forward_step_m * (i + 1)}", f"y = {y}"]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.mark.parametrize(
    "case, fragment",
    [
        ("csv", "footstep plan"),
        ("box", "forward_m"),
        ("horizon", "horizon="),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, case, fragment):
    plan = write_plan(tmp_path / "walk.toml")
    args = ["--footsteps", plan]
    if case == "csv":
        csv = tmp_path / "zmp.csv"
        csv.write_text("t,zmp_x,zmp_y\n" + "".join(f"{0.005 * k},0,0\n" for k in range(400)))
        args = ["--zmp-csv", str(csv)]
    elif case == "box":
        args += ["--param", "forward_m=0.2"]
    else:
        args += ["--param", "horizon=5"]
    code = main(["generate", "mpc-stepping", *args, "--out", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err
    assert code == 2
    assert fragment in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_generate_writes_the_chosen_footsteps_beside_out(tmp_path, capsys):
    import pandas as pd

    plan = write_plan(tmp_path / "walk.toml")
    out = tmp_path / "walk.csv"
    assert main(["generate", "mpc-stepping", "--footsteps", plan, "--out", str(out)]) == 0
    steps = pd.read_csv(tmp_path / "walk.footsteps.csv")
    assert list(steps["step"]) == [1, 2, 3]
    shift = np.hypot(steps["x"] - steps["x_plan"], steps["y"] - steps["y_plan"])
    assert shift.max() < 1e-3


def test_push_trials_of_a_stepping_generator_are_not_stopped_by_the_planned_feet(walk):
    """The viability bounds (docs/methods.md#push-recovery, 13.3) come from the planned
    feet: they stop a fixed-footstep generator's hopeless trials, but a generator that
    places its own footsteps may survive beyond them, so its trials carry none."""
    from zmpbench.push import FeedbackKicks
    from zmpbench.registry import make

    model = CartTable()
    push = Push("forward", "single", 3)
    t_s, direction = kick_time(walk.plan, push), kick_direction(walk.plan, push)
    params = {"mpc_dt_s": 0.1, "horizon": 16}
    fixed = FeedbackKicks(lambda: make("mpc", **params), walk, model, t_s, direction)
    stepping = FeedbackKicks(lambda: make("mpc-stepping"), walk, model, t_s, direction)
    assert fixed.guide.viable is not None
    assert stepping.guide.viable is None
