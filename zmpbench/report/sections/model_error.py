"""Model error: generators set up with a wrong CoM height, measured on the true model.

Each row's design height (``design_com_height_m``) over its true height (``com_height_m``)
is its scale. Per reference convention: the realized ZMP error, the support violation and,
where the rows have them, the multibody ZMP error against the scale, one line per
generator; and how much each error grows from the true model to the worst scale. The
closed-loop rows (``loop`` other than open: the plant's CoM height set by the scenario's
``height:H``, the generators designed at the true one) get their own table per convention:
per generator and loop mode, at each plant height ratio, whether the plant survived, its
realized ZMP error and its CoM's largest deviation from the same loop on the true plant.
Every number is computed from the rows.
"""

from __future__ import annotations

import pandas as pd

from zmpbench.plans import CONVENTIONS
from zmpbench.report import plots
from zmpbench.report.blocks import Block, Table, Text
from zmpbench.report.context import SectionContext
from zmpbench.report.spec import ReportSpec
from zmpbench.report.tables import MM, aggregate, convention_of, fmt_mm, ok_rows
from zmpbench.scenarios import scenario_disturbances

#: the errors drawn against the scale: results column -> title
ERRORS = {
    "zmp_realized_max_m": "realized ZMP max [mm]",
    "support_violation_max_m": "support violation [mm]",
    "zmp_multibody_max_m": "multibody ZMP max [mm]",
}


#: the closed-loop columns shown per plant height: results column -> title
CLOSED = {
    "survived": "survived",
    "zmp_realized_max_m": "realized ZMP max [mm]",
    "com_deviation_max_m": "CoM deviation max [mm]",
}


def with_scale(rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` with ``scale``: design over true CoM height, rounded to 1e-6."""
    return rows.assign(scale=(rows["design_com_height_m"] / rows["com_height_m"]).round(6))


def growth(worst: pd.DataFrame, column: str) -> pd.Series:
    """Per generator (the index level 0 of ``worst``, indexed by generator and scale): the
    largest error over the scales divided by the error at scale 1 (NaN without one)."""
    table = worst[column].unstack("scale")
    if 1.0 not in table.columns:
        return pd.Series(float("nan"), index=table.index)
    return table.max(axis=1) / table[1.0]


def with_plant_scale(rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` with ``plant_scale``: the plant's CoM height (the scenario's ``height:H``,
    else the model's) over the height the generators are designed at, rounded to 1e-3."""
    height = rows["scenario"].map(lambda s: scenario_disturbances(s).height_m).astype(float)
    height = height.fillna(rows["com_height_m"])
    return rows.assign(plant_scale=(height / rows["design_com_height_m"]).round(3))


def closed_loop_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Per generator and loop mode (rows), at each plant height ratio: whether every
    scenario's plant survived, and the worst realized ZMP error and CoM deviation [mm]
    over the scenarios (columns 'x0.9 survived', ...)."""
    rows = with_plant_scale(rows)
    parts = []
    for scale, sel in rows.groupby("plant_scale"):
        grouped = sel.groupby(["generator", "loop"])
        part = pd.DataFrame({"survived": grouped["survived"].agg(lambda v: bool(v.all()))})
        for column in ("zmp_realized_max_m", "com_deviation_max_m"):
            part[CLOSED[column]] = grouped[column].max() * MM
        part.columns = [f"x{scale:g} {c}" for c in part.columns]
        parts.append(part)
    return pd.concat(parts, axis=1).reset_index()


def build(rows: pd.DataFrame, ctx: SectionContext, spec: ReportSpec) -> list[Block]:
    ok = ok_rows(rows)
    if ok.empty or ok["design_com_height_m"].isna().all():
        return [Text("No model-error run completed here.")]
    closed = ok[ok["loop"].fillna("open") != "open"] if "loop" in ok else ok.iloc[:0]
    ok = with_scale(ok.drop(closed.index))
    out = _open_blocks(ok, ctx)
    for convention in CONVENTIONS:
        sel = closed[closed["scenario"].map(convention_of) == convention]
        if sel.empty:
            continue
        n_sc = sel["scenario"].map(lambda s: s.split("+")[0]).nunique()
        out.append(
            Table(
                f"Closed loop on {convention} references (worst of {n_sc} walk(s)): the plant's "
                "CoM height as a ratio of the height every generator and the stabilizer are "
                "designed at; survived, realized ZMP max [mm] (the applied ZMP against the "
                "reference) and the CoM's largest deviation [mm] from the same loop on the "
                "true plant.",
                closed_loop_table(sel).round(3),
            )
        )
        out.append(Text(_closed_prose(with_plant_scale(sel), convention)))
    return out


def _open_blocks(ok: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    """The open-loop part: errors against the design height ratio, per convention."""
    if ok.empty:
        return []
    errors = {c: t for c, t in ERRORS.items() if ok[c].notna().any()}
    out: list[Block] = []
    for convention in CONVENTIONS:
        sel = ok[ok["scenario"].map(convention_of) == convention]
        if sel.empty:
            continue
        worst = aggregate(sel, ["generator", "scale"], {c: c for c in errors})
        n_sc = sel["scenario"].nunique()
        for column, title in errors.items():
            pivot = (worst[column].unstack("scale") * MM).reset_index()
            pivot.columns = ["generator", *(f"x{s:g}" for s in pivot.columns[1:])]
            out.append(
                Table(
                    f"{title.replace(' [mm]', '')} [mm] on {convention} references "
                    f"(worst of {n_sc} scenario(s)) against the design CoM height, as a "
                    "ratio of the true one.",
                    pivot,
                )
            )
        out.append(Text(_prose(worst, convention, errors)))
        filename = f"model-error-{convention}.png"
        title = f"Errors against the design CoM height ratio ({convention} references)"
        plots.error_against(
            worst.reset_index(),
            "scale",
            [(c, t.replace("[mm]", "[m]")) for c, t in errors.items() if worst[c].max() > 0],
            ctx.figure_path(filename),
            title,
            "design CoM height / true CoM height",
        )
        out.append(ctx.figure(filename, title))
    return out


def _prose(worst: pd.DataFrame, convention: str, errors: dict[str, str]) -> str:
    realized = growth(worst, "zmp_realized_max_m").dropna()
    if realized.empty:
        return f"On {convention} references no run used the true model, so no growth is given."
    true = worst["zmp_realized_max_m"].xs(1.0, level="scale")
    most, least = realized.idxmax(), realized.idxmin()
    text = (
        f"On {convention} references a design height off by up to 10 % multiplies the "
        f"realized ZMP error by {realized.min():.2g} (`{least}`, from "
        f"{fmt_mm(true[least])}) to {realized.max():.2g} (`{most}`, from "
        f"{fmt_mm(true[most])})."
    )
    if "zmp_multibody_max_m" in errors:
        table = worst["zmp_multibody_max_m"].unstack("scale")
        moved = (table.max(axis=1) - table.min(axis=1)).max()
        best = table.idxmin(axis=1)
        common = best.mode().iloc[0]
        text += (
            f" On the robot the design height moves the multibody ZMP error by up to "
            f"{fmt_mm(moved)} over the scales; it is smallest at scale {common:g} for "
            f"{int((best == common).sum())} of {len(best)} generators."
        )
    return text


def _closed_prose(rows: pd.DataFrame, convention: str) -> str:
    """What the closed-loop rows of one convention say, from their numbers."""
    rows = rows[rows["plant_scale"] != 1.0]
    if rows.empty:
        return f"On {convention} references no closed-loop run had a plant of another height."
    lines = rows["generator"] + " (" + rows["loop"] + ")"
    fell = sorted(set(lines[~rows["survived"].astype(bool)]))
    scales = " and ".join(f"x{s:g}" for s in sorted(rows["plant_scale"].unique()))
    text = (
        f"On {convention} references every closed loop survives the plant at {scales} the "
        "design CoM height."
        if not fell
        else f"On {convention} references {', '.join(f'`{f}`' for f in fell)} fall(s) on a "
        "plant of another height."
    )
    standing = rows[rows["survived"].astype(bool)]
    for column, what in (
        ("zmp_realized_max_m", "realized ZMP error"),
        ("com_deviation_max_m", "CoM deviation from the true plant's loop"),
    ):
        values = standing[column].dropna()
        if values.empty:
            continue
        worst = standing.loc[values.idxmax()]
        best = standing.loc[values.idxmin()]
        text += (
            f" The {what} ranges from {fmt_mm(values.min())} (`{best.generator}`, "
            f"{best.loop}, x{best.plant_scale:g}) to {fmt_mm(values.max())} "
            f"(`{worst.generator}`, {worst.loop}, x{worst.plant_scale:g})."
        )
    modes = standing.pivot_table(
        index=["generator", "scenario"], columns="loop", values="zmp_realized_max_m"
    ).dropna()
    if {"stabilizer", "feedback"} <= set(modes.columns) and len(modes):
        smaller = int((modes["feedback"] < modes["stabilizer"]).sum())
        text += (
            f" Feedback gives a smaller realized ZMP error than the stabilizer in {smaller} of "
            f"{len(modes)} runs where a generator has both."
        )
    return text
