"""Tables computed from the results: pure functions returning DataFrames, with the labels
and number formats every section shares, each written once.

``rows`` is always a slice of the results table (:data:`zmpbench.results.COLUMNS`), one
row per run. Lengths in the results are in metres (columns ending ``_m``); tables show
them in millimetres, converted here and nowhere else (:func:`in_units`). Over several
scenarios a column is aggregated as :func:`how_aggregated` says: errors at their worst
scenario, times at their median (a mean where there are only two, which titles say:
:func:`over_scenarios`). Cells that a generator declares zero by construction (the
extra ``zero_by_construction``, written by :mod:`zmpbench.bench`) are shown as
"0 (definition)" or "0 (exact solution)" (:data:`~zmpbench.report.construction.LABELS`),
never as a number (:func:`marked`).
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from zmpbench.errors import ZmpBenchError
from zmpbench.report.construction import common_label, kind_of, marked, zero_flags
from zmpbench.results import DIVERGED_M  # noqa: F401 (the sections import it from here)
from zmpbench.robots.swing import CLEARANCE_M
from zmpbench.scenarios import get_scenario, parse_scenario

MM = 1e3

#: error columns of the per-run summary tables and their titles
ERROR_COLUMNS = {
    "zmp_max_m": "model ZMP max [mm]",
    "zmp_realized_max_m": "realized ZMP max [mm]",
    "zmp_claimed_max_m": "claimed ZMP max [mm]",
    "com_max_m": "CoM vs exact max [mm]",
    "consistency_max_m": "consistency gap [mm]",
    "support_violation_max_m": "support violation [mm]",
}
#: timing columns of the per-run summary tables and their titles
TIME_COLUMNS = {
    "preview_s": "preview [s]",
    "setup_ms": "setup [ms]",
    "step_us_median": "tick median [us]",
    "step_us_p99": "tick p99 [us]",
}
#: RMS and max of every error, as the seed paper's tables give them
PAPER_COLUMNS = {
    "zmp_claimed_rms_m": "claimed ZMP RMS [mm]",
    "zmp_claimed_max_m": "claimed ZMP max [mm]",
    "zmp_rms_m": "model ZMP RMS [mm]",
    "zmp_max_m": "model ZMP max [mm]",
    "zmp_realized_rms_m": "realized ZMP RMS [mm]",
    "zmp_realized_max_m": "realized ZMP max [mm]",
    "com_rms_m": "CoM vs exact RMS [mm]",
    "com_max_m": "CoM vs exact max [mm]",
}
#: headers of aggregated columns in the tables that use snake_case headers
AGGREGATE_NAMES = {
    "zmp_realized_max_m": "zmp_realized_max_mm",
    "com_max_m": "com_max_mm",
    "support_violation_max_m": "support_violation_mm",
    "step_us_median": "tick_median_us",
    "step_us_p99": "tick_p99_us",
    "step_us_max": "tick_max_us",
    "solve_us": "solve_median_us",
    "setup_ms": "setup_ms",
    "compute_ms": "compute_ms",
    "failed_ticks": "failed_ticks",
    "compute_ms_per_s": "compute_ms_per_s",
    "compute_ms_iqr": "compute_iqr_ms",
    "step_us_iqr": "tick_median_iqr_us",
    "jerk_rms_m_s3": "jerk_rms_m_s3",
    "acc_max_m_s2": "acc_max_m_s2",
    "repeats": "repeats",
}
#: columns not aggregated by the default rule of :func:`how_aggregated`
_AGGREGATION = {
    "preview_s": "max",
    "step_us_max": "max",
    "failed_ticks": "sum",
    "repeats": "min",
    "jerk_rms_m_s3": "max",
    "acc_max_m_s2": "max",
}
#: axis labels of the figure panels that draw a results column [m] against a sweep
PANEL_LABELS = {
    "zmp_max_m": "model ZMP error, max [m]",
    "zmp_realized_max_m": "realized ZMP error, max [m]",
    "support_violation_max_m": "support violation, max [m]",
    "com_max_m": "CoM error vs exact, max [m]",
}


# -- selecting and labelling runs --------------------------------------------------------
def ok_rows(rows: pd.DataFrame) -> pd.DataFrame:
    """The runs that completed (status ``ok``)."""
    return rows[rows["status"] == "ok"]


def label(row: pd.Series) -> str:
    """Generator id with its given parameters, e.g. 'GENERATOR (preview_samples=160)'."""
    params = json.loads(row["params"]) if isinstance(row["params"], str) else {}
    if not params:
        return str(row["generator"])
    inner = ", ".join(f"{k}={v}" for k, v in params.items())
    return f"{row['generator']} ({inner})"


def labels(rows: pd.DataFrame) -> list[str]:
    """:func:`label` of every row, in order."""
    return [label(row) for _, row in rows.iterrows()]


def params_of(rows: pd.DataFrame) -> pd.DataFrame:
    """The JSON params column expanded into ``param_*`` columns (missing: NaN); any
    ``param_*`` columns ``rows`` already has are replaced."""
    expanded = pd.DataFrame([json.loads(p) for p in rows["params"]], index=rows.index)
    kept = rows.drop(columns=[c for c in rows.columns if str(c).startswith("param_")])
    return kept.join(expanded.add_prefix("param_"))


def varied(rows: pd.DataFrame) -> list[str]:
    """The parameters (names) that take more than one value among ``rows``, in order."""
    expanded = params_of(rows)
    columns = [c for c in expanded.columns if c.startswith("param_")]
    return [
        c.removeprefix("param_")
        for c in columns
        if expanded[c].map(json.dumps, na_action="ignore").nunique(dropna=False) > 1
    ]


def runs_of(
    rows: pd.DataFrame, generator: str | None = None, params: Mapping[str, Any] | None = None
) -> pd.DataFrame:
    """The runs of ``generator`` (any, if None) whose given parameters include ``params``."""
    sel = rows if generator is None else rows[rows["generator"] == generator]
    if params:
        keep = sel["params"].map(
            lambda p: all(json.loads(p).get(k) == v for k, v in params.items())
        )
        sel = sel[keep.astype(bool)]
    return sel


def extra(extras: object, key: str, default: float) -> float:
    """One value from a row's ``extras`` JSON, or ``default`` where it has none."""
    try:
        return float(json.loads(extras).get(key, default))
    except (TypeError, ValueError, AttributeError):
        return default


def extras_column(rows: pd.DataFrame, key: str, default: float) -> pd.Series:
    """:func:`extra` of every row, indexed like ``rows``."""
    return rows["extras"].map(lambda e: extra(e, key, default))


def offline(rows: pd.DataFrame) -> pd.Series:
    """Per generator: whether it reads the whole reference (an offline planner, whose
    preview is not finite) on any of the rows."""
    return (rows["preview_samples"] >= rows["n_samples"] - 1).groupby(rows["generator"]).any()


def panels(*columns: str) -> list[tuple[str, str]]:
    """(column, axis label) of figure panels, labels from :data:`PANEL_LABELS`."""
    return [(column, PANEL_LABELS[column]) for column in columns]


# -- the jerk-model floor -----------------------------------------------------------------------
def jerk_floor(zmp: np.ndarray) -> np.ndarray:
    """The jerk-model floor of the realized ZMP error at samples 1 .. n - 2 of a reference
    ``zmp`` (n, 2) [m]: |D2 p_ref(k)| / 6 (2-D norm), which is |dp| / 6 at a jump dp and
    |d slope| T / 6 at a ramp's corner (docs/methods.md#metrics, eqs. (10.6)-(10.7)).

    A jerk-model trajectory whose model ZMP follows the reference realizes a ZMP off by
    (T / (6 w^2)) |u_k - u_{k-1}|, and its jerk steps by about w^2 D2 p_ref / T: the
    realized error of such a trajectory sits at this floor. Returns (n - 2,).
    """
    zmp = np.asarray(zmp, dtype=float)
    return np.linalg.norm(zmp[2:] - 2.0 * zmp[1:-1] + zmp[:-2], axis=1) / 6.0


@functools.lru_cache(maxsize=128)
def scenario_floor_m(scenario: str, dt_s: float) -> float:
    """The largest :func:`jerk_floor` [m] of a named scenario's executed reference (NaN
    for a scenario that cannot be built here, e.g. a plan file not loaded)."""
    try:
        reference = get_scenario(scenario, dt_s)
    except ZmpBenchError:
        return float("nan")
    return float(jerk_floor(reference.zmp).max())


def swing_clearance_of(rows: pd.DataFrame) -> pd.Series:
    """Each row's swing clearance of the whole-body evaluation [m]: its
    ``swing_clearance_m``, the default where the row has none (rows written before the
    column, or without a robot)."""
    if "swing_clearance_m" not in rows:
        return pd.Series(CLEARANCE_M, index=rows.index, dtype=float)
    return rows["swing_clearance_m"].astype(float).fillna(CLEARANCE_M)


# -- scenario ids -------------------------------------------------------------------------
def convention_of(scenario: str) -> str:
    return parse_scenario(scenario).convention


def base_name(scenario: str) -> str:
    """The scenario id without its convention, e.g. 'replan-longer-v1@0.5'."""
    if scenario.startswith("file:"):  # a plan file: file:STEM-HASH:CONVENTION
        return scenario.rsplit(":", 1)[0]
    head, _, tail = scenario.partition(":")
    rest = tail.removeprefix(convention_of(scenario))
    return head + rest


def stem_of(scenario: str) -> str:
    """A file-name-safe form of a scenario id."""
    return "".join(c if c.isalnum() or c in "-." else "-" for c in scenario)


# -- numbers in prose ---------------------------------------------------------------------
def fmt_mm(value: float | None) -> str:
    """A length [m] in prose, in mm to 3 significant digits ('n/a' if not finite)."""
    if value is None or not np.isfinite(value):
        return "n/a"
    return f"{value * MM:.3g} mm"


def fmt_length(value: float | None) -> str:
    """A length [m] in prose to 3 significant digits: in mm below 1 m, else in m."""
    if value is not None and np.isfinite(value) and abs(value) >= 1.0:
        return f"{value:.3g} m"
    return fmt_mm(value)


def fmt_number(value: object) -> str:
    """A parameter value in prose: 1e-06 as '1e-6', 0.1 as '0.1', strings unchanged."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    return re.sub(r"e([+-])0*(\d)", r"e\1\2", f"{value:g}")


def over_scenarios(n: int) -> str:
    """How a time aggregated over ``n`` scenarios is named in a title: 'median over 3
    scenarios', but 'mean of 2 scenarios' (the median of two values is their mean) and
    'one scenario'."""
    if n >= 3:
        return f"median over {n} scenarios"
    return "mean of 2 scenarios" if n == 2 else "one scenario"


# -- tables -------------------------------------------------------------------------------
def how_aggregated(column: str) -> str:
    """How a column is aggregated over scenarios: lengths (errors, ``_m``) and maxima at
    their max, counts summed, everything else (times) at its median."""
    return _AGGREGATION.get(column, "max" if column.endswith("_m") else "median")


def in_units(values: Any, column: str, title: str) -> Any:
    """The values of a results column in the unit its title names: a length [m] shown
    in mm (``[mm]`` or ``_mm``) is multiplied by 1000, a time in ms shown in s divided."""
    match = re.search(r"\[(\w+)\]$", title)
    unit = match.group(1) if match else title.rsplit("_", 1)[-1]
    if column.endswith("_m") and unit == "mm":
        return values * MM
    if column.endswith("_ms") and unit == "s":
        return values / 1e3
    return values


def per_run(rows: pd.DataFrame, columns: Mapping[str, str]) -> pd.DataFrame:
    """One line per row: each results column under its title, in the title's unit; cells
    zero by construction are marked so
    (:func:`~zmpbench.report.construction.marked`)."""
    table = pd.DataFrame(
        {
            title: in_units(rows[column].to_numpy(), column, title)
            for column, title in columns.items()
        }
    )
    return marked(table, zero_flags(rows, columns))


def aggregate(
    rows: pd.DataFrame, by: str | list[str], columns: Mapping[str, str] | Sequence[str]
) -> pd.DataFrame:
    """``rows`` grouped by ``by`` (the index), each column aggregated as
    :func:`how_aggregated` says, under its title (a list: :data:`AGGREGATE_NAMES`) and in
    the title's unit."""
    if not isinstance(columns, Mapping):
        columns = {column: AGGREGATE_NAMES[column] for column in columns}
    table = rows.groupby(by).agg(
        **{title: (column, how_aggregated(column)) for column, title in columns.items()}
    )
    for column, title in columns.items():
        table[title] = in_units(table[title], column, title)
    return table


def aggregate_shown(
    rows: pd.DataFrame, by: str | list[str], columns: Mapping[str, str]
) -> pd.DataFrame:
    """:func:`aggregate` for display: the index as columns, and the cells zero by
    construction on every row they aggregate marked so."""
    table = aggregate(rows, by, columns)
    flags = zero_flags(rows, columns, by=by).reindex(table.index, fill_value="")
    return marked(table.reset_index(), flags.reset_index(drop=True))


def summary_table(rows: pd.DataFrame) -> pd.DataFrame:
    """One line per run: errors in mm and timing, labelled by generator and parameters."""
    table = per_run(rows, {**ERROR_COLUMNS, **TIME_COLUMNS})
    table.insert(0, "generator", labels(rows))
    return table


def worst_case(rows: pd.DataFrame) -> pd.DataFrame:
    """Per generator (the index): errors at the worst scenario, timing at the median over
    scenarios (:func:`over_scenarios`), in the results' own units and column names."""
    return aggregate(rows, "generator", {c: c for c in (*ERROR_COLUMNS, *TIME_COLUMNS)})


def worst_case_table(worst: pd.DataFrame, rows: pd.DataFrame | None = None) -> pd.DataFrame:
    """:func:`worst_case` with titled columns, errors in mm; given the ``rows`` it was
    aggregated from, cells zero by construction on every scenario are marked so."""
    columns = {"generator": "generator", **ERROR_COLUMNS, **TIME_COLUMNS}
    table = per_run(worst.reset_index(), columns)
    if rows is None:
        return table
    flags = zero_flags(rows, columns, by="generator").reindex(worst.index, fill_value="")
    return marked(table, flags.reset_index(drop=True))


def pivot_mm(
    rows: pd.DataFrame,
    index: str | list[str],
    columns: str,
    values: str,
    fmt: str | None = "{:.2f} s",
) -> pd.DataFrame:
    """A pivot of a length column ``values`` in mm, its index as columns; the column
    labels formatted with ``fmt`` (None: left as they are). Cells zero by construction
    (for every row they pivot) read their label (:data:`~zmpbench.report.construction.LABELS`)."""
    pivot = rows.pivot_table(index=index, columns=columns, values=values) * MM
    zero = rows.assign(_zero=kind_of(rows, values)).pivot_table(
        index=index, columns=columns, values="_zero", aggfunc=common_label
    )
    zero = zero.reindex(index=pivot.index, columns=pivot.columns).fillna("")
    if fmt is not None:
        pivot.columns = zero.columns = [fmt.format(c) for c in pivot.columns]
    pivot.columns.name = zero.columns.name = None  # not a column of the table shown
    return marked(pivot.reset_index(), zero.reset_index(drop=True))


def within_noise(
    cost: np.ndarray, spread: np.ndarray, error: np.ndarray, front: Sequence[int]
) -> dict[int, list[int]]:
    """For each point ``i`` of ``front``: the other points at least as accurate
    (error_j <= error_i) whose cost interval, cost +- spread / 2, overlaps i's. Such an
    ``i`` is on the front by its cost alone, and the cost difference is within the
    measurement's noise: it is not resolved from ``j``.

    cost, spread, error : (n,) arrays (spread: an interquartile range; NaN counts as 0).
    """
    half = np.nan_to_num(np.asarray(spread, dtype=float)) / 2.0
    out: dict[int, list[int]] = {}
    for i in front:
        overlap = np.abs(cost - cost[i]) <= half + half[i]
        peers = np.flatnonzero(overlap & (error <= error[i]))
        out[i] = [int(j) for j in peers if j != i]
    return out


def pareto_front(cost: np.ndarray, error: np.ndarray) -> list[int]:
    """Indices of the points no other point beats in both cost and error.

    cost, error : (n,) arrays, smaller is better.
    """
    keep = []
    for i in range(len(cost)):
        dominated = np.any(
            (cost <= cost[i]) & (error <= error[i]) & ((cost < cost[i]) | (error < error[i]))
        )
        if not dominated:
            keep.append(i)
    return keep
