"""The closed-loop driver: stabilizer and feedback modes, disturbances, survival."""

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zmpbench import make
from zmpbench.bench import Job, evaluate
from zmpbench.cli import main
from zmpbench.disturbances import Disturbances, parse_disturbances
from zmpbench.geometry import distance_outside
from zmpbench.loop import (
    UNSUPPORTED,
    check_loop,
    kick_tick,
    largest_kick,
    loop_state_at,
    run_loop,
    stabilize,
    survived,
)
from zmpbench.plans import build_reference
from zmpbench.runner import model_for, run
from zmpbench.scenarios import get_scenario, scenario_disturbances, straight_steps


@pytest.fixture(scope="module")
def exact_pattern(ramped, model):
    return run(make("exact"), ramped, model)


def test_undisturbed_stabilizer_keeps_the_plant_on_the_pattern(ramped, model, exact_pattern):
    traj = stabilize(exact_pattern, ramped, model, Disturbances())
    assert traj.ok and traj.fall_index is None and survived(traj, ramped)
    gap = np.abs(traj.com[:, 0] - exact_pattern.com[:, 0]).max()
    assert gap <= 0.002  # the held ZMP against the jerk model's linear one: ~1.4 mm
    assert not traj.saturated.any()


@settings(max_examples=8, deadline=None)
@given(
    stride=st.floats(0.1, 0.4),
    width=st.floats(0.15, 0.3),
    stepped=st.booleans(),
    kick_t=st.floats(2.5, 4.5),
    kick=st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
)
def test_the_applied_zmp_is_inside_the_support_polygon(stride, width, stepped, kick_t, kick):
    plan = straight_steps(3, stride_m=stride, width_m=width)
    reference = build_reference(plan, 0.005, "stepped" if stepped else "ramped", "random")
    disturbances = parse_disturbances([f"kick@{kick_t}:{kick[0]},{kick[1]}"])
    traj = run_loop(make("kajita-preview"), reference, None, "stabilizer", disturbances)
    assert traj.ok
    m = traj.ticks
    for k in range(m):
        polygon = reference.polygons[reference.polygon_index[k]]
        assert distance_outside(traj.zmp_applied[k][None], polygon)[0] <= 1e-9


@pytest.mark.parametrize("kick", [(0.3, 0.0), (0.0, -0.2), (-0.25, 0.15)])
def test_a_kick_is_a_jump_of_its_velocity_at_its_tick(ramped, model, exact_pattern, kick):
    disturbances = parse_disturbances([f"kick@6.1:{kick[0]},{kick[1]}"])
    kicked = stabilize(exact_pattern, ramped, model, disturbances)
    calm = stabilize(exact_pattern, ramped, model, Disturbances())
    k = kick_tick(ramped, disturbances)
    assert ramped.t[k] >= 6.1 > ramped.t[k - 1]
    jump = kicked.com[:, 1] - calm.com[:, 1]
    scale = np.linalg.norm(kick)
    assert np.abs(jump[:k]).max() <= 1e-12 * scale  # nothing before the kick
    assert np.abs(jump[k] - kick).max() <= 1e-9 * scale


def test_noise_is_reproducible_per_row_and_differs_between_scenarios(ramped, model, exact_pattern):
    noisy = parse_disturbances(["noise:0.001,0.01"])
    a = stabilize(exact_pattern, ramped, model, noisy, seed=11)
    b = stabilize(exact_pattern, ramped, model, noisy, seed=11)
    c = stabilize(exact_pattern, ramped, model, noisy, seed=12)
    assert np.array_equal(a.com, b.com)  # the same seed: the same run, bit for bit
    assert np.abs(a.com[:, 0] - c.com[:, 0]).max() > 1e-6
    rows = [
        evaluate(Job("t", "straight:ramped+noise:0.001,0.01", "kajita-preview", loop="stabilizer"))
        for _ in range(2)
    ]
    assert rows[0]["zmp_realized_rms_m"] == pytest.approx(rows[1]["zmp_realized_rms_m"], rel=1e-12)


def test_no_delay_is_the_undelayed_loop(ramped, model, exact_pattern):
    zero = stabilize(exact_pattern, ramped, model, parse_disturbances(["delay:0"]))
    none = stabilize(exact_pattern, ramped, model, Disturbances())
    assert np.allclose(zero.com, none.com, rtol=0, atol=1e-12)
    late = stabilize(exact_pattern, ramped, model, parse_disturbances(["delay:3"]))
    assert survived(late, ramped) and np.abs(late.com[:, 0] - none.com[:, 0]).max() > 1e-4


def test_a_resumed_loop_is_the_whole_loop(ramped, model, exact_pattern):
    disturbances = parse_disturbances(["kick@6.1:0.4,0"])
    k = kick_tick(ramped, disturbances)
    start = loop_state_at(exact_pattern, ramped, model, k)
    resumed = stabilize(exact_pattern, ramped, model, disturbances, start=start, compare=False)
    whole = stabilize(exact_pattern, ramped, model, disturbances, compare=False)
    assert np.allclose(resumed.com, whole.com, rtol=0, atol=1e-12, equal_nan=True)


@pytest.mark.parametrize(
    ("items", "height_scale", "saturates"),
    [
        (["kick@6.1:0.3,0"], 1.0, True),
        ([], 1.0, False),
        (["kick@3.0:0,-0.1"], 1.1, True),
        ([], 0.9, False),
    ],
)
def test_the_plain_stabilizer_path_is_the_general_one(
    ramped, model, exact_pattern, items, height_scale, saturates
):
    """Stabilizer mode without noise or delay runs on a shorter path of its own (its
    unsaturated runs of ticks solved at once, the rest tick by tick); a guide that never
    stops the loop sends every tick after the kick's (without a kick: after the first)
    through the general path instead: the same rows, to rounding, saturated ticks
    included, on the design model's plant and on a taller or shorter one."""
    from zmpbench.looprecord import DcmLaw, Guide
    from zmpbench.plant import Lipm, close_loop

    law = DcmLaw(exact_pattern.com, model.omega, model.omega2, 1.0 + 3.0 / model.omega)
    plant = Lipm.of(model, model.com_height_m * height_scale)
    disturbances = parse_disturbances(items)
    plain, _ = close_loop(ramped, plant, exact_pattern.com[0], law, disturbances, 0)
    never = Guide(plain.rows[:, :4].tolist(), stray_m=1e9, recovered=0.0)
    guided, _ = close_loop(ramped, plant, exact_pattern.com[0], law, disturbances, 0, guide=never)
    assert plain.ticks == guided.ticks == ramped.n
    assert plain.rows[:, 8].any() == saturates
    scale = 1.0 + np.abs(plain.rows).max()
    assert np.abs(plain.rows - guided.rows).max() <= 1e-12 * scale


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4))
def test_the_schur_basis_triangularizes_a_real_2x2(entries):
    """Q is orthogonal, Q^T M Q upper triangular and Q T Q^T = M, or None for complex
    eigenvalues."""
    from zmpbench.linearloop import schur_2x2

    m = np.array(entries).reshape(2, 2)
    basis = schur_2x2(m)
    disc = 0.25 * np.trace(m) ** 2 - np.linalg.det(m)
    scale = 1.0 + np.abs(m).max()
    if basis is None:
        assert disc < 1e-12 * scale * scale
        return
    assert disc > -1e-12 * scale * scale
    Q, T = basis
    assert np.abs(Q.T @ Q - np.eye(2)).max() <= 1e-14
    assert abs(T[1, 0]) <= 1e-6 * scale  # the eigenvector's rounding: ~sqrt(eps) for a double root
    assert np.abs(Q @ T @ Q.T - m).max() <= 1e-13 * scale


@pytest.mark.parametrize("loop", ["stabilizer", "feedback"])
def test_the_loop_times_every_tick_it_integrates(ramped, loop):
    """One loop time per tick integrated, up to a fall, in both modes."""
    traj = run_loop(make("kajita-preview"), ramped, None, loop, "kick@6.1:1.5,0")
    assert traj.fall_index is not None and len(traj.loop_s) == traj.ticks == traj.fall_index
    assert np.all(traj.loop_s > 0) and len(traj.step_s) >= traj.ticks


@pytest.mark.parametrize("generator", ["exact", "kajita-preview", "hong-pzcsa"])
def test_the_survival_boundary_is_monotone(ramped, model, generator):
    pattern = run(make(generator), ramped, model)
    kick_max, trials = largest_kick(pattern, ramped, model, 6.1, (1.0, 0.0))
    assert 0 < kick_max < 2 and trials <= 10

    def survives(speed):
        kick = parse_disturbances([f"kick@6.1:{speed},0"])
        return survived(stabilize(pattern, ramped, model, kick, compare=False), ramped)

    assert survives(kick_max) and not survives(kick_max + 0.02)


def test_feedback_needs_a_generator_that_receives_the_state(ramped):
    traj = run_loop(make("exact"), ramped, loop="feedback")
    assert traj.status == UNSUPPORTED and "does not implement feedback" in traj.error
    row = evaluate(Job("t", "straight:ramped", "exact", loop="feedback"))
    assert row["status"] == UNSUPPORTED


def test_open_loop_rows_keep_their_keys():
    open_job = Job("t", "straight:ramped", "exact")
    assert "@loop" not in json.loads(json.loads(open_job.key)[3])
    keys = {replace(open_job, loop=m).key for m in ("open", "stabilizer", "feedback")}
    keys.add(replace(open_job, loop="stabilizer", k_xi=5.0).key)
    assert len(keys) == 4


def test_a_closed_loop_row_is_measured_on_the_plant():
    row = evaluate(Job("t", "straight:ramped+kick@6.1:0.3,0", "kajita-preview", loop="stabilizer"))
    assert row["status"] == "ok" and row["loop"] == "stabilizer" and row["survived"]
    assert 0 < row["zmp_saturated_frac"] < 1
    assert row["com_deviation_max_m"] > 0.01 and 0 < row["recovery_time_s"] < 6.5
    assert row["support_violation_max_m"] <= 1e-9  # the applied ZMP is inside the feet
    fallen = evaluate(Job("t", "straight:ramped+kick@6.1:2,0", "kajita-preview", loop="stabilizer"))
    assert fallen["status"] == "ok" and not fallen["survived"] and fallen["fall_time_s"] > 6.1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scenario", "straight+kick@x:1"], "kick time 'x' is not a number"),
        (["--scenario", "straight", "--disturb", "noise:-1,0"], "must be >= 0"),
        (["--scenario", "straight", "--disturb", "delay:-2"], "whole number >= 0"),
        (["--scenario", "straight", "--disturb", "height:0"], "must be > 0 m"),
        (["--scenario", "straight", "--disturb", "wind:1"], "unknown perturbation 'wind:1'"),
        (["--scenario", "straight", "--loop", "feedback"], "does not implement feedback"),
        (["--scenario", "straight", "--disturb", "kick@60:1,0"], "after the end of the walk"),
        (["--scenario", "straight", "--loop", "open", "--disturb", "delay:1"], "closed loop"),
    ],
)
def test_bad_closed_loops_exit_2_with_one_line(argv, message, tmp_path, capsys):
    assert main(["generate", "exact", *argv, "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o.csv").exists()


def test_a_closed_loop_on_a_zmp_csv_is_refused(tmp_path, capsys):
    csv = tmp_path / "z.csv"
    csv.write_text("t,zmp_x,zmp_y\n0,0,0\n0.005,0,0\n0.01,0,0\n0.015,0,0\n")
    argv = ["generate", "exact", "--zmp-csv", str(csv), "--loop", "stabilizer"]
    assert main([*argv, "--out", str(tmp_path / "o.csv")]) == 2
    assert "no support polygons" in capsys.readouterr().err


def test_generate_writes_the_plant_the_pattern_and_both_zmps(tmp_path):
    import pandas as pd

    out = tmp_path / "o.csv"
    argv = ["generate", "exact", "--scenario", "straight", "--disturb", "kick@6.1:2,0"]
    assert main([*argv, "--out", str(out)]) == 0
    frame = pd.read_csv(out)
    for column in ("plan_com_x", "zmp_cmd_y", "zmp_applied_x", "com_vx"):
        assert column in frame
    fell = frame["com_x"].isna()
    assert fell.any() and fell[fell.idxmax() :].all()  # NaN from the fall on


def test_a_bad_loop_in_an_experiment_file_stops_before_any_run(tmp_path):
    from zmpbench.errors import ExperimentError
    from zmpbench.experiments import load_experiment

    path = tmp_path / "e.toml"
    path.write_text('scenarios = ["straight+kick@60:1,0"]\n[[runs]]\ngenerator = "exact"\n')
    with pytest.raises(ExperimentError, match="after the end of the walk"):
        load_experiment(path)
    path.write_text('loop = "feedback"\nscenarios = ["straight"]\n[[runs]]\ngenerator = "exact"\n')
    with pytest.raises(ExperimentError, match="does not implement feedback"):
        load_experiment(path)
    path.write_text(
        'loop = ["stabilizer", "open"]\nscenarios = ["straight"]\n[[runs]]\ngenerator = "exact"\n'
    )
    modes = [j.loop for j in load_experiment(path).jobs]
    assert modes == ["stabilizer", "open"]


def test_check_loop_names_the_mode():
    reference = get_scenario("straight")
    with pytest.raises(Exception, match="unknown loop mode"):
        check_loop(reference, "closed", Disturbances())
    assert scenario_disturbances("straight").given == ()


def test_a_feedback_generator_acts_on_the_measured_state(ramped):
    from tests.doubles import DcmFeedback

    generator = DcmFeedback()
    kick = parse_disturbances(["kick@6.1:0.2,0"])
    traj = run_loop(generator, ramped, None, "feedback", kick, undisturbed=DcmFeedback())
    assert traj.ok and survived(traj, ramped) and traj.loop == "feedback"
    assert generator.calls == ramped.n == len(traj.step_s)  # one timed call per tick
    k = kick_tick(ramped, kick)
    # its plan starts from the measured state, kick included
    assert np.abs(traj.plan_com[k, 0] - traj.com[k, 0]).max() <= 1e-12
    assert traj.undisturbed_com is not None
    assert np.abs(traj.com[:, 0] - traj.undisturbed_com).max() > 0.01


@pytest.mark.parametrize(
    ("broken", "message"),
    [
        ("none", "must return the ZMP command, got None"),
        ("nan", "is not finite"),
        ("plan-shape", "CoM state has shape (2, 3)"),
        ("command-shape", "the ZMP command has shape (3,)"),
    ],
)
def test_a_feedback_run_without_a_finite_command_fails(ramped, broken, message):
    from tests.doubles import DcmFeedback

    traj = run_loop(DcmFeedback(broken=broken), ramped, None, "feedback")
    assert traj.status == "failed" and message in traj.error


@pytest.mark.parametrize("answer", ["list", "reused"])
def test_a_feedback_answer_is_read_as_it_was_at_its_tick(ramped, answer):
    """Lists are converted, and arrays the generator overwrites at the next tick are
    recorded as they were at theirs: the same run as with fresh arrays."""
    from tests.doubles import DcmFeedback

    kick = parse_disturbances(["kick@6.1:0.2,0"])
    fresh = run_loop(DcmFeedback(), ramped, None, "feedback", kick)
    other = run_loop(DcmFeedback(answer=answer), ramped, None, "feedback", kick)
    assert fresh.ok and other.ok and fresh.ticks == other.ticks == ramped.n
    scale = 1.0 + np.abs(fresh.plan_com).max()
    assert np.abs(other.plan_com - fresh.plan_com).max() <= 1e-12 * scale
    assert np.abs(other.com - fresh.com).max() <= 1e-12 * scale
    assert np.ptp(other.plan_com[:, 0, 0]) > 0.1  # the plan moves: not one tick's repeated


def test_a_generator_receiving_more_than_the_state_gets_the_same_loop(ramped):
    """The loop calls a generator that receives the state alone with ``state=`` only, and
    one that receives more through its inputs: a generator that ignores the support it
    also receives runs the same loop, open and closed, to rounding."""
    from tests.doubles import DcmFeedback

    class AlsoSupport(DcmFeedback):
        receives = frozenset({"state", "support"})

        def step(self, window, state=None, support=None):
            assert support is not None  # handed through the inputs
            return super().step(window, state=state)

    kick = parse_disturbances(["kick@6.1:0.2,0"])
    for loop, disturbances in (("open", None), ("feedback", kick)):
        alone = run_loop(DcmFeedback(), ramped, None, loop, disturbances)
        more = run_loop(AlsoSupport(), ramped, None, loop, disturbances)
        assert alone.ok and more.ok and len(alone.com) == len(more.com) == ramped.n
        scale = 1.0 + np.abs(alone.com).max()
        assert np.abs(more.com - alone.com).max() <= 1e-12 * scale


def test_check_generator_checks_feedback_where_declared():
    from tests.doubles import DcmFeedback
    from zmpbench.testing import check_feedback_on_own_states, generator_checks

    checks = dict(generator_checks(DcmFeedback(preview_samples=100)))
    for name in (
        "check_receives_is_declared",
        "check_feedback_on_own_states",
        "check_feedback_closes_the_loop",
    ):
        checks[name]()
    for broken in ("none", "drift"):
        subject = dict(generator_checks(DcmFeedback(preview_samples=100, broken=broken)))
        with pytest.raises(AssertionError):
            subject[check_feedback_on_own_states.__name__]()


def test_receives_folds_the_older_flags():
    from zmpbench import OfflineGenerator, OnlineGenerator
    from zmpbench.generators.base import receives_of

    class Old(OnlineGenerator):
        needs_support = True

        def __init__(self, constraints: bool = True) -> None:
            super().__init__()
            self.constraints = constraints
            self.needs_support = constraints  # an instance's own, as mpc did

        def preview(self, model):
            return 0

        def reset(self, x0, zmp0):
            pass

        def step(self, window, support=None):
            return np.zeros((3, 2)), None

    class OldOffline(OfflineGenerator):
        needs_plan = True

        def solve(self, zmp, x0, plan=None):
            return np.zeros((len(zmp), 3, 2)), None

    assert Old.receives == {"support"} and Old().needs_support
    assert receives_of(Old(constraints=False)) == frozenset() and Old.receives == {"support"}
    assert OldOffline.receives == {"plan"} and OldOffline().needs_plan
    with pytest.raises(TypeError, match="cannot"):

        class Offline(OfflineGenerator):
            receives = frozenset({"state"})

            def solve(self, zmp, x0):
                return None, None

    with pytest.raises(TypeError, match="shadow"):

        class Shadow(OnlineGenerator):
            def __init__(self, receives: int = 1) -> None:
                super().__init__()


@pytest.mark.parametrize("scale", [0.9, 1.1])
def test_a_plant_of_another_height_has_its_own_omega(ramped, model, exact_pattern, scale):
    """height:H: the plant integrates with w_p = sqrt(g / H) (13.1) while the stabilizer
    keeps the model's w; undisturbed is the same loop on the design model's plant."""
    height = scale * model.com_height_m
    plant_w = np.sqrt(model.gravity / height)
    disturbances = parse_disturbances([f"height:{height!r}"])
    traj = stabilize(exact_pattern, ramped, model, disturbances)
    assert traj.ok and traj.fall_index is None
    c, v, a = traj.com[:, 0], traj.com[:, 1], traj.com[:, 2]
    p = traj.zmp_applied
    scale_m = np.abs(c).max()
    assert np.abs(a - plant_w**2 * (c - p)).max() <= 1e-9 * plant_w**2 * scale_m
    wT = plant_w * model.dt_s
    c_next = p[:-1] + (c[:-1] - p[:-1]) * np.cosh(wT) + v[:-1] / plant_w * np.sinh(wT)
    v_next = (c[:-1] - p[:-1]) * plant_w * np.sinh(wT) + v[:-1] * np.cosh(wT)
    assert np.abs(c_next - c[1:]).max() <= 1e-12 * scale_m
    assert np.abs(v_next - v[1:]).max() <= 1e-12 * max(1.0, np.abs(v).max())
    calm = stabilize(exact_pattern, ramped, model, Disturbances())
    assert np.abs(traj.undisturbed_com - calm.com[:, 0]).max() <= 1e-12 * scale_m
    deviation = np.linalg.norm(traj.com[:, 0] - calm.com[:, 0], axis=1).max()
    assert deviation > 1e-4  # the wrong height moves the CoM, and the row measures it


def test_feedback_rows_share_the_undisturbed_loop_of_their_walk(ramped, monkeypatch):
    """Two disturbances of one walk in feedback mode: in a run's shared folder the
    undisturbed loop is run once, and each row's CoM deviation is against it, the same as
    that of run_loop's own comparison."""
    import zmpbench.bench as bench
    from zmpbench.shared import SHARED_DIR_ENV, shared_folder

    monkeypatch.delenv(SHARED_DIR_ENV, raising=False)
    scenarios = ["straight:ramped+delay:2", "straight:ramped+kick@5.35:0.2,0"]
    jobs = [Job("t", s, "kajita-preview", loop="feedback") for s in scenarios]
    calls = []
    original_run_loop = bench.run_loop

    def counted(generator, reference, model, loop, disturbances, *a, **k):
        calls.append(bool(disturbances))
        return original_run_loop(generator, reference, model, loop, disturbances, *a, **k)

    monkeypatch.setattr(bench, "run_loop", counted)
    with shared_folder():
        rows = [evaluate(j) for j in jobs]
    assert calls.count(False) == 1 and calls.count(True) == 2
    for scenario, row in zip(scenarios, rows, strict=True):
        reference = get_scenario(scenario)
        traj = run_loop(
            make("kajita-preview"), reference, None, "feedback",
            scenario_disturbances(scenario), undisturbed=make("kajita-preview"),
        )  # fmt: skip
        dev = np.linalg.norm(traj.com[:, 0] - traj.undisturbed_com, axis=1).max()
        assert row["com_deviation_max_m"] == pytest.approx(dev, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("loop", ["open", "stabilizer", "feedback"])
def test_the_drivers_own_time_is_what_the_run_spent_besides_set_up_and_calls(ramped, loop):
    """driver_s: positive, and with the set-up and the generator's calls no more than the
    whole run; in stabilizer mode the pattern's open-loop driver time and the loop's; its
    per-tick column is the mean over the ticks."""
    import time

    from zmpbench.metrics import timing_metrics

    t0 = time.perf_counter()
    traj = run_loop(make("kajita-preview"), ramped, loop=loop)
    wall = time.perf_counter() - t0
    assert traj.ok and traj.driver_s > 0
    assert traj.driver_s + traj.setup_s + traj.step_s.sum() <= wall
    if loop == "stabilizer":  # the pattern's driver, then the loop's whole time
        pattern = run(make("kajita-preview"), ramped)
        again = stabilize(pattern, ramped, model_for(ramped, None), Disturbances())
        assert again.driver_s == pytest.approx(pattern.driver_s + again.added_s, rel=1e-12)
        assert again.added_s > again.loop_s.sum() > 0
    us = timing_metrics(traj, ramped.n * 0.005)["driver_us_mean"]
    assert us == pytest.approx(traj.driver_s / ramped.n * 1e6, rel=1e-12)


def test_a_closed_loop_job_with_repeats_gives_the_median_of_its_runs_times():
    job = Job("t", "straight-v1:ramped", "kajita-preview", loop="feedback", repeats=3)
    row = evaluate(job)
    assert row["status"] == "ok" and row["repeats"] == 3
    assert "determinism" not in json.dumps(row.get("extras") or {})
    assert row["plant_us_median"] > 0 and row["driver_us_mean"] > 0
    assert row["step_us_iqr"] >= 0 and row["compute_ms_iqr"] >= 0
    # paired with an open-loop run right after each: the feedback loop's cost over it
    assert np.isfinite(row["added_us_mean"]) and row["added_us_mean"] < row["driver_us_mean"]
    single = evaluate(replace(job, repeats=1))  # a run not timed: no pairing
    assert single["status"] == "ok" and "added_us_mean" not in single
