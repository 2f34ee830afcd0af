"""Parts of the whole-body section (:mod:`zmpbench.report.sections.multibody`): the
model gap against the walk (the baseline's runs on plan files: stride and single-support
time, read from the plans) and against the swing clearance of the whole-body evaluation,
the two-stage correction's gain, its gain when designed at another swing clearance than
it is executed with, and on stepped walks the baseline's multibody error beside the
correction's. Every number is computed from the rows."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from zmpbench.errors import ZmpBenchError
from zmpbench.report import plots
from zmpbench.report.blocks import Block, Table, Text
from zmpbench.report.context import SectionContext
from zmpbench.report.spec import ReportSpec
from zmpbench.report.tables import (
    MM,
    base_name,
    convention_of,
    fmt_mm,
    scenario_floor_m,
    swing_clearance_of,
)
from zmpbench.robots.swing import CLEARANCE_M
from zmpbench.scenarios import get_scenario

#: the walk's settings the gap is swept against: table column -> (name in prose, unit)
SWEPT = {
    "stride [m]": ("stride", "m"),
    "single support [s]": ("single support", "s"),
    "clearance [m]": ("swing clearance", "m"),
}
#: a setting whose sweep moves the gap by less than this fraction of what the least of
#: the others' moves it "barely matters" next to them
BARELY = 0.25


def gap_sweep(rows: pd.DataFrame, ctx: SectionContext, baseline: str) -> list[Block]:
    """The baseline pattern's gap against the walk's stride and single-support time (read
    from the plans of straight walks) and against the swing clearance of the whole-body
    evaluation, each swept with the other two at the default point; a table, a sentence
    and a figure."""
    lines = []
    clearance = swing_clearance_of(rows)
    for i, row in rows[rows["scenario"].map(convention_of) == "ramped"].iterrows():
        walk = walk_of(row["scenario"])
        if walk is None:
            continue
        lines.append({"scenario": base_name(row["scenario"]), **walk,
                      "clearance [m]": clearance.loc[i],
                      "gap max [mm]": row["zmp_model_gap_max_m"] * MM,
                      "multibody ZMP max [mm]": row["zmp_multibody_max_m"] * MM})  # fmt: skip
    table = pd.DataFrame(lines)
    if len(table) < 2 or table[list(SWEPT)].nunique().max() < 2:
        return []
    table = table.sort_values(["single support [s]", "stride [m]", "clearance [m]"])
    table = table.reset_index(drop=True)
    default = default_point(table)
    parts, moves = [], {}
    for key, (name, unit) in SWEPT.items():
        line = sweep_line(table, key, default)
        if len(line) < 2:
            continue
        values = " / ".join(f"{v:g}" for v in line[key])
        gaps = " / ".join(f"{v:.3g}" for v in line["gap max [mm]"])
        parts.append(f"{name} {values} {unit}: {gaps} mm")
        moves[key] = float(np.ptp(line["gap max [mm]"]))
    filename = "gap-sweep.png"
    plots.gap_sweep(table, ctx.figure_path(filename), default)
    held = ", ".join(f"{SWEPT[k][0]} {v:g} {SWEPT[k][1]}" for k, v in default.items())
    return [
        Table(
            f"The gap against the walk and the swing clearance: `{baseline}` on straight "
            f"ramped walks (each swept with the others at the default point: {held}).",
            table,
        ),
        Text(_gap_sentence(parts, moves, table, default)),
        ctx.figure(filename, "Gap between the multibody and the cart-table ZMP of "
                   f"`{baseline}` against stride, single-support time and swing clearance "
                   "(straight ramped walks; the default point marked)."),
    ]  # fmt: skip


def default_point(table: pd.DataFrame) -> dict[str, float]:
    """The point every sweep passes through: the most common stride and single-support
    time of the walks, and the default swing clearance."""
    point = {key: float(table[key].mode().iloc[0]) for key in SWEPT}
    point["clearance [m]"] = CLEARANCE_M
    return point


def sweep_line(table: pd.DataFrame, key: str, default: dict[str, float]) -> pd.DataFrame:
    """The rows of ``table`` where every swept setting but ``key`` is at ``default``,
    sorted by ``key``."""
    held = np.ones(len(table), dtype=bool)
    for other, value in default.items():
        if other != key:
            held &= np.isclose(table[other], value)
    return table[held].sort_values(key)


def _gap_sentence(
    parts: list[str], moves: dict[str, float], table: pd.DataFrame, default: dict[str, float]
) -> str:
    """How the gap varies with each swept setting, and whether the clearance matters next
    to the walk's stride and timing (:data:`BARELY`), from the numbers of ``table``."""
    text = "The gap against each setting, the others at the default point: " + "; ".join(parts)
    key = "clearance [m]"
    walk = {k: v for k, v in moves.items() if k != key}
    if key not in moves or not walk:
        return text + "."
    line = sweep_line(table, key, default)
    at = line[np.isclose(line[key], CLEARANCE_M)]["gap max [mm]"]
    share = f" ({moves[key] / at.iloc[0]:.0%} of its {at.iloc[0]:.3g} mm at the default)"
    others = " and ".join(f"{moves[k]:.3g} mm over the {SWEPT[k][0]} swept" for k in walk)
    ways = []
    for k in walk:
        ends = sweep_line(table, k, default)["gap max [mm]"]
        ways.append(f"{'grows' if ends.iloc[-1] > ends.iloc[0] else 'falls'} with the "
                    f"{SWEPT[k][0]}")  # fmt: skip
    least = min(walk.values())
    if moves[key] < BARELY * least:
        verdict = (
            "The clearance barely matters: the gap follows the swing foot's horizontal "
            f"motion (it {' and '.join(ways)}), not the height the foot is lifted to"
        )
    elif moves[key] < least:
        verdict = "The clearance matters, less than the walk's stride and timing"
    else:
        verdict = "The clearance matters as much as the walk's stride or timing"
    return text + (
        f". Over {line[key].min() * 100:g} to {line[key].max() * 100:g} cm the swing "
        f"clearance moves the gap by {moves[key]:.3g} mm{share if len(at) else ''}, against "
        f"{others}. {verdict}."
    )


def walk_of(scenario: str) -> dict[str, float] | None:
    """Stride [m] (median distance between consecutive landings) and single-support time
    [s] (median) of a straight walk's plan; None for any other walk or without a plan."""
    try:
        plan = get_scenario(scenario).plan
    except ZmpBenchError:
        return None
    if plan is None or len(plan.steps) < 3:
        return None
    feet = [plan.left if plan.first_swing == "right" else plan.right]
    feet += [s.foot for s in plan.steps]
    xy = np.array([[f.x, f.y] for f in feet])
    turns = np.array([s.foot.yaw for s in plan.steps])
    if np.ptp(np.abs(xy[:, 1])) > 1e-9 or np.any(np.abs(turns) > 1e-9):
        return None  # not a straight walk
    strides = np.abs(np.diff(xy[:, 0]))
    strides = strides[strides > 1e-9]
    single = np.array([s.single_support_s for s in plan.steps])
    if np.ptp(strides) > 1e-9 or np.ptp(single) > 1e-9:
        return None  # not one stride and one timing throughout
    return {
        "stride [m]": float(np.median(strides)),
        "single support [s]": float(np.median([s.single_support_s for s in plan.steps])),
    }


def two_stage(ok: pd.DataFrame, spec: ReportSpec) -> list[Block]:
    sub = ok[ok["generator"] == spec.subject].set_index("scenario")
    comp = ok[(ok["generator"] == spec.compensated) & (ok["params"] == "{}")]
    comp = comp.set_index("scenario")
    both = sub.index.intersection(comp.index)
    if both.empty:
        return []
    sub, comp = sub.loc[both], comp.loc[both]
    table = pd.DataFrame(
        {
            "scenario": both,
            f"{spec.subject} multibody max [mm]": sub["zmp_multibody_max_m"] * MM,
            f"{spec.compensated} multibody max [mm]": comp["zmp_multibody_max_m"] * MM,
            f"{spec.subject} multibody RMS [mm]": sub["zmp_multibody_rms_m"] * MM,
            f"{spec.compensated} multibody RMS [mm]": comp["zmp_multibody_rms_m"] * MM,
            "RMS gain": sub["zmp_multibody_rms_m"] / comp["zmp_multibody_rms_m"],
            "max gain": sub["zmp_multibody_max_m"] / comp["zmp_multibody_max_m"],
            f"{spec.compensated} cart-table max [mm]": comp["zmp_realized_max_m"] * MM,
        }
    ).reset_index(drop=True)
    rms, peak = table["RMS gain"], table["max gain"]
    text = (
        f"The second preview controller (`{spec.compensated}`) divides `{spec.subject}`'s "
        f"multibody ZMP error by {rms.min():.2g} to {rms.max():.2g} (RMS) and "
        f"{peak.min():.2g} to {peak.max():.2g} (max) over {len(table)} scenarios, on the "
        "model it was designed on (the same swing profile and IK): an upper bound of "
        "what it gains on the robot. Its cart-table ZMP error grows instead: it no longer "
        "follows the cart-table."
    )
    return [
        Table(
            f"Two-stage correction: `{spec.subject}` and `{spec.compensated}` on the robot "
            "(gain: ratio of the errors).",
            table,
        ),
        Text(text),
    ]


def design_mismatch(comp: pd.DataFrame, spec: ReportSpec) -> list[Block]:
    """The two-stage correction designed at another swing clearance than the one it is
    executed with, beside the matched design on the same scenarios."""
    clearance = comp["params"].map(
        lambda p: (
            json.loads(p).get("swing_height_m", CLEARANCE_M) if isinstance(p, str) else CLEARANCE_M
        )
    )
    matched = comp[np.isclose(clearance, CLEARANCE_M)].set_index("scenario")
    other = comp[~np.isclose(clearance, CLEARANCE_M)]
    parts = []
    for _, row in other.iterrows():
        if row["scenario"] not in matched.index:
            continue
        design = json.loads(row["params"])["swing_height_m"]
        parts.append(
            f"`{row['scenario']}`: {fmt_mm(row['zmp_multibody_max_m'])} max, "
            f"{fmt_mm(row['zmp_multibody_rms_m'])} RMS designed at {design * 100:g} cm, "
            f"against {fmt_mm(matched.loc[row['scenario'], 'zmp_multibody_max_m'])} and "
            f"{fmt_mm(matched.loc[row['scenario'], 'zmp_multibody_rms_m'])} matched"
        )
    if not parts:
        return []
    return [
        Text(
            f"Designed on a model that is not the robot's: `{spec.compensated}` designed "
            f"with another swing clearance than the {CLEARANCE_M * 100:g} cm it is executed "
            "with gives " + "; ".join(parts) + "."
        )
    ]


def stepped(ok: pd.DataFrame, spec: ReportSpec) -> list[Block]:
    """On stepped walks: the baseline's multibody error beside the two-stage correction's,
    and the subject's cart-table error beside the jerk-model floor."""
    baseline = spec.baseline
    sel = ok[ok["scenario"].map(convention_of) == "stepped"]
    base = sel[sel["generator"] == baseline]
    comp = sel[(sel["generator"] == spec.compensated) & (sel["params"] == "{}")]
    sub = sel[sel["generator"] == spec.subject]
    if base.empty or comp.empty or sub.empty:
        return []
    floor = max(scenario_floor_m(s, float(sel["dt_s"].iloc[0])) for s in sel["scenario"].unique())
    return [
        Text(
            f"On stepped walks the correction's residual is not the jump itself: "
            f"`{baseline}`, whose CoM follows the jumps as closely as the jerk model allows, "
            f"reaches {fmt_mm(base['zmp_multibody_max_m'].max())} multibody ZMP error (max "
            f"over the stepped scenarios) against {fmt_mm(comp['zmp_multibody_max_m'].max())} "
            f"for `{spec.compensated}`. The residual is the preview servo's own response to "
            f"the jump, which the correction starts from: `{spec.subject}`'s cart-table "
            f"error there is {fmt_mm(sub['zmp_realized_max_m'].max())} against a jerk-model "
            f"floor of {fmt_mm(floor)}."
        )
    ]
