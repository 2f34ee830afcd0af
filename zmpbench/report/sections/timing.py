"""Compute: per-tick and set-up time against preview, and accuracy against compute.

``[report]``: ``baseline`` (what the CoM error is measured against; its own error is
zero by construction, so it is left out of the accuracy figure, which the caption says).

Times are medians over a configuration's repeats, with their interquartile range over
the repeats as the spread (``step_us_iqr``, ``compute_ms_iqr``; none for a single run).
The budget a controller needs is its compute per simulated second and its worst tick, so
the Pareto front sets accuracy against compute per simulated second; a point of the front
whose cost interval (median +- IQR/2) overlaps that of a point at least as accurate is on
it by timing noise alone, and drawn and listed so.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from zmpbench.report import plots
from zmpbench.report.blocks import Block, Table, Text
from zmpbench.report.construction import by_construction
from zmpbench.report.context import SectionContext
from zmpbench.report.spec import ReportSpec
from zmpbench.report.tables import (
    DIVERGED_M,
    MM,
    aggregate,
    aggregate_shown,
    labels,
    ok_rows,
    over_scenarios,
    pareto_front,
    within_noise,
)


def _with_spread(rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` with every spread and per-second column present (NaN where the results
    predate them): compute per simulated second, and its IQR, [ms/s]."""
    out = rows.copy()
    duration = out["n_samples"].astype(float) * out["dt_s"]
    for column in ("compute_ms_per_s", "compute_ms_iqr", "step_us_iqr", "repeats"):
        if column not in out:
            out[column] = np.nan
    out["compute_ms_per_s"] = out["compute_ms_per_s"].fillna(out["compute_ms"] / duration)
    out["compute_iqr_per_s"] = out["compute_ms_iqr"] / duration
    return out


def build(rows: pd.DataFrame, ctx: SectionContext, spec: ReportSpec) -> list[Block]:
    ok = _with_spread(ok_rows(rows))
    closed = ok[ok["loop"].fillna("open") != "open"] if "loop" in ok else ok.iloc[:0]
    ok = ok.drop(closed.index)
    if ok.empty:
        return [Text("No completed runs.")]
    n_sc = ok["scenario"].nunique()
    repeats = ok["repeats"].dropna()
    how = (
        f"each configuration run {int(repeats.min())} times, times the median over the "
        "repeats with their interquartile range (IQR)"
        if len(repeats) and repeats.min() > 1
        else "each configuration run once: no spread measured"
    )
    online = ok[ok["step_us_median"].notna()]
    ticks = aggregate(
        online,
        ["generator", "preview_s"],
        {"step_us_median": "median", "step_us_p99": "p99", "step_us_iqr": "iqr"},
    )
    plots.ticks_against_preview(
        ticks,
        ctx.figure_path("per-tick.png"),
        "Per-tick compute against preview (both axes per tick)",
    )
    out: list[Block] = [
        Text(f"Timing: {how}; over scenarios, times are the {over_scenarios(n_sc)}."),
        ctx.figure(
            "per-tick.png",
            "Per-tick compute per generator against preview (median solid"
            + (", with the IQR over repeats as error bars" if "repeats" in how else "")
            + ", p99 dotted; log scale)",
        ),
    ]
    table = aggregate_shown(
        ok,
        ["generator", "preview_s"],
        {
            "step_us_median": "tick_median_us",
            "step_us_iqr": "tick_median_iqr_us",
            "step_us_p99": "tick_p99_us",
            "step_us_max": "tick_max_us",
            "setup_ms": "setup_ms",
            "compute_ms_per_s": "compute_ms_per_s",
            "compute_iqr_per_s": "compute_iqr_ms_per_s",
            "com_max_m": "com_max_mm",
        },
    )
    out.append(
        Table(
            f"Compute per generator and preview ({over_scenarios(n_sc)}; CoM error: worst "
            "scenario); compute per simulated second includes set-up.",
            table,
        )
    )
    return (
        out
        + closed_loop_blocks(closed, ok)
        + _pareto_blocks(ok, ctx, spec, n_sc)
        + wall_time_blocks(ctx)
    )


def closed_loop_cost(closed: pd.DataFrame, opened: pd.DataFrame) -> pd.DataFrame:
    """Per generator and loop mode of the closed-loop rows, medians over the scenarios
    [us]: the loop's own time per tick (plant, projection, and the stabilizer's law or
    the measured state and the answer's checks: ``plant_us_median``), the generator's per
    tick (``step_us_median``: in stabilizer mode its open-loop pattern's; in feedback mode
    its call on the measured state) beside the same generator's open-loop per tick at the
    same preview, and what the closed loop adds per tick over the open-loop run
    (``added_us_mean``: in stabilizer mode the loop's whole time, set-up and series
    included; in feedback mode the driver's time outside the generator's calls less an
    open-loop run's of the same generator made right after it)."""
    columns = {"loop_us": ("plant_us_median", "median")}
    columns["generator_us"] = ("step_us_median", "median")
    if "added_us_mean" in closed:
        columns["added_us"] = ("added_us_mean", "median")
    cost = closed.groupby(["generator", "loop", "preview_s"], dropna=False).agg(**columns)
    base = opened.groupby(["generator", "preview_s"], dropna=False)["step_us_median"].median()
    cost = cost.reset_index()
    keys = list(zip(cost["generator"], cost["preview_s"], strict=True))
    after = cost.columns.get_loc("generator_us") + 1  # beside the generator's per tick
    cost.insert(after, "open_loop_us", [base.get(key, np.nan) for key in keys])
    return cost.rename(
        columns={
            "loop_us": "loop per tick [us]",
            "generator_us": "generator per tick [us]",
            "open_loop_us": "open loop per tick [us]",
            "added_us": "added per tick [us]",
        }
    )


def closed_loop_blocks(closed: pd.DataFrame, opened: pd.DataFrame) -> list[Block]:
    """The closed loop's cost per tick over the open-loop run (:func:`closed_loop_cost`)."""
    if closed.empty or closed["plant_us_median"].isna().all():
        return []
    cost = closed_loop_cost(closed, opened)
    loop_us = cost["loop per tick [us]"].dropna()
    added = (
        cost.dropna(subset=["added per tick [us]"]) if "added per tick [us]" in cost else cost[:0]
    )
    text = (
        f"The loop's own time is {loop_us.min():.2g} to {loop_us.max():.2g} us per tick: the "
        "plant's exact integration, the projection of the command onto the support polygon "
        "and, in stabilizer mode, the DCM law (in feedback mode the measured state handed "
        "to the generator and its answer checked), timed without the generator's call."
    )
    if len(added):
        parts = ", ".join(
            f"{r['added per tick [us]']:.2g} us ({r['generator']}, {r['loop']})"
            for _, r in added.iterrows()
        )
        text += (
            f" Over the open-loop run of the same generator, the closed loop adds {parts}: "
            "in stabilizer mode the loop's whole time per tick (its pattern is the open-loop "
            "run): its unsaturated runs of ticks solved at once, the others stepped one by "
            "one, and the series written at the end; in feedback mode the time per tick "
            "outside the generator's calls less that of an open-loop run of the same "
            "generator right after it (whose runner "
            "also cuts each tick's window and inputs and checks and stores each answer), "
            "medians over the repeats."
        )
    return [
        Table(
            "Closed loop: the loop's own time per tick (plant, projection, stabilizer) beside "
            "the generator's, the same generator's per tick in open loop, and the time per "
            "tick the closed loop adds over that open-loop run; medians over the scenarios.",
            cost.round(3),
        ),
        Text(text),
    ]


def wall_time_blocks(ctx: SectionContext) -> list[Block]:
    """How long each experiment took in the runs that measured the report's rows
    (:func:`wall_times`), and the total."""
    if ctx.results is None or "wall_ms" not in ctx.results:
        return []
    table = wall_times(ctx.results)
    copies = copied_rows(ctx.results)
    total = table.iloc[-1]
    if not total["timed runs"]:  # rows measured before wall times were recorded
        return []
    out: list[Block] = [
        Table(
            "Wall time per experiment in the runs that measured this report: each run's "
            "wall time from its process's start to its row back (start-up, the run, its "
            "repeats and metrics), summed, and divided by the runs that ran at once beside "
            "it (its share of the elapsed time); largest share first"
            + (
                ". (own core): runs that measure time, one at a time on a core of their own "
                "while the others ran on the other cores (docs/experiments.md#timed-runs)."
                if table["at once"].str.contains("own core").any()
                else "."
            ),
            table,
        ),
    ]
    untimed = int(total["runs"] - total["timed runs"])
    out.append(
        Text(
            f"{int(total['runs'])} runs took {total['wall time, summed [s]']:.0f} s of wall "
            f"time in their processes, about {total['share of the run [s]']:.0f} s of "
            "elapsed time at the runs at once they had; a run's start-up before its first "
            "run and the extracts and report after the last are not included"
            + (f"; {untimed} rows do not record their wall time." if untimed else ".")
            + (
                f" {len(copies)} rows are copies of an identical run in another experiment "
                f"(`measured_in`: {', '.join(sorted(copies.unique()))}), counted there."
                if len(copies)
                else ""
            )
        )
    )
    return out


def copied_rows(rows: pd.DataFrame) -> pd.Series:
    """Of ``rows``, the experiment that measured each row copied from its identical run in
    another experiment (``measured_in``; :func:`zmpbench.campaign.share_work`)."""
    if "measured_in" not in rows:
        return pd.Series(dtype=object)
    return rows["measured_in"].dropna()


def _pareto_blocks(
    ok: pd.DataFrame, ctx: SectionContext, spec: ReportSpec, n_sc: int
) -> list[Block]:
    """Accuracy against compute per simulated second over every configuration, its
    Pareto front, and the front's points not resolved from another by the noise."""
    per_run = ok[~by_construction(ok, "com_max_m")]
    per_run = per_run.assign(label=labels(per_run))
    agg = aggregate(
        per_run,
        "label",
        {
            "compute_ms_per_s": "compute_ms_per_s",
            "compute_iqr_per_s": "compute_iqr_per_s",
            "com_max_m": "com_max_m",
            "step_us_max": "step_us_max",
        },
    )
    agg["generator"] = per_run.groupby("label")["generator"].first()
    agg = agg[agg["com_max_m"] > 0]  # a zero error has no place on a log axis
    diverged = agg[agg["com_max_m"] > DIVERGED_M]
    agg = agg[agg["com_max_m"] <= DIVERGED_M]
    cost = agg["compute_ms_per_s"].to_numpy()
    spread = agg["compute_iqr_per_s"].to_numpy()
    error = agg["com_max_m"].to_numpy()
    front = pareto_front(cost, error)
    noise = within_noise(cost, spread, error, front)
    names = agg.index.to_numpy()
    agg["unresolved"] = False
    agg.loc[names[[i for i in front if noise[i]]], "unresolved"] = True
    pts = agg.iloc[front].sort_values("compute_ms_per_s")
    plots.accuracy_against_compute(agg, pts, ctx.figure_path("pareto.png"))
    out: list[Block] = [
        ctx.figure(
            "pareto.png",
            "Accuracy against compute per simulated second, every configuration, each point "
            "named by its preview parameter (error bars: IQR over repeats); the dashed line "
            "joins the Pareto-optimal ones, hollow where "
            f"the point is within the noise of one at least as accurate ({spec.baseline}, "
            "whose CoM error is zero by construction, is not drawn)",
        )
    ]
    if len(diverged):
        listed = ", ".join(f"`{c}`" for c in diverged.index)
        out.append(
            Text(
                f"Left out of the figure and the front because their CoM ends more "
                f"than {DIVERGED_M:g} m off (they diverge): {listed}."
            )
        )
    front_table = pd.DataFrame(
        {
            "configuration": pts.index,
            "compute [ms per simulated s]": pts["compute_ms_per_s"].to_numpy(),
            "IQR [ms/s]": pts["compute_iqr_per_s"].to_numpy(),
            "worst tick [us]": pts["step_us_max"].to_numpy(),
            "CoM error [mm]": pts["com_max_m"].to_numpy() * MM,
            "within the noise of": [
                ", ".join(names[j] for j in noise[agg.index.get_loc(c)]) for c in pts.index
            ],
        }
    )
    out.append(
        Table(
            "The Pareto front: no other configuration is both cheaper per simulated second "
            f"and more accurate (compute: {over_scenarios(n_sc)}; CoM error: worst "
            "scenario). A configuration listed as within the noise of another is not "
            "resolved from it by these measurements.",
            front_table,
        )
    )
    unresolved = int(pts["unresolved"].sum())
    out.append(
        Text(
            f"{unresolved} of the front's {len(pts)} configurations "
            f"{'is' if unresolved == 1 else 'are'} within the timing noise of one at least "
            "as accurate"
            + (": their place on the front is not established." if unresolved else ".")
        )
    )
    return out


#: the title of :func:`wall_times`' last line
ALL_EXPERIMENTS = "all experiments"


def wall_times(rows: pd.DataFrame) -> pd.DataFrame:
    """Wall time per experiment in the runs that measured ``rows`` (those that measured
    something: skipped rows ran nothing), from each row's ``wall_ms`` (its process start to
    its row back in the parent: start-up, the run, its repeats, metrics) and ``slots`` (how
    many runs ran at once in its batch; ``own_core``: a timed run on a core of its own
    beside them). One line per experiment, the largest share
    first, and a total line :data:`ALL_EXPERIMENTS`: runs, how many ran at once,
    the runs' wall time summed [s], that sum divided by the runs at once (the experiment's
    share of the run's elapsed time) [s] and the longest run [s]. Rows that predate the
    columns count as runs without a time; a row copied from another experiment's run
    (:func:`copied_rows`) is no run of its own."""
    rows = rows[rows["status"] != "skipped"] if "status" in rows else rows
    if "measured_in" in rows:
        rows = rows[rows["measured_in"].isna()]
    wall_s = pd.to_numeric(rows.get("wall_ms"), errors="coerce") / 1e3
    slots = pd.to_numeric(rows.get("slots"), errors="coerce")
    own = rows["own_core"].fillna(False).astype(bool) if "own_core" in rows else False
    frame = pd.DataFrame(
        {"experiment": rows["experiment"], "wall_s": wall_s, "slots": slots, "own": own}
    )
    frame["share_s"] = frame["wall_s"] / frame["slots"].fillna(1)
    share = frame.groupby("experiment")["share_s"].sum()
    names = sorted(share.index, key=lambda n: (-share[n], n))
    lines = []
    for name, part in [(n, frame[frame["experiment"] == n]) for n in names] + [
        (ALL_EXPERIMENTS, frame)
    ]:
        timed = part["wall_s"].notna()
        at_once = sorted({int(s) for s in part["slots"].dropna()})
        if name != ALL_EXPERIMENTS and part["own"].any():  # timed: on a core of their own
            at_once = [f"{a} (own core)" if a > 1 else a for a in at_once]
        lines.append(
            {
                "experiment": name,
                "runs": len(part),
                "timed runs": int(timed.sum()),
                "at once": ", ".join(map(str, at_once)) if at_once else "",
                "wall time, summed [s]": part["wall_s"].sum() if timed.any() else np.nan,
                "share of the run [s]": part["share_s"].sum() if timed.any() else np.nan,
                "longest run [s]": part["wall_s"].max() if timed.any() else np.nan,
            }
        )
    return pd.DataFrame(lines)
