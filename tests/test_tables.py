"""The report's tables: pure functions of the results rows, checked on small frames."""

import json

import numpy as np
import pandas as pd
import pytest

from zmpbench.report import construction, tables
from zmpbench.report.blocks import Table, to_html, to_markdown
from zmpbench.report.sections import timing
from zmpbench.results import to_frame


def rows_of(*runs: dict) -> pd.DataFrame:
    """A results table (every column, missing values NA) of the given runs."""
    defaults = {
        "experiment": "x",
        "status": "ok",
        "params": "{}",
        "extras": "{}",
        "preview_samples": 10,
        "n_samples": 100,
    }
    return to_frame([{**defaults, **run} for run in runs])


RUNS = rows_of(
    {"generator": "a", "scenario": "s1", "com_max_m": 0.002, "setup_ms": 1.0, "step_us_max": 5.0},
    {"generator": "a", "scenario": "s2", "com_max_m": 0.004, "setup_ms": 3.0, "step_us_max": 9.0},
    {"generator": "a", "scenario": "s3", "com_max_m": 0.001, "setup_ms": 8.0, "step_us_max": 7.0},
    {
        "generator": "b",
        "scenario": "s1",
        "params": json.dumps({"r": 1e-6, "n": 2}),
        "com_max_m": 0.5,
        "setup_ms": 2.0,
        "step_us_max": 1.0,
        "preview_samples": 99,
        "status": "failed",
    },
)


def test_labels_name_the_generator_with_its_given_parameters():
    assert tables.labels(RUNS) == ["a", "a", "a", "b (r=1e-06, n=2)"]


def test_params_expand_into_columns_missing_as_nan():
    expanded = tables.params_of(RUNS)
    assert expanded["param_n"].iloc[3] == 2 and np.isnan(expanded["param_n"].iloc[0])


def test_runs_of_selects_by_generator_and_included_parameters():
    assert len(tables.runs_of(RUNS, "a")) == 3
    assert len(tables.runs_of(RUNS, "b", {"r": 1e-6})) == 1
    assert tables.runs_of(RUNS, "b", {"r": 0.1}).empty
    assert tables.runs_of(RUNS.iloc[0:0], "b", {"r": 0.1}).empty
    assert len(tables.runs_of(RUNS, params={"n": 2})) == 1


def test_ok_rows_and_offline():
    assert list(tables.ok_rows(RUNS)["generator"]) == ["a", "a", "a"]
    # b reads n_samples - 1 samples ahead: the whole reference
    assert tables.offline(RUNS).to_dict() == {"a": False, "b": True}


def test_errors_aggregate_at_their_worst_times_at_their_median():
    assert tables.how_aggregated("com_max_m") == "max"
    assert tables.how_aggregated("setup_ms") == "median"
    assert tables.how_aggregated("step_us_max") == "max"
    assert tables.how_aggregated("failed_ticks") == "sum"
    agg = tables.aggregate(RUNS, "generator", ["com_max_m", "setup_ms", "step_us_max"])
    assert list(agg.columns) == ["com_max_mm", "setup_ms", "tick_max_us"]
    assert agg.loc["a"].tolist() == pytest.approx([4.0, 3.0, 9.0])  # mm, median, max
    raw = tables.aggregate(RUNS, "generator", {"com_max_m": "com_max_m"})
    assert raw.loc["a", "com_max_m"] == 0.004  # a title in m keeps metres


def test_units_follow_the_title():
    values = np.array([0.001, 2.0])
    assert tables.in_units(values, "com_max_m", "CoM [mm]") == pytest.approx([1.0, 2000.0])
    assert tables.in_units(values, "com_max_m", "com_max_mm") == pytest.approx([1.0, 2000.0])
    assert tables.in_units(values, "compute_ms", "compute [s]") == pytest.approx([1e-6, 2e-3])
    assert tables.in_units(values, "setup_ms", "setup [ms]") is values


def test_per_run_and_summary_tables_keep_row_order_and_units():
    table = tables.per_run(RUNS, {"generator": "generator", "com_max_m": "CoM [mm]"})
    assert table["CoM [mm]"].tolist() == pytest.approx([2.0, 4.0, 1.0, 500.0])
    summary = tables.summary_table(RUNS)
    assert list(summary.columns) == [
        "generator",
        *tables.ERROR_COLUMNS.values(),
        *tables.TIME_COLUMNS.values(),
    ]
    assert summary["generator"].iloc[3] == "b (r=1e-06, n=2)"


def test_worst_case_per_generator():
    worst = tables.worst_case(tables.ok_rows(RUNS))
    assert worst.loc["a", "com_max_m"] == 0.004 and worst.loc["a", "setup_ms"] == 3.0
    table = tables.worst_case_table(worst)
    assert table["generator"].tolist() == ["a"]
    assert table["CoM vs exact max [mm]"].iloc[0] == pytest.approx(4.0)


def test_pivot_in_mm_with_formatted_columns():
    frame = pd.DataFrame(
        {"generator": ["a", "a", "b"], "preview_s": [0.2, 0.4, 0.2], "e_m": [0.001, 0.002, 0.003]}
    )
    pivot = tables.pivot_mm(frame, "generator", "preview_s", "e_m")
    assert list(pivot.columns) == ["generator", "0.20 s", "0.40 s"]
    assert pivot.iloc[0, 1:].tolist() == pytest.approx([1.0, 2.0])
    assert np.isnan(pivot.iloc[1, 2])
    assert list(tables.pivot_mm(frame, "generator", "preview_s", "e_m", None).columns) == [
        "generator",
        0.2,
        0.4,
    ]


def test_pareto_front_keeps_the_non_dominated_points():
    cost = np.array([1.0, 2.0, 3.0, 2.0])
    error = np.array([3.0, 1.0, 0.5, 2.0])
    assert tables.pareto_front(cost, error) == [0, 1, 2]  # (2, 2) is beaten by (2, 1)


def test_numbers_in_prose():
    assert tables.fmt_mm(0.0123456) == "12.3 mm"
    assert tables.fmt_mm(float("nan")) == "n/a" and tables.fmt_mm(None) == "n/a"
    assert tables.fmt_number(1e-6) == "1e-6" and tables.fmt_number(0.1) == "0.1"
    assert tables.fmt_number(320) == "320" and tables.fmt_number("osqp") == "osqp"
    assert tables.fmt_number(True) == "True"


def test_extras_read_with_a_default():
    assert tables.extra('{"z_u": 1.5}', "z_u", 0.0) == 1.5
    assert tables.extra("{}", "z_u", 0.0) == 0.0
    assert tables.extra(None, "z_u", -1.0) == -1.0
    frame = pd.DataFrame({"extras": ['{"k": 2}', "not json"]})
    assert tables.extras_column(frame, "k", 0.0).tolist() == [2.0, 0.0]


def test_scenario_ids():
    assert tables.convention_of("replan-longer-v1:stepped@0.5") == "stepped"
    assert tables.base_name("replan-longer-v1:stepped@0.5") == "replan-longer-v1@0.5"
    assert tables.stem_of("straight-v1:ramped+push") == "straight-v1-ramped-push"


# -- zero by construction ------------------------------------------------------------------
ZERO = json.dumps({"zero_by_construction": ["zmp", "com"]})
DECLARED = rows_of(
    {"generator": "z", "scenario": "s1", "extras": ZERO, "zmp_max_m": 3e-12, "com_max_m": 0.0},
    {"generator": "z", "scenario": "s2", "extras": ZERO, "zmp_max_m": 2e-12, "com_max_m": 0.02},
    {"generator": "m", "scenario": "s1", "zmp_max_m": 0.0, "com_max_m": 0.001},
    {"generator": "m", "scenario": "s2", "zmp_max_m": 0.004, "com_max_m": 0.002},
)


def test_a_declared_zero_reads_by_construction_and_a_measured_zero_reads_zero():
    table = tables.per_run(DECLARED, {"zmp_max_m": "model [mm]", "com_max_m": "CoM [mm]"})
    assert table["model [mm]"].tolist() == [
        construction.BY_CONSTRUCTION,
        construction.BY_CONSTRUCTION,
        "0",  # undeclared: a measurement, even when it is zero
        "4",
    ]
    # declared, but 20 mm where the construction does not hold: shown as the number
    assert table["CoM [mm]"].tolist() == [construction.BY_CONSTRUCTION, "20", "1", "2"]


def test_only_the_metric_a_column_measures_is_marked():
    assert construction.metric_of("zmp_realized_max_x_m") == "zmp_realized"
    assert construction.metric_of("zmp_max_m") == "zmp"
    assert construction.metric_of("setup_ms") is None
    realized = DECLARED.assign(zmp_realized_max_m=0.0)
    assert not construction.by_construction(realized, "zmp_realized_max_m").any()


def test_aggregated_and_pivoted_cells_are_marked_where_every_row_declares_them():
    worst = tables.worst_case(DECLARED)
    shown = tables.worst_case_table(worst, DECLARED)
    by_gen = shown.set_index("generator")
    assert by_gen.loc["z", "model ZMP max [mm]"] == construction.BY_CONSTRUCTION
    # s2 is not zero: no cell of the column is marked, and it stays numeric
    assert by_gen.loc["z", "CoM vs exact max [mm]"] == pytest.approx(20.0)
    assert by_gen.loc["m", "model ZMP max [mm]"] == "4"
    pivot = tables.pivot_mm(DECLARED, "generator", "scenario", "zmp_max_m", fmt=None)
    assert pivot.set_index("generator").loc["z"].tolist() == [construction.BY_CONSTRUCTION] * 2
    shown = tables.aggregate_shown(DECLARED, "generator", {"zmp_max_m": "zmp_max_mm"})
    assert shown["zmp_max_mm"].tolist() == ["4", construction.BY_CONSTRUCTION]  # sorted: m, z


def test_by_construction_reads_the_same_in_markdown_and_html(tmp_path):
    table = tables.per_run(DECLARED, {"generator": "generator", "zmp_max_m": "model [mm]"})
    block = Table("t", table)
    assert to_markdown([block]).count(construction.BY_CONSTRUCTION) == 2
    assert to_html([block], tmp_path).count(construction.BY_CONSTRUCTION) == 2


def test_figures_leave_out_what_is_zero_by_construction():
    drawn, names = construction.measured_only(DECLARED, ["zmp_max_m"])
    assert names == ["z"]
    assert drawn["zmp_max_m"].isna().tolist() == [True, True, False, False]
    assert "z" in construction.unmeasured_note(names)
    assert construction.unmeasured_note([]) == ""


# -- the jerk-model floor ------------------------------------------------------------------
def test_the_floor_of_a_single_jump_is_a_sixth_of_it():
    dp = np.array([0.3, -0.2])
    zmp = np.zeros((60, 2))
    zmp[30:] = dp
    floor = tables.jerk_floor(zmp)
    assert floor.max() == pytest.approx(np.linalg.norm(dp) / 6, rel=1e-12)
    assert np.count_nonzero(floor) == 2  # the samples either side of the jump


def test_the_floor_of_a_ramp_is_its_change_of_slope_times_t_over_six():
    dt, slope = 0.005, np.array([1.5, 0.0])  # [m/s]
    t = np.arange(100) * dt
    zmp = np.where(t[:, None] < 0.2, 0.0, (t[:, None] - 0.2) * slope)
    zmp = np.minimum(zmp, 0.15)  # bends back to flat: a second corner
    floor = tables.jerk_floor(zmp)
    assert floor.max() == pytest.approx(1.5 * dt / 6, rel=1e-9)


def test_the_exact_solution_realizes_the_floor_at_a_jump(model):
    """Validation: the bounded jerk-model solution whose ZMP is the reference realizes,
    from its positions, an error of |dp|/6 at a jump (docs/methods.md#metrics, (10.7))."""
    from zmpbench.generators.exact import exact_com
    from zmpbench.metrics import realized_zmp

    dp = np.array([0.3, 0.2])
    zmp = np.zeros((1200, 2))
    zmp[600:] = dp
    states, _ = exact_com(model, zmp)
    realized = np.linalg.norm(zmp[1:-1] - realized_zmp(model, states[:, 0]), axis=1)
    assert realized.max() == pytest.approx(tables.jerk_floor(zmp).max(), rel=0.01)


def test_a_scenario_floor_is_computed_from_its_reference():
    assert tables.scenario_floor_m("straight:stepped", 0.005) == pytest.approx(
        np.hypot(0.3, 0.2) / 6, rel=1e-3
    )
    assert np.isnan(tables.scenario_floor_m("file:nosuch-0000:ramped", 0.005))


# -- wording and spread --------------------------------------------------------------------
def test_aggregates_over_fewer_than_three_scenarios_say_what_they_are():
    assert tables.over_scenarios(2) == "mean of 2 scenarios"
    assert tables.over_scenarios(1) == "one scenario"
    assert tables.over_scenarios(6) == "median over 6 scenarios"


def test_a_front_point_within_the_noise_of_a_more_accurate_one_is_flagged():
    cost = np.array([1.0, 1.05, 2.0])
    spread = np.array([0.2, 0.2, 0.01])
    error = np.array([2.0, 1.0, 0.5])
    front = tables.pareto_front(cost, error)
    assert front == [0, 1, 2]
    noise = tables.within_noise(cost, spread, error, front)
    assert noise == {0: [1], 1: [], 2: []}  # 0 is cheaper than 1 only within the noise
    tight = tables.within_noise(cost, spread * 0.1, error, front)
    assert tight[0] == []  # with a small spread the difference is resolved


def test_varied_parameters_and_lengths_in_prose():
    assert tables.varied(RUNS) == ["r", "n"]  # b sets them, the a runs do not
    assert tables.varied(tables.ok_rows(RUNS)) == []
    assert tables.fmt_length(2.345) == "2.35 m" and tables.fmt_length(0.0123) == "12.3 mm"


def test_wall_times_add_up_per_experiment_and_in_total():
    """Each experiment's summed wall time is the sum of its rows', its share that sum over
    the runs at once; the total line is the sum of the experiments' lines; a skipped row
    ran nothing, nor did a row copied from another experiment's run, and a row without a
    wall time is a run without a time."""
    rows = to_frame(
        [
            {"experiment": "a", "status": "ok", "wall_ms": 1000.0, "slots": 2},
            {"experiment": "a", "status": "ok", "wall_ms": 3000.0, "slots": 2},
            {"experiment": "b", "status": "ok", "wall_ms": 2500.0, "slots": 1},
            {"experiment": "b", "status": "skipped", "wall_ms": 9000.0, "slots": 1},
            {"experiment": "c", "status": "ok"},  # measured before wall times were
            {"experiment": "c", "status": "ok", "measured_in": "a", "slots": 2},  # a copy
        ]
    )
    table = timing.wall_times(rows).set_index("experiment")
    assert list(table.index) == ["b", "a", "c", timing.ALL_EXPERIMENTS]  # largest share first
    a, b, c, total = (table.loc[n] for n in ["a", "b", "c", timing.ALL_EXPERIMENTS])
    assert a["runs"] == 2 and a["at once"] == "2"
    assert a["wall time, summed [s]"] == pytest.approx(4.0, rel=1e-12)
    assert a["share of the run [s]"] == pytest.approx(2.0, rel=1e-12)
    assert a["longest run [s]"] == pytest.approx(3.0, rel=1e-12)
    assert b["runs"] == 1 and b["share of the run [s]"] == pytest.approx(2.5, rel=1e-12)
    assert c["timed runs"] == 0 and np.isnan(c["wall time, summed [s]"])
    assert total["runs"] == 4 and total["timed runs"] == 3 and total["at once"] == "1, 2"
    parts = table.drop(index=timing.ALL_EXPERIMENTS)
    for column in ("wall time, summed [s]", "share of the run [s]"):
        assert total[column] == pytest.approx(parts[column].sum(), rel=1e-12)
    assert total["longest run [s]"] == pytest.approx(parts["longest run [s]"].max(), rel=1e-12)


def test_a_zero_reads_its_declared_kind_and_the_legend_says_what_it_means():
    from zmpbench.generators.base import zero_kinds
    from zmpbench.registry import get_class
    from zmpbench.report import with_legends

    assert zero_kinds(("zmp",)) == {"zmp": ""}  # the tuple form: no kind
    with pytest.raises(ValueError, match="unknown kind"):
        zero_kinds({"zmp": "obvious"})
    kinds = {g: zero_kinds(get_class(g).zero_by_construction) for g in ("exact", "dcm-vrp")}
    assert kinds["exact"]["zmp"] == "exact solution" and kinds["dcm-vrp"]["zmp"] == "definition"
    rows = DECLARED.assign(
        extras=[json.dumps({"zero_by_construction": kinds["exact"]})] * 2
        + [json.dumps({"zero_by_construction": kinds["dcm-vrp"]})] * 2,
        zmp_max_m=[0.0, 1e-12, 0.0, 2e-12],
    )
    table = tables.per_run(rows, {"generator": "generator", "zmp_max_m": "model [mm]"})
    assert table["model [mm]"].tolist() == ["0 (exact solution)"] * 2 + ["0 (definition)"] * 2
    worst = tables.worst_case_table(tables.worst_case(rows), rows).set_index("generator")
    assert worst.loc["m", "model ZMP max [mm]"] == "0 (definition)"
    assert worst.loc["z", "model ZMP max [mm]"] == "0 (exact solution)"
    (titled,) = with_legends([Table("t", table)])
    assert "0 (definition): a tautology" in titled.title
    assert "0 (exact solution): a property of the solution" in titled.title
    (plain,) = with_legends([Table("t", table.drop(columns="model [mm]"))])
    assert plain.title == "t"


def test_a_pivot_shown_has_no_column_for_its_axis_name(tmp_path):
    pivot = tables.pivot_mm(DECLARED, "generator", "scenario", "com_max_m", fmt=None)
    assert pivot.columns.name is None and list(pivot.columns) == ["generator", "s1", "s2"]
    html = to_html([Table("t", pivot)], tmp_path)
    assert "<th>scenario</th>" not in html and "<th></th>" not in html
