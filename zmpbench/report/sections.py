"""The report sections, one builder per experiment kind.

Every sentence of prose is computed from the results it describes.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from zmpbench.bench import load_trajectory
from zmpbench.report import SectionContext, builder, plots
from zmpbench.scenarios import get_scenario

MM = 1e3


def fmt_mm(value: float) -> str:
    if value is None or not np.isfinite(value):
        return "n/a"
    return f"{value * MM:.3g} mm"


def convention_of(scenario: str) -> str:
    return scenario.rsplit(":", 1)[-1]


def base_name(scenario: str) -> str:
    return scenario.rsplit(":", 1)[0]


def label(row: pd.Series) -> str:
    """Generator id with its non-default parameters, e.g. 'kajita-preview (preview_samples=160)'."""
    params = json.loads(row["params"]) if isinstance(row["params"], str) else {}
    if not params:
        return str(row["generator"])
    inner = ", ".join(f"{k}={v}" for k, v in params.items())
    return f"{row['generator']} ({inner})"


ERROR_COLUMNS = {
    "zmp_max_m": "model ZMP max [mm]",
    "zmp_realized_max_m": "realized ZMP max [mm]",
    "zmp_claimed_max_m": "claimed ZMP max [mm]",
    "com_max_m": "CoM vs exact max [mm]",
    "consistency_max_m": "consistency gap [mm]",
    "support_violation_max_m": "support violation [mm]",
}
TIME_COLUMNS = {
    "preview_s": "preview [s]",
    "setup_ms": "setup [ms]",
    "step_us_median": "tick median [us]",
    "step_us_p99": "tick p99 [us]",
}


def summary_table(rows: pd.DataFrame, errors: dict[str, str] = ERROR_COLUMNS) -> pd.DataFrame:
    """One line per run: errors in mm and timing, labelled by generator and parameters."""
    ok = rows[rows["status"] == "ok"]
    table = pd.DataFrame({"generator": [label(r) for _, r in ok.iterrows()]}, index=ok.index)
    for column, name in errors.items():
        table[name] = ok[column] * MM
    for column, name in TIME_COLUMNS.items():
        table[name] = ok[column]
    return table


def to_md(frame: pd.DataFrame) -> str:
    return frame.to_markdown(index=False, floatfmt=".3g")


def saved_runs(rows: pd.DataFrame, ctx: SectionContext) -> list[tuple[str, dict]]:
    """Saved trajectories of the given rows that exist on disk, labelled."""
    out = []
    for _, row in rows.iterrows():
        name = row.get("trajectory_file")
        if isinstance(name, str) and ctx.trajectory_path(name).exists():
            out.append((label(row), load_trajectory(ctx.trajectory_path(name))))
    return out


@builder("default")
def default_section(rows: pd.DataFrame, ctx: SectionContext) -> str:
    parts = []
    for scenario, group in rows.groupby("scenario", sort=False):
        parts += [
            f"Errors and compute per run on `{scenario}`.",
            "",
            to_md(summary_table(group)),
            "",
        ]
    return "\n".join(parts)


@builder("overview")
def overview_section(rows: pd.DataFrame, ctx: SectionContext) -> str:
    ok = rows[rows["status"] == "ok"]
    parts = []
    for convention in ("ramped", "stepped"):
        sel = ok[ok["scenario"].map(convention_of) == convention]
        if sel.empty:
            continue
        worst = sel.groupby("generator").agg(
            {
                **{c: "max" for c in ERROR_COLUMNS},
                "preview_s": "max",
                "setup_ms": "median",
                "step_us_median": "median",
                "step_us_p99": "median",
            }
        )
        table = pd.DataFrame(index=worst.index)
        for column, name in ERROR_COLUMNS.items():
            table[name] = worst[column] * MM
        for column, name in TIME_COLUMNS.items():
            table[name] = worst[column]
        n_sc = sel["scenario"].nunique()
        parts += [
            f"Worst case over the {n_sc} {convention} scenarios, per generator at its "
            "default parameters (timing: median over scenarios).",
            "",
            table.reset_index().to_markdown(index=False, floatfmt=".3g"),
            "",
        ]
        causal = worst.drop(index="exact", errors="ignore")
        if not causal.empty:
            best_zmp = causal["zmp_realized_max_m"].idxmin()
            best_com = causal["com_max_m"].idxmin()
            parts += [
                f"On {convention} references the smallest realized ZMP error among the "
                f"finite-preview generators is {best_zmp}'s "
                f"({fmt_mm(causal.loc[best_zmp, 'zmp_realized_max_m'])}) and the smallest "
                f"CoM error against `exact` is {best_com}'s "
                f"({fmt_mm(causal.loc[best_com, 'com_max_m'])}).",
                "",
            ]
        pivot = (
            sel.assign(scenario=sel["scenario"].map(base_name)).pivot_table(
                index="generator", columns="scenario", values="com_max_m"
            )
            * MM
        )
        parts += [
            f"CoM error against `exact`, max [mm], per {convention} scenario.",
            "",
            pivot.reset_index().to_markdown(index=False, floatfmt=".3g"),
            "",
        ]
    for scenario in ok["scenario"].unique():
        runs = saved_runs(ok[ok["scenario"] == scenario], ctx)
        if not runs:
            continue
        stem = scenario.replace(":", "-")
        plots.trajectories_against_time(
            runs, ctx.figure_path(f"{stem}-time.png"), f"{scenario}: ZMP and CoM against time"
        )
        plots.top_view(
            get_scenario(scenario),
            runs,
            ctx.figure_path(f"{stem}-top.png"),
            f"{scenario}: footprints, reference ZMP and CoM paths",
        )
        parts += [
            ctx.link(f"{stem}-time.png", f"{scenario}: ZMP and CoM against time"),
            ctx.link(f"{stem}-top.png", f"{scenario}: top view"),
        ]
    return "\n".join(parts)
