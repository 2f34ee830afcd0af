"""Report sections computed from small results tables: the answers follow the numbers.

Each test builds the rows it needs (every results column present, :func:`rows_of`), runs
a section's computation and asserts what it says; where a section picks a winner, the
test changes the numbers and asserts that the answer changes with them.
"""

import json
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from zmpbench.report.blocks import anchor, inline_html
from zmpbench.report.context import SectionContext
from zmpbench.report.decomposition import decompose, same_design
from zmpbench.report.sections import effort, mechanisms, sigma_sweep, timing
from zmpbench.report.sections.compensation import along, per_step_maxima
from zmpbench.report.spec import ReportSpec
from zmpbench.results import to_frame


def rows_of(*runs: dict, **common) -> pd.DataFrame:
    """A results table of ``runs`` (each a dict of columns), with ``common`` columns."""
    defaults = {
        "status": "ok",
        "params": "{}",
        "extras": "{}",
        "dt_s": 0.005,
        "com_height_m": 0.814,
        "n_samples": 2000,
        "preview_samples": 320,
        "preview_s": 1.6,
    }
    return to_frame([{**defaults, **common, **run} for run in runs])


def experiment(name: str, builder: str, **spec) -> SimpleNamespace:
    return SimpleNamespace(
        name=name, title=f"Title of {name}", order=1, report=ReportSpec(builder=builder, **spec)
    )


# -- links ---------------------------------------------------------------------------------
def test_links_to_sections_render_in_html():
    title = "Compute: per-tick and set-up time"
    assert anchor(title) == "compute-per-tick-and-set-up-time"
    html = inline_html(f"**Q** `g`. [{title}](#{anchor(title)})")
    assert f"<a href='#{anchor(title)}'>{title}</a>" in html and "<strong>Q</strong>" in html
    assert "<script>" not in inline_html("[<script>](#x)")


# -- mechanisms ----------------------------------------------------------------------------
def test_the_floor_table_names_who_sits_at_the_floor():
    floor = np.hypot(0.3, 0.2) / 6  # straight:stepped: jumps of (0.3, 0.2) m
    runs = rows_of(
        {"generator": "at", "scenario": "straight-v1:stepped", "zmp_realized_max_m": floor * 1.01},
        {"generator": "above", "scenario": "straight-v1:stepped", "zmp_realized_max_m": floor * 3},
        {"generator": "below", "scenario": "straight-v1:stepped", "zmp_realized_max_m": floor / 2},
        {"generator": "at", "scenario": "replan-longer@0.5", "zmp_realized_max_m": 9.0},
        experiment="mech",
    )
    table = mechanisms.floor_table(runs)
    assert list(table.index) == ["straight-v1:stepped"]  # the scenario every generator ran
    line = table.loc["straight-v1:stepped"]
    assert line["floor_m"] == pytest.approx(floor, rel=1e-3)
    assert line["at"] == ["at"] and line["below"] == ["below"]
    assert line["ratio"]["above"] == pytest.approx(3.0, rel=1e-3)


@pytest.fixture(scope="module")
def pzcsa_pair():
    """The saved-trajectory dicts of hong-pzcsa and pzcsa-lpf on straight:stepped."""
    from zmpbench import run
    from zmpbench.registry import make
    from zmpbench.scenarios import get_scenario

    reference = get_scenario("straight:stepped")

    def saved(gid: str) -> dict:
        traj = run(make(gid), reference)
        return {
            "t": traj.t,
            "zmp_ref": reference.zmp,
            "com": traj.com,
            "zmp_claimed": traj.zmp_claimed,
            "meta": {"params": traj.params},
        }

    return saved("hong-pzcsa"), saved("pzcsa-lpf"), reference


def test_the_decomposition_adds_up_to_the_realized_error_the_metrics_measure(pzcsa_pair, model):
    from zmpbench.metrics import realized_zmp

    subject, compensated, reference = pzcsa_pair
    assert same_design(subject, compensated)
    d = decompose(subject, compensated, model)
    measured = reference.zmp[1:-1] - realized_zmp(model, compensated["com"][:, 0])
    assert np.abs(d.realized - measured).max() < 1e-12  # the metric's own code path
    assert np.abs(d.residual).max() < 1e-9
    k = d.worst()
    norm, floor, comp = along(d, k)
    assert floor + comp == pytest.approx(norm, rel=1e-9)
    # at the worst sample the reference jumps: PZCSA's own gap is at the jerk-model floor
    from zmpbench.report.tables import jerk_floor

    assert floor == pytest.approx(jerk_floor(reference.zmp)[k], rel=0.02)
    steps = per_step_maxima(np.linalg.norm(d.realized, axis=1), reference.zmp)
    assert steps.max() == pytest.approx(norm) and len(steps) == len(reference.plan.steps) + 1
    with pytest.raises(ValueError, match="same reference"):
        decompose(subject, {**compensated, "zmp_ref": reference.zmp + 1.0}, model)


# -- effort, sigma sweep, timing -----------------------------------------------------------
def test_matched_effort_interpolates_each_sweep_in_log_log():
    jerk = np.array([1.0, 2.0, 4.0])
    runs = [
        {"generator": "a", "params": json.dumps({"r": r}), "jerk_rms_m_s3": j,
         "zmp_realized_max_m": 0.1 / j, "com_max_m": 0.01}
        for r, j in zip((1e-3, 1e-4, 1e-5), jerk, strict=True)
    ] + [
        {"generator": "b", "params": json.dumps({"w": w}), "jerk_rms_m_s3": j * 2,
         "zmp_realized_max_m": 0.05 / j, "com_max_m": 0.02}
        for w, j in zip((1, 2, 3), jerk, strict=True)
    ] + [{"generator": "c", "jerk_rms_m_s3": 3.0, "zmp_realized_max_m": 0.001}]  # fmt: skip
    rows = effort.with_sweeps(rows_of(*runs, scenario="s"))
    assert rows["weight"].tolist()[:2] == ["r=0.001", "r=0.0001"] and rows["weight"].iloc[-1] == ""
    level = effort.matched_effort(rows)
    assert level == pytest.approx(np.sqrt(2.0 * 4.0))  # the shared range is [2, 4]
    a = effort.at_effort(rows[rows["generator"] == "a"], level, "zmp_realized_max_m")
    assert a == pytest.approx(0.1 / level)  # a power law is a line in log-log
    b = effort.at_effort(rows[rows["generator"] == "b"], level, "zmp_realized_max_m")
    assert b == pytest.approx(0.1 / level)
    assert np.isnan(effort.at_effort(rows[rows["generator"] == "a"], 10.0, "com_max_m"))
    text = effort.matched_text(rows, "s", ReportSpec(builder="effort"))[0].text
    assert "jerk RMS of 2.83 m/s^3" in text


def test_the_best_sigma_is_the_one_with_the_smallest_realized_error():
    zero = json.dumps({"zero_by_construction": ["zmp", "zmp_claimed"]})
    runs = [
        {"params": json.dumps({"sigma": s, "m": m}), "zmp_realized_max_m": e,
         "com_max_m": c, "zmp_claimed_max_m": 0.0, "extras": zero}
        for m, s, e, c in ((80, 0.1, 0.3, 0.01), (80, 0.2, 0.2, 0.02), (160, 0.1, 0.05, 0.001),
                           (160, 0.2, 0.09, 0.002))
    ]  # fmt: skip
    rows = rows_of(*runs, generator="g", scenario="s")
    from zmpbench.report.tables import params_of

    sweep = params_of(rows).assign(variant=lambda f: [f"m={m}" for m in f["param_m"]])
    best = sigma_sweep.best_values(sweep, "param_sigma").set_index("variant")
    assert best.loc["m=80", "best value"] == 0.2 and best.loc["m=160", "best value"] == 0.1
    assert best.loc["m=160", "realized ZMP max [mm]"] == pytest.approx(50.0)
    assert best.loc["m=80", "claimed ZMP max [mm]"] == "0 (by construction)"


def test_the_timing_section_says_mean_of_two_and_flags_the_noise(tmp_path):
    runs = [
        {"generator": g, "scenario": s, "params": json.dumps({"n": n}), "compute_ms_per_s": c,
         "compute_ms_iqr": iqr, "compute_ms": c * 10, "step_us_median": 2.0, "step_us_iqr": 0.1,
         "step_us_p99": 3.0, "step_us_max": 9.0, "setup_ms": 1.0, "com_max_m": e, "repeats": 5}
        for s in ("s1", "s2")
        for g, n, c, iqr, e in (("a", 1, 1.0, 2.0, 0.002), ("a", 2, 1.1, 2.0, 0.001),
                                ("b", 1, 3.0, 0.01, 0.0005))
    ]  # fmt: skip
    rows = rows_of(*runs, experiment="tm", n_samples=2000, dt_s=0.005)
    ctx = SectionContext("tm", "t", "d", tmp_path)
    blocks = timing.build(rows, ctx, ReportSpec(builder="timing", baseline="x"))
    titles = [getattr(b, "title", getattr(b, "text", "")) for b in blocks]
    assert any("(mean of 2 scenarios;" in t for t in titles)
    assert not any("median over scenarios" in t for t in titles)
    front = next(b.frame for b in blocks if "Pareto front" in getattr(b, "title", ""))
    noisy = front.set_index("configuration")["within the noise of"]
    # compute 1.0 vs 1.1 ms/s (x 10 / 10 s of walk) with an IQR of 0.2 ms/s: unresolved
    assert noisy["a (n=1)"] == "a (n=2)" and noisy["a (n=2)"] == ""
    assert (tmp_path / "tm" / "pareto.png").exists()


def test_the_timing_section_sets_the_closed_loop_cost_beside_the_open_loop(tmp_path):
    """Closed-loop rows stay out of the open-loop tables and get the loop's own cost per
    tick beside the same generator's open-loop per tick, and what each adds over the
    open-loop run (its rows' ``added_us_mean``, medians over the scenarios)."""
    common = {"params": "{}", "compute_ms": 5.0, "setup_ms": 1.0, "com_max_m": 0.001}
    runs = [
        {"generator": "a", "scenario": "s1", "step_us_median": 2.0, "loop": "open", **common},
        {"generator": "a", "scenario": "s1", "step_us_median": 2.0, "loop": "stabilizer",
         "plant_us_median": 1.5, "added_us_mean": 1.7, **common},
        {"generator": "a", "scenario": "s2", "step_us_median": 2.0, "loop": "stabilizer",
         "plant_us_median": 1.5, "added_us_mean": 1.9, **common},
        {"generator": "a", "scenario": "s1", "step_us_median": 2.5, "loop": "feedback",
         "plant_us_median": 3.0, "added_us_mean": 2.4, **common},
        {"generator": "b", "scenario": "s1", "loop": "stabilizer", "plant_us_median": 0.9,
         **common},
    ]  # fmt: skip
    rows = rows_of(*runs, experiment="tm")
    ctx = SectionContext("tm", "t", "d", tmp_path)
    blocks = timing.build(rows, ctx, ReportSpec(builder="timing", baseline="x"))
    cost = next(b.frame for b in blocks if "Closed loop" in getattr(b, "title", ""))
    cost = cost.set_index(["generator", "loop"])
    assert cost.loc[("a", "stabilizer"), "loop per tick [us]"] == pytest.approx(1.5)
    assert cost.loc[("a", "feedback"), "generator per tick [us]"] == pytest.approx(2.5)
    assert (cost.loc["a", "open loop per tick [us]"] == 2.0).all()
    assert cost.loc[("a", "stabilizer"), "added per tick [us]"] == pytest.approx(1.8)
    assert cost.loc[("a", "feedback"), "added per tick [us]"] == pytest.approx(2.4)
    assert np.isnan(cost.loc[("b", "stabilizer"), "added per tick [us]"])
    compute = next(b.frame for b in blocks if "Compute per generator" in getattr(b, "title", ""))
    assert len(compute) == 1  # the open-loop row alone
    text = " ".join(getattr(b, "text", "") for b in blocks)
    assert "own time is 0.9 to 3 us per tick" in text
    assert "adds 2.4 us (a, feedback), 1.8 us (a, stabilizer):" in text


def test_the_timing_section_lists_every_experiments_wall_time_when_rows_record_it(tmp_path):
    """The per-experiment table reads every reported row (not only the section's) and adds
    up; rows that do not record their wall time add no table (an older results file
    reports as it did)."""
    runs = [
        {"generator": "a", "scenario": "s1", "params": "{}", "compute_ms": 5.0,
         "step_us_median": 2.0, "setup_ms": 1.0, "com_max_m": 0.001, "repeats": 1}
    ]  # fmt: skip
    rows = rows_of(*runs, experiment="tm", n_samples=2000, dt_s=0.005, wall_ms=400.0, slots=1)
    other = rows_of(*runs, experiment="sweep", n_samples=2000, dt_s=0.005, wall_ms=300.0, slots=2)
    spec = ReportSpec(builder="timing", baseline="x")
    ctx = SectionContext("tm", "t", "d", tmp_path, results=pd.concat([rows, other]))
    table = next(
        b.frame
        for b in timing.build(rows, ctx, spec)
        if "per experiment" in getattr(b, "title", "")
    )
    shares = table.set_index("experiment")["share of the run [s]"]
    assert shares["tm"] == pytest.approx(0.4, rel=1e-12)
    assert shares["sweep"] == pytest.approx(0.15, rel=1e-12)
    assert shares["all experiments"] == pytest.approx(0.55, rel=1e-12)
    untimed = rows.assign(wall_ms=np.nan, slots=pd.NA)
    ctx = SectionContext("tm", "t", "d", tmp_path, results=untimed)
    titles = [getattr(b, "title", "") for b in timing.build(untimed, ctx, spec)]
    assert not any("per experiment" in t for t in titles)


def test_the_servo_push_response_is_its_gain_times_the_push(tmp_path):
    """Validation of the mechanism the section states: with rest above the reference an
    equilibrium, the servo's first jerk is -Gx (x0 - rest) exactly."""
    from zmpbench import run
    from zmpbench.registry import make
    from zmpbench.scenarios import get_scenario
    from zmpbench.trajectory import save_trajectory

    scenario = "straight-v1:ramped+push"
    reference = get_scenario(scenario)
    traj = run(make("kajita-preview"), reference)
    ctx = SectionContext("mech", "t", "d", tmp_path)
    save_trajectory(
        ctx.trajectory_path("servo.npz"),
        traj,
        reference.zmp,
        {"generator": "kajita-preview", "params": {}, "scenario": scenario, "extras": traj.extras},
    )
    rows = rows_of(
        {"generator": "kajita-preview", "scenario": scenario, "extras": json.dumps(traj.extras),
         "trajectory_file": "servo.npz", "zmp_realized_max_m": 1.0},
        experiment="mech",
    )  # fmt: skip
    spec = ReportSpec(builder="mechanisms", subject="x", compensated="y", servo="kajita-preview")
    model = mechanisms.model_of(rows)
    (block,) = mechanisms.servo_blocks(rows, ctx, spec, model)
    jerk = (traj.com[1, 2] - traj.com[0, 2]) / model.dt_s
    predicted = -np.asarray(traj.extras["Gx"]) @ (reference.x0 - model.rest_state(reference.zmp[0]))
    assert jerk == pytest.approx(predicted, rel=1e-9)
    assert f"first jerk is {mechanisms._vector(jerk)}" in block.text
    assert f"-Gx (x0 - rest) = {mechanisms._vector(predicted)}" in block.text
