"""``zmpbench compare``: rows matched by run key, accuracy changes, timing ratios, exit codes.

The files compared are real rows of the committed results (copied, then edited cell by
cell), so every column is as a run writes it.
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from zmpbench.cli import main
from zmpbench.compare import (
    DEFAULT_FACTOR,
    DEFAULT_TOLERANCE,
    compare,
    diverged_in_both,
    exit_code,
    load,
)
from zmpbench.results import (
    ACCURACY_COLUMNS,
    COLUMNS,
    SETTING_COLUMNS,
    TIMING_COLUMNS,
    ResultsStore,
)

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def committed():
    """Rows of two experiments of the committed results: one with repeated timings (IQRs),
    one with runs on a robot (settings in the run key but not in ``params``)."""
    rows = ResultsStore(ROOT / "reports" / "results.csv").read()
    rows = rows[rows["experiment"].isin(["timing", "model-error"]) & (rows["status"] == "ok")]
    assert rows["step_us_iqr"].notna().any() and rows["robot"].notna().any()
    return rows.reset_index(drop=True)


def write(rows, path) -> str:
    ResultsStore(path).write(rows)
    return str(path)


def pair(a, b, tmp_path):
    """``compare`` of two tables, through their files."""
    return compare(load(write(a, tmp_path / "a.csv")), load(write(b, tmp_path / "b.csv")))


def timed_row(rows) -> int:
    """A row with an IQR of its per-tick median much smaller than the median."""
    ok = rows.index[rows["step_us_iqr"] < 0.2 * rows["step_us_median"]]
    assert len(ok)
    return int(ok[0])


def test_columns_are_classified_once_and_every_number_has_a_class():
    numeric = {c for c, t in COLUMNS.items() if t in ("float64", "Int64")}
    classes = [set(ACCURACY_COLUMNS), set(TIMING_COLUMNS), set(SETTING_COLUMNS)]
    assert set.union(*classes) == numeric
    assert sum(len(c) for c in classes) == len(numeric)  # disjoint


def test_one_timing_and_one_accuracy_cell_changed_are_exactly_what_is_flagged(
    committed, tmp_path, capsys
):
    a = committed
    b = a.copy()
    i = timed_row(a)
    j = (i + 7) % len(a)
    b.loc[i, "step_us_median"] = 3.0 * a.loc[i, "step_us_median"]
    b.loc[j, "com_max_m"] = a.loc[j, "com_max_m"] + 1e-6
    path_a, path_b = write(a, tmp_path / "a.csv"), write(b, tmp_path / "b.csv")

    result = compare(load(path_a), load(path_b))
    assert len(result.both) == len(a) and result.only_a.empty and result.only_b.empty
    (acc,) = result.accuracy.to_dict("records")
    assert acc["metric"] == "com_max_m" and acc["scenario"] == a.loc[j, "scenario"]
    assert acc["a"] == a.loc[j, "com_max_m"] and acc["b"] == b.loc[j, "com_max_m"]
    assert abs(acc["diff"] - 1e-6) < 1e-12
    (timing,) = result.timing_changed.to_dict("records")
    assert timing["timing"] == "step_us_median" and timing["mark"] == "+"
    assert json.loads(a.loc[i, "run_key"])[3] == timing["key_params"]
    assert abs(timing["ratio"] - 3.0) < 1e-12 and timing["within_spread"] is False
    # every other time of every matched row is B/A = 1
    others = result.timing.drop(result.timing_changed.index)
    assert np.allclose(others["ratio"].to_numpy(float), 1.0, rtol=0, atol=1e-12)
    assert result.status.empty

    assert main(["compare", path_a, path_b]) == 1
    out = capsys.readouterr().out
    assert "com_max_m" in out and "Accuracy CHANGED" in out
    assert out.strip().splitlines()[-1].startswith("compare: ")
    assert "1 accuracy metric(s) of 1 row(s) changed" in out and "1 time(s) beyond" in out


def test_identical_files_exit_0_and_timing_alone_never_sets_the_exit_code(
    committed, tmp_path, capsys
):
    a = committed
    path_a = write(a, tmp_path / "a.csv")
    assert main(["compare", path_a, path_a]) == 0
    assert "0 accuracy metric(s) of 0 row(s) changed" in capsys.readouterr().out
    slower = a.assign(compute_ms=a["compute_ms"] * 10, setup_ms=a["setup_ms"] * 10)
    path_b = write(slower, tmp_path / "b.csv")
    assert main(["compare", path_a, path_b]) == 0
    result = compare(load(path_a), load(path_b))
    assert set(result.timing_changed["timing"]) == {"compute_ms", "setup_ms"}


def test_the_tolerance_is_absolute_below_one_and_relative_above(committed, tmp_path):
    a = committed.iloc[:4].copy()
    b = a.copy()
    tol = DEFAULT_TOLERANCE
    b.loc[0, "zmp_max_m"] += 0.5 * tol  # a metric in metres, below 1 m: within
    b.loc[1, "zmp_max_m"] += 2.0 * tol  # beyond
    big = 1.0 + abs(a.loc[2, "jerk_rms_m_s3"])  # a metric of magnitude above 1
    b.loc[2, "jerk_rms_m_s3"] += 0.5 * tol * big  # within, relative to its magnitude
    b.loc[3, "jerk_rms_m_s3"] = np.nan  # a value missing in one file only
    result = pair(a, b, tmp_path)
    changed = result.accuracy.set_index("metric")["a"]
    assert sorted(changed.index) == ["jerk_rms_m_s3", "zmp_max_m"]
    assert changed["zmp_max_m"] == a.loc[1, "zmp_max_m"]
    assert changed["jerk_rms_m_s3"] == a.loc[3, "jerk_rms_m_s3"]


def test_rows_only_in_one_file_and_status_changes_are_reported(committed, tmp_path, capsys):
    a = committed
    b = a.drop(index=[0]).copy()  # only in A
    extra = a.iloc[[1]].copy()
    key = json.loads(extra["run_key"].iloc[0])
    key[1] = "straight-v9:ramped"  # a scenario A never measured: only in B
    extra["scenario"] = key[1]
    extra["run_key"] = json.dumps(key)
    b.loc[2, ["status", "error"]] = ["failed", "GeneratorFailure: diverged"]
    path_a = write(a, tmp_path / "a.csv")
    path_b = write(pd.concat([b, extra]), tmp_path / "b.csv")

    result = compare(load(path_a), load(path_b))
    assert result.only_a["run_key"].tolist() == [a.loc[0, "run_key"]]
    assert result.only_b["scenario"].tolist() == ["straight-v9:ramped"]
    (status,) = result.status.to_dict("records")
    assert (status["status_a"], status["status_b"]) == ("ok", "failed")
    assert exit_code(result) == 1  # a run that was ok failed
    assert result.accuracy.empty  # a failed row's metrics are not compared

    assert main(["compare", path_a, path_b]) == 1
    out = capsys.readouterr().out
    assert "Only in A (1 rows)" in out and "Only in B (1 rows)" in out
    assert "Status changed (1 rows)" in out and "diverged" in out


def test_rows_of_two_versions_are_matched_and_the_difference_is_said(committed, tmp_path, capsys):
    a = committed
    b = a.copy()
    b["zmpbench_version"] = "9.9.9"
    b["run_key"] = [json.dumps([*json.loads(k)[:4], "9.9.9"]) for k in a["run_key"]]
    path_a, path_b = write(a, tmp_path / "a.csv"), write(b, tmp_path / "b.csv")
    result = compare(load(path_a), load(path_b))
    assert len(result.both) == len(a) and result.only_a.empty and result.only_b.empty
    assert main(["compare", path_a, path_b]) == 0
    assert "zmpbench versions differ" in capsys.readouterr().out


def test_a_time_beyond_the_factor_within_the_spread_of_repeats_is_marked_so(committed, tmp_path):
    a = committed.iloc[[timed_row(committed)]].copy()
    b = a.copy()
    median = float(a["step_us_median"].iloc[0])
    b["step_us_median"] = 2 * DEFAULT_FACTOR * median  # beyond the factor
    # the medians' IQRs, centred on each, overlap: |B - A| <= (IQR_A + IQR_B) / 2 (by a
    # relative 1e-9 rather than at the boundary, where rounding decides)
    a["step_us_iqr"] = b["step_us_iqr"] = (2 * DEFAULT_FACTOR - 1) * median * (1 + 1e-9)
    result = pair(a, b, tmp_path)
    (row,) = result.timing[result.timing["timing"] == "step_us_median"].to_dict("records")
    assert row["mark"] == "~" and row["within_spread"] is True
    b["step_us_iqr"] = a["step_us_iqr"] = 0.5 * (2 * DEFAULT_FACTOR - 1) * median
    result = pair(a, b, tmp_path)
    (row,) = result.timing[result.timing["timing"] == "step_us_median"].to_dict("records")
    assert row["mark"] == "+" and row["within_spread"] is False


@pytest.mark.parametrize(
    "case",
    ["missing", "directory", "not results", "not a csv", "empty", "bad factor", "no experiment"],
)
def test_bad_input_exits_2_with_one_line(committed, tmp_path, capsys, case):
    good = write(committed, tmp_path / "good.csv")
    other = {
        "missing": str(tmp_path / "nowhere.csv"),
        "directory": str(tmp_path),
        "not results": str(tmp_path / "walk.csv"),
        "not a csv": str(ROOT / "README.md"),
        "empty": str(tmp_path / "empty.csv"),
    }.get(case, good)
    (tmp_path / "walk.csv").write_text("t,zmp_x,zmp_y\n0,0,0\n")
    (tmp_path / "empty.csv").write_text("")
    extra = {"bad factor": ["--factor", "0.5"], "no experiment": ["--experiment", "x"]}
    assert main(["compare", good, other, *extra.get(case, [])]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    (line,) = captured.err.strip().splitlines()
    assert line.startswith("zmpbench: error: ")
    if case in ("missing", "not results", "not a csv", "empty"):
        assert other in line


def test_a_run_diverged_in_both_files_is_named_and_not_compared(committed, tmp_path, capsys):
    a = committed.copy()
    i = int(a.index[a["robot"].isna()][0])
    a.loc[i, ["com_max_m", "zmp_realized_max_m"]] = [3.0e8, 2.0e9]
    b = a.copy()
    b.loc[i, "zmp_realized_max_m"] = 2.0e9 * (1 + 1e-6)  # rounding amplified: not a change
    result = pair(a, b, tmp_path)
    assert result.accuracy.empty
    diverged = result.both[diverged_in_both(result.both)]
    assert (diverged["scenario"] == a.loc[i, "scenario"]).any()
    path_a, path_b = write(a, tmp_path / "a.csv"), write(b, tmp_path / "b.csv")
    assert main(["compare", path_a, path_b]) == 0
    assert "diverged in both (CoM error above 1 m), not compared" in capsys.readouterr().out
    b.loc[i, "com_max_m"] = a.loc[i, "com_max_m"] = 0.5  # diverged in neither: compared
    (acc,) = pair(a, b, tmp_path).accuracy.to_dict("records")
    assert acc["metric"] == "zmp_realized_max_m"


def test_a_solver_column_changes_only_beyond_its_solver_tolerance(committed, tmp_path):
    a = committed
    i = int(a.index[a["zmp_multibody_max_m"].notna()][0])
    b = a.copy()
    b.loc[i, "zmp_multibody_max_m"] = a.loc[i, "zmp_multibody_max_m"] + 3e-9  # IK's order
    assert pair(a, b, tmp_path).accuracy.empty
    b.loc[i, "zmp_multibody_max_m"] = a.loc[i, "zmp_multibody_max_m"] + 1e-7
    (acc,) = pair(a, b, tmp_path).accuracy.to_dict("records")
    assert acc["metric"] == "zmp_multibody_max_m"
