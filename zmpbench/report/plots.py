"""Every figure of the report (matplotlib, Agg backend): the summary figures here, the
figures of runs against time and the top view in :mod:`zmpbench.report.trajectory_plots`
(re-exported), what they share in :mod:`zmpbench.report.drawing`.

Each function draws data the sections have already computed (tables from
:mod:`zmpbench.report.tables`, saved trajectories) into a PNG file; none aggregates or
chooses what to compare.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from zmpbench.report import drawing  # noqa: E402
from zmpbench.report.blocks import Figure  # noqa: E402
from zmpbench.report.construction import measured_only, unmeasured_note  # noqa: E402
from zmpbench.report.context import SectionContext  # noqa: E402
from zmpbench.report.drawing import (  # noqa: E402, F401 (the sections read them here)
    AXIS_NAMES,
    FLOOR_LABEL,
    LOG,
    LOG_FLOOR_M,
    LOG_NOTE,
    save,
)
from zmpbench.report.trajectory_plots import (  # noqa: E402, F401 (runs against time, top view)
    decomposition,
    errors_against_time,
    run_figure,
    top_view,
    trajectories_against_time,
)


def error_against(
    frame: pd.DataFrame,
    x: str,
    ys: list[tuple[str, str]],
    path: Path,
    title: str,
    xlabel: str,
    group: str = "generator",
    logx: bool = False,
    limits: Mapping[str, Mapping[str, float]] | None = None,
) -> None:
    """One panel per (column, label) in ys: the column against x, one line per group
    (log scale, values below :data:`LOG_FLOOR_M` drawn at it).

    logx : x on a log scale too. limits : label -> {column: value} drawn as dashed
    horizontal lines (e.g. the limit of a sweep), in grey shades.
    """
    fig, axes = plt.subplots(1, len(ys), figsize=(4.6 * len(ys), 4), squeeze=False)
    for ax, (column, label) in zip(axes[0], ys, strict=True):
        for j, (name, values) in enumerate((limits or {}).items()):
            if np.isfinite(values.get(column, np.nan)):
                shade = str(0.2 + 0.5 * j / max(1, len(limits or {}) - 1))
                ax.axhline(max(values[column], LOG_FLOOR_M), color=shade, ls="--", lw=1, label=name)
        if logx:
            ax.set_xscale(LOG)
        for j, (name, rows) in enumerate(frame.groupby(group, sort=True)):
            rows = rows.sort_values(x)
            values = rows[column].to_numpy(dtype=float)
            if np.all(np.isnan(values)):
                continue
            ax.plot(
                rows[x],
                np.maximum(values, LOG_FLOOR_M),
                marker="o",
                ms=3,
                color=f"C{j}",
                label=name,
            )
            floored = values < LOG_FLOOR_M
            if floored.any():  # at the floor, not measured there: drawn as such
                ax.scatter(rows[x][floored], np.full(floored.sum(), LOG_FLOOR_M), marker="v",
                           s=30, facecolors="white", edgecolors=f"C{j}", zorder=3,
                           label=FLOOR_LABEL)  # fmt: skip
        ax.set_yscale(LOG)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both")
    entries: dict[str, Any] = {}  # one legend naming the lines of every panel
    for ax in axes[0]:
        for handle, name in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(name, handle)
    axes[0][0].legend(list(entries.values()), list(entries), fontsize=7)
    fig.suptitle(title)
    drawing.save(fig, path)


def error_figure(
    ctx: SectionContext,
    filename: str,
    frame: pd.DataFrame,
    x: str,
    ys: list[tuple[str, str]],
    title: str,
    xlabel: str,
    caption: str,
    **options: Any,
) -> Figure:
    """:func:`error_against` of the cells of ``frame`` that are measurements (those zero
    by construction left out), drawn into the section's folder as ``filename``; returns
    the block linking it, captioned ``caption`` with the log-scale note and what was
    left out. ``options`` go to :func:`error_against` (group, logx, limits)."""
    drawn, unmeasured = measured_only(frame, [column for column, _ in ys])
    error_against(drawn, x, ys, ctx.figure_path(filename), title, xlabel, **options)
    return ctx.figure(filename, f"{caption} {LOG_NOTE}." + unmeasured_note(unmeasured))


def against_effort(
    frame: pd.DataFrame, effort: str, ys: list[tuple[str, str]], path: Path, title: str
) -> None:
    """One panel per (column, label) in ys: the column against ``effort``, log-log, one
    line per generator through its runs sorted by effort, each point labelled with the
    row's ``weight`` (a generator with one run: a star).

    frame : columns ``generator``, ``weight``, ``effort`` and those of ys.
    """
    fig, axes = plt.subplots(1, len(ys), figsize=(6.2 * len(ys), 4.6), squeeze=False)
    for ax, (column, label) in zip(axes[0], ys, strict=True):
        for j, (name, rows) in enumerate(frame.groupby("generator", sort=True)):
            rows = rows.sort_values(effort)
            rows = rows[rows[column].notna()]
            if rows.empty:
                continue
            x = rows[effort].to_numpy(dtype=float)
            y = np.maximum(rows[column].to_numpy(dtype=float), LOG_FLOOR_M)
            style = "o-" if len(rows) > 1 else "*"
            weights = [str(w) for w in rows["weight"] if w]
            swept = f" ({weights[0]} .. {weights[-1]})" if len(weights) > 1 else ""
            ax.plot(x, y, style, ms=4 if len(rows) > 1 else 10, color=f"C{j}",
                    label=f"{name}{swept}")  # fmt: skip
            if len(weights) > 1:  # the sweep's two ends named, the rest by the legend
                for end, (xi, yi) in ((0, (x[0], y[0])), (-1, (x[-1], y[-1]))):
                    ax.annotate(str(rows["weight"].iloc[end]), (xi, yi), fontsize=6,
                                color=f"C{j}", xytext=(4, -4 if end else 4),
                                textcoords="offset points")  # fmt: skip
        ax.set_xscale(LOG)
        ax.set_yscale(LOG)
        ax.set_xlabel("CoM jerk RMS [m/s^3] (log)")
        ax.set_ylabel(f"{label} (log)")
        ax.grid(alpha=0.3, which="both")
    entries: dict[str, Any] = {}  # one legend naming the lines of every panel
    for ax in axes[0]:
        for handle, name in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(name, handle)
    axes[0][-1].legend(
        list(entries.values()), list(entries), fontsize=7, loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
    )  # fmt: skip
    fig.suptitle(f"Tracking against effort, {title} (each line one weight sweep, its ends named)")
    drawing.save(fig, path)


def ticks_against_preview(ticks: pd.DataFrame, path: Path, title: str) -> None:
    """Per-tick time [us] against preview [s], one colour per generator.

    ticks : indexed by (generator, preview_s), columns ``median`` (solid) and ``p99``
        (dotted) [us], and optionally ``iqr`` [us], the interquartile range of the
        median over repeats, drawn as error bars of that total length.
    """
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for j, (gen, group) in enumerate(ticks.groupby(level=0, sort=True)):
        g = group.droplevel(0)
        spread = g["iqr"].to_numpy(dtype=float) / 2 if "iqr" in g else None
        ax.errorbar(
            g.index,
            g["median"],
            yerr=None if spread is None or np.isnan(spread).all() else np.nan_to_num(spread),
            marker="o",
            ms=4,
            capsize=3,
            color=f"C{j}",
            label=f"{gen} median",
        )
        ax.plot(g.index, g["p99"], ls=":", color=f"C{j}", label=f"{gen} p99")
    ax.set_yscale(LOG)
    ax.set_xlabel("preview [s]")
    ax.set_ylabel("time per tick [us] (log)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title)
    drawing.save(fig, path)


def accuracy_against_compute(points: pd.DataFrame, front: pd.DataFrame, path: Path) -> None:
    """Each configuration's CoM error [m] against its compute per simulated second
    [ms/s], log-log, coloured by generator, with the Pareto front dashed.

    points, front : columns ``compute_ms_per_s``, ``com_max_m``, ``generator`` and
        optionally ``compute_iqr_per_s`` (error bars: the IQR over repeats) and
        ``unresolved`` (True: a front point within the noise of another, drawn hollow);
        ``front`` sorted by compute.
    """
    fig, ax = plt.subplots(figsize=(10, 5))
    for j, (gen, group) in enumerate(points.groupby("generator")):
        spread = group.get("compute_iqr_per_s")
        hollow = group.get("unresolved", pd.Series(False, index=group.index)).astype(bool)
        ax.errorbar(
            group["compute_ms_per_s"],
            group["com_max_m"],
            xerr=None if spread is None else np.nan_to_num(spread.to_numpy(dtype=float) / 2),
            fmt="none",
            ecolor=f"C{j}",
            elinewidth=0.8,
            capsize=2,
        )
        ax.scatter(
            group["compute_ms_per_s"][~hollow], group["com_max_m"][~hollow], color=f"C{j}",
            label=gen,
        )  # fmt: skip
        ax.scatter(
            group["compute_ms_per_s"][hollow], group["com_max_m"][hollow], facecolors="none",
            edgecolors=f"C{j}", linewidths=1.5,
            label=f"{gen} (within the noise)" if hollow.any() else "_nolegend_",
        )  # fmt: skip
        names = group["label"] if "label" in group else group.index.to_series()
        for x, y, name in zip(group["compute_ms_per_s"], group["com_max_m"], names, strict=True):
            # each point named by its configuration's parameters (the colour: generator)
            text = str(name).partition("(")[2].rstrip(")") or str(name)
            if text.count("=") == 1:  # one parameter: its value, the caption names it
                text = text.partition("=")[2]
            ax.annotate(text, (x, y), fontsize=5, xytext=(3, 3), textcoords="offset points",
                        color=f"C{j}")  # fmt: skip
    ax.plot(
        front["compute_ms_per_s"], front["com_max_m"], color="k", lw=1, ls="--",
        label="Pareto front (hollow: within the noise of a point at least as accurate)",
    )  # fmt: skip
    ax.set_xscale(LOG)
    ax.set_yscale(LOG)
    ax.set_xlabel("compute per simulated second [ms/s] (set-up + ticks, log)")
    ax.set_ylabel("CoM error vs exact, max [m] (log)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("Accuracy against compute")
    ax.xaxis.set_minor_formatter(plt.NullFormatter())
    drawing.save(fig, path)


def tick_spread(ticks: pd.DataFrame, path: Path, title: str) -> None:
    """Median, p99 and max per-tick time [us] of each row (one row per configuration).

    ticks : indexed by the configuration's name, columns ``tick_median_us``,
        ``tick_p99_us`` and ``tick_max_us``.
    """
    fig, ax = plt.subplots(figsize=(8, 4))
    y = np.arange(len(ticks))
    ax.scatter(ticks["tick_median_us"], y, label="median", zorder=3)
    ax.scatter(ticks["tick_p99_us"], y, marker="|", s=200, label="p99", zorder=3)
    ax.scatter(ticks["tick_max_us"], y, marker="x", label="max", zorder=3)
    ax.set_yticks(y, ticks.index.tolist())
    ax.set_xscale(LOG)
    ax.set_xlabel("time per tick [us] (log)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(title)
    drawing.save(fig, path)


def gap_sweep(table: pd.DataFrame, path: Path, default: dict[str, float] | None = None) -> None:
    """The gap between the multibody and the cart-table ZMP [mm] against each swept
    setting of the walk (stride [m], single-support time [s], swing clearance [m]: one
    panel each, the others held at ``default``, the most common values where not given),
    on a shared scale so the panels compare, the default point marked in every panel.

    table : columns ``gap max [mm]`` and those of the swept settings present
        (``stride [m]``, ``single support [s]``, ``clearance [m]``).
    """
    keys = [k for k in ("stride [m]", "single support [s]", "clearance [m]") if k in table]
    default = default or {k: float(table[k].mode().iloc[0]) for k in keys}
    fig, axes = plt.subplots(
        1, len(keys), figsize=(4.2 * len(keys), 3.8), squeeze=False, sharey=True
    )
    for ax, key in zip(axes[0], keys, strict=True):
        held = np.ones(len(table), dtype=bool)
        for other in keys:
            if other != key:
                held &= np.isclose(table[other], default[other])
        line = table[held].sort_values(key)
        at = line[np.isclose(line[key], default[key])]
        gap = line["gap max [mm]"]
        ax.plot(line[key], gap, "o-", color="C0", label="gap, max over the walk")
        ax.plot(at[key], at["gap max [mm]"], "*", color="C1", ms=16, mec="k", zorder=3,
                label="default point (every panel)")  # fmt: skip
        for x, y in zip(line[key], gap, strict=True):
            ax.annotate(f"{y:.0f}", (x, y), textcoords="offset points", xytext=(0, 8),
                        ha="center", fontsize=8)  # fmt: skip
        ax.set_xlabel(key)
        ax.margins(x=0.12)
        fixed = ", ".join(
            f"{o.split(' [')[0]} {default[o]:g} {o.split('[')[1].rstrip(']')}"
            for o in keys
            if o != key
        )
        ax.set_title(f"held: {fixed}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    axes[0][0].set_ylabel("multibody - cart-table ZMP [mm]")
    axes[0][0].set_ylim(0, 1.2 * float(table["gap max [mm]"].max()))
    fig.suptitle("Whole-body gap against the walk and the swing clearance (exact pattern, "
                 "straight ramped walks)")  # fmt: skip
    drawing.save(fig, path)
