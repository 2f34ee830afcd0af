"""The report sections, one builder per experiment kind; each returns a list of blocks.

Every sentence of prose is computed from the results it describes.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from zmpbench.bench import load_trajectory
from zmpbench.report import SectionContext, builder, plots
from zmpbench.report.blocks import Block, Table, Text
from zmpbench.scenarios import get_scenario, parse_scenario

MM = 1e3
LOG_NOTE = "(log scale; values below 1e-12 m are drawn at 1e-12 m)"


def fmt_mm(value: float) -> str:
    if value is None or not np.isfinite(value):
        return "n/a"
    return f"{value * MM:.3g} mm"


def convention_of(scenario: str) -> str:
    return parse_scenario(scenario).convention


def base_name(scenario: str) -> str:
    """The scenario id without its convention, e.g. 'replan-longer-v1@0.5'."""
    head, _, tail = scenario.partition(":")
    rest = tail.removeprefix(convention_of(scenario))
    return head + rest


def stem_of(scenario: str) -> str:
    """A file-name-safe form of a scenario id."""
    return "".join(c if c.isalnum() or c in "-." else "-" for c in scenario)


def label(row: pd.Series) -> str:
    """Generator id with its given parameters, e.g. 'kajita-preview (preview_samples=160)'."""
    params = json.loads(row["params"]) if isinstance(row["params"], str) else {}
    if not params:
        return str(row["generator"])
    inner = ", ".join(f"{k}={v}" for k, v in params.items())
    return f"{row['generator']} ({inner})"


def params_of(rows: pd.DataFrame) -> pd.DataFrame:
    """The JSON params column expanded into ``param_*`` columns (missing: NaN)."""
    expanded = pd.DataFrame([json.loads(p) for p in rows["params"]], index=rows.index)
    return rows.join(expanded.add_prefix("param_"))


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


def summary_table(rows: pd.DataFrame) -> pd.DataFrame:
    """One line per run: errors in mm and timing, labelled by generator and parameters."""
    table = pd.DataFrame({"generator": [label(r) for _, r in rows.iterrows()]}, index=rows.index)
    for column, name in ERROR_COLUMNS.items():
        table[name] = rows[column] * MM
    for column, name in TIME_COLUMNS.items():
        table[name] = rows[column]
    return table


def saved_runs(rows: pd.DataFrame, ctx: SectionContext) -> list[tuple[str, dict]]:
    """Saved trajectories of the given rows that exist on disk, labelled."""
    out = []
    for _, row in rows.iterrows():
        name = row.get("trajectory_file")
        if isinstance(name, str) and ctx.trajectory_path(name).exists():
            out.append((label(row), load_trajectory(ctx.trajectory_path(name))))
    return out


def trajectory_figures(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    """ZMP and CoM against time, and a top view, for every scenario with saved runs."""
    out: list[Block] = []
    for scenario in rows["scenario"].unique():
        runs = saved_runs(rows[rows["scenario"] == scenario], ctx)
        if not runs:
            continue
        stem = stem_of(scenario)
        plots.trajectories_against_time(
            runs, ctx.figure_path(f"{stem}-time.png"), f"{scenario}: ZMP and CoM against time"
        )
        plots.top_view(
            get_scenario(scenario),
            runs,
            ctx.figure_path(f"{stem}-top.png"),
            f"{scenario}: footprints, reference ZMP and CoM paths",
        )
        out += [
            ctx.figure(f"{stem}-time.png", f"{scenario}: ZMP and CoM against time"),
            ctx.figure(f"{stem}-top.png", f"{scenario}: top view"),
        ]
    return out


@builder("default")
def default_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = rows[rows["status"] == "ok"]
    return [
        Table(f"Errors and compute per run on `{scenario}`.", summary_table(group))
        for scenario, group in ok.groupby("scenario", sort=False)
    ]


# -- overview ---------------------------------------------------------------------------
@builder("overview")
def overview_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = rows[rows["status"] == "ok"]
    out: list[Block] = []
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
        out.append(
            Table(
                f"Worst case over the {n_sc} {convention} scenarios, per generator at "
                "its default parameters (timing: median over scenarios).",
                table.reset_index(),
            )
        )
        # offline generators read the whole reference: not a finite preview
        offline = (sel["preview_samples"] >= sel["n_samples"] - 1).groupby(sel["generator"]).any()
        causal = worst.drop(index=offline[offline].index)
        if not causal.empty:
            best_zmp = causal["zmp_realized_max_m"].idxmin()
            best_com = causal["com_max_m"].idxmin()
            out.append(
                Text(
                    f"On {convention} references the smallest realized ZMP error among the "
                    f"finite-preview generators is `{best_zmp}`'s "
                    f"({fmt_mm(causal.loc[best_zmp, 'zmp_realized_max_m'])}) and the smallest "
                    f"CoM error against `exact` is `{best_com}`'s "
                    f"({fmt_mm(causal.loc[best_com, 'com_max_m'])})."
                )
            )
        pivot = (
            sel.assign(scenario=sel["scenario"].map(base_name)).pivot_table(
                index="generator", columns="scenario", values="com_max_m"
            )
            * MM
        )
        out.append(
            Table(
                f"CoM error against `exact`, max [mm], per {convention} scenario.",
                pivot.reset_index(),
            )
        )
    return out + trajectory_figures(ok, ctx)


# -- the seed paper's replication -------------------------------------------------------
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


def plan_summary(scenario: str) -> str:
    ref = get_scenario(scenario)
    plan = ref.plan
    xs = [s.foot.x for s in plan.steps]
    stride = float(np.median(np.diff(xs[:-1]))) if len(xs) > 2 else float("nan")
    width = abs(plan.left.y - plan.right.y)
    step = plan.steps[0]
    return (
        f"`{scenario}`: {len(plan.steps)} steps, stride {stride:.3g} m, step width "
        f"{width:.3g} m, {step.single_support_s + step.double_support_s:.3g} s per step "
        f"({step.double_support_s:.3g} s double support), {plan.standing_start_s:.3g} s "
        f"standing first, {ref.n * ref.dt_s:.1f} s in all, {xs[-1]:.1f} m walked; "
        f"foot {plan.foot_length_m} m x {plan.foot_width_m} m."
    )


@builder("paper")
def paper_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = rows[rows["status"] == "ok"]
    first = ok.iloc[0]
    pz = ok[ok["generator"] == "hong-pzcsa"]
    m = json.loads(pz.iloc[0]["params"])["m"] if len(pz) else None
    out: list[Block] = [
        Text(f"Model: T = {first['dt_s']} s, z_c = {first['com_height_m']} m; PZCSA order m = {m}.")
    ]
    out += [Text(plan_summary(sc)) for sc in ok["scenario"].unique()]
    for scenario, group in ok.groupby("scenario", sort=False):
        table = pd.DataFrame({"generator": group["generator"].to_numpy()})
        for column, name in PAPER_COLUMNS.items():
            table[name] = group[column].to_numpy() * MM
        out.append(
            Table(
                f"Errors on `{scenario}` (2-D norms; claimed only where a generator "
                "reports its own desired ZMP).",
                table,
            )
        )
        out += _paper_prose(group)
    for scenario in ok["scenario"].unique():
        out += _paper_figures(ok[ok["scenario"] == scenario], scenario, ctx)
    return out


def _paper_prose(group: pd.DataFrame) -> list[Block]:
    by = group.set_index("generator")
    if not {"hong-pzcsa", "pzcsa-lpf"} <= set(by.index):
        return []
    pz, lpf = by.loc["hong-pzcsa"], by.loc["pzcsa-lpf"]
    ratio = pz["com_max_m"] / lpf["com_max_m"]
    realized_cmp = "larger" if lpf["zmp_realized_max_m"] > pz["zmp_realized_max_m"] else "smaller"
    out: list[Block] = [
        Text(
            f"PZCSA's desired ZMP is off the reference by up to {fmt_mm(pz['zmp_claimed_max_m'])} "
            f"and its CoM by up to {fmt_mm(pz['com_max_m'])} from the exact solution. The "
            f"compensation brings the claimed ZMP error to {fmt_mm(lpf['zmp_claimed_max_m'])} and "
            f"the CoM error to {fmt_mm(lpf['com_max_m'])} ({ratio:.3g} times smaller), but the ZMP "
            f"that its CoM positions realize is off by up to {fmt_mm(lpf['zmp_realized_max_m'])}, "
            f"{realized_cmp} than PZCSA's realized {fmt_mm(pz['zmp_realized_max_m'])}."
        )
    ]
    if "pzcsa-dc" in by.index:
        dc = by.loc["pzcsa-dc"]
        out.append(
            Text(
                f"The unit-DC-gain ablation, a one-line change, reaches a claimed error of "
                f"{fmt_mm(dc['zmp_claimed_max_m'])}, a realized error of "
                f"{fmt_mm(dc['zmp_realized_max_m'])} and a CoM error of {fmt_mm(dc['com_max_m'])}."
            )
        )
    return out


def _paper_figures(rows: pd.DataFrame, scenario: str, ctx: SectionContext) -> list[Block]:
    by_gen = {data["meta"]["generator"]: data for _, data in saved_runs(rows, ctx)}
    if "hong-pzcsa" not in by_gen:
        return []
    pz = by_gen["hong-pzcsa"]
    t = pz["t"]
    stem = stem_of(scenario)
    center = 350.0 if t[-1] > 360.0 else round(0.7 * t[-1])
    window = (center - 2.0, center + 2.0)
    # the error at the zoom centre next to its prediction z_u^-m (p_r(k+m) - p_r(0))
    m = pz["meta"]["params"]["m"]
    z_u = pz["meta"]["extras"]["z_u"]
    k = int(round(center / (t[1] - t[0])))
    zref = pz["zmp_ref"]
    future = zref[min(k + m, len(zref) - 1)]
    measured = zref[k] - pz["zmp_claimed"][k]
    predicted = z_u**-m * (future - zref[0])
    table = pd.DataFrame(
        {
            "axis": ["x", "y"],
            "p_r(k) [m]": zref[k],
            "p_r - p_d measured [m]": measured,
            "z_u^-m p_r(k+m) predicted [m]": predicted,
            "difference [m]": measured - predicted,
        }
    )
    out: list[Block] = [
        Table(
            f"PZCSA error at t = {t[k]:.3f} s on `{scenario}` next to its prediction "
            f"z_u^-m p_r(k+m) (seed eq. (6); z_u = {z_u:.7f}, m = {m}).",
            table,
            ".6g",
        )
    ]
    exact = by_gen.get("exact")
    with_exact = [("exact", exact)] if exact is not None else []
    plots.trajectories_against_time(
        [("hong-pzcsa", pz)],
        ctx.figure_path(f"fig3-{stem}.png"),
        f"Fig. 3 analogue: PZCSA (m = {m}) over the whole walk, {scenario}",
    )
    plots.trajectories_against_time(
        [("hong-pzcsa", pz)] + with_exact,
        ctx.figure_path(f"fig4-{stem}.png"),
        f"Fig. 4 analogue: PZCSA around {center:.0f} s",
        window_s=window,
    )
    out += [
        ctx.figure(f"fig3-{stem}.png", f"Fig. 3 analogue: PZCSA over the whole walk ({scenario})"),
        ctx.figure(
            f"fig4-{stem}.png",
            f"Fig. 4 analogue: PZCSA around {center:.0f} s (exact CoM for reference)",
        ),
    ]
    if "pzcsa-lpf" in by_gen:
        plots.trajectories_against_time(
            [("pzcsa-lpf", by_gen["pzcsa-lpf"])] + with_exact,
            ctx.figure_path(f"fig5-{stem}.png"),
            f"Fig. 5 analogue: with the LPF compensation around {center:.0f} s",
            window_s=window,
        )
        out.append(
            ctx.figure(
                f"fig5-{stem}.png",
                f"Fig. 5 analogue: compensated PZCSA around "
                f"{center:.0f} s (desired ZMP is the compensated p_hat)",
            )
        )
    return out


# -- preview sweep ----------------------------------------------------------------------
SWEEP_PANELS = [
    ("zmp_max_m", "model ZMP error, max [m]"),
    ("zmp_realized_max_m", "realized ZMP error, max [m]"),
    ("com_max_m", "CoM error vs exact, max [m]"),
]


def pivot_mm(
    group: pd.DataFrame, index: str | list[str], columns: str, values: str, fmt: str = "{:.2f} s"
) -> pd.DataFrame:
    """A pivot of ``values`` in mm with formatted column labels, index as columns."""
    pivot = group.pivot_table(index=index, columns=columns, values=values) * MM
    pivot.columns = [fmt.format(c) for c in pivot.columns]
    return pivot.reset_index()


@builder("preview-sweep")
def preview_sweep_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = rows[rows["status"] == "ok"]
    out: list[Block] = []
    for scenario, group in ok.groupby("scenario", sort=False):
        stem = stem_of(scenario)
        plots.error_against(
            group,
            "preview_s",
            SWEEP_PANELS,
            ctx.figure_path(f"{stem}.png"),
            f"Error against preview length, {scenario}",
            "preview [s]",
        )
        out.append(
            ctx.figure(f"{stem}.png", f"Error against preview length on {scenario} {LOG_NOTE}")
        )
        for column, name in [
            ("com_max_m", "CoM error vs exact, max [mm]"),
            ("zmp_max_m", "model ZMP error, max [mm]"),
            ("zmp_realized_max_m", "realized ZMP error, max [mm]"),
        ]:
            out.append(
                Table(
                    f"{name} on `{scenario}`, against preview.",
                    pivot_mm(group, "generator", "preview_s", column),
                )
            )
        out += _sweep_prose(group, scenario)
    return out


def _sweep_prose(group: pd.DataFrame, scenario: str) -> list[Block]:
    if not {"hong-pzcsa", "pzcsa-lpf"} <= set(group["generator"]):
        return []
    com = group.pivot_table(index="preview_s", columns="generator", values="com_max_m")
    real = group.pivot_table(index="preview_s", columns="generator", values="zmp_realized_max_m")
    ratio = com["hong-pzcsa"] / com["pzcsa-lpf"]
    shortest = com.index.min()
    target = com.loc[shortest, "pzcsa-lpf"]
    reach = com.index[com["hong-pzcsa"] <= target]
    reach_text = (
        f"plain PZCSA first matches that at {reach.min():.2f} s of preview"
        if len(reach)
        else f"plain PZCSA does not match that within the {com.index.max():.2f} s swept"
    )
    better = int((real["pzcsa-lpf"] < real["hong-pzcsa"]).sum())
    lo, hi = f"{ratio.min():.3g}", f"{ratio.max():.3g}"
    factor = f"{lo} at every preview swept" if lo == hi else f"{lo} to {hi} across the previews"
    return [
        Text(
            f"On `{scenario}` the compensation divides PZCSA's CoM error by {factor}. "
            f"At the shortest preview ({shortest:.2f} s) the compensated CoM error is "
            f"{fmt_mm(target)}; "
            f"{reach_text}. The realized ZMP error of the compensated pattern is lower than "
            f"PZCSA's at {better} of {len(real)} previews."
        )
    ]


# -- linear MPC ---------------------------------------------------------------------------
@builder("mpc")
def mpc_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = params_of(rows[rows["status"] == "ok"])
    out: list[Block] = []
    sweep = ok[ok["param_horizon"].notna()] if "param_horizon" in ok else ok.iloc[0:0]
    if not sweep.empty:
        constrained = sweep["param_constraints"].map(lambda v: v is not False)
        capture = sweep.get("param_terminal", pd.Series(index=sweep.index)).eq("capture")
        variant = np.where(constrained, "constrained", "unconstrained")
        sweep = sweep.assign(constraints=np.where(capture, variant + " + capture", variant))
        for scenario, group in sweep.groupby("scenario", sort=False):
            stem = stem_of(scenario)
            plots.error_against(
                group,
                "preview_s",
                [
                    ("zmp_realized_max_m", "realized ZMP error, max [m]"),
                    ("support_violation_max_m", "support violation, max [m]"),
                    ("com_max_m", "CoM error vs exact, max [m]"),
                ],
                ctx.figure_path(f"horizon-{stem}.png"),
                f"mpc against horizon, {scenario}",
                "horizon [s]",
                group="constraints",
            )
            out.append(
                ctx.figure(f"horizon-{stem}.png", f"mpc against horizon on {scenario} {LOG_NOTE}")
            )
        index = ["scenario", "constraints"]
        out.append(
            Table(
                "Support violation of the realized ZMP, max [mm], against horizon.",
                pivot_mm(sweep, index, "preview_s", "support_violation_max_m", "{:.1f} s"),
            )
        )
        out.append(
            Table(
                "Realized ZMP error, max [mm], against horizon.",
                pivot_mm(sweep, index, "preview_s", "zmp_realized_max_m", "{:.1f} s"),
            )
        )
        out += _mpc_constraint_prose(sweep)
    backends = ok[ok["param_solver"].notna()] if "param_solver" in ok else ok.iloc[0:0]
    if not backends.empty:
        out += _backend_blocks(backends, rows, ctx)
    return out + trajectory_figures(ok[ok["params"] == '{"solver": "osqp"}'], ctx)


def _mpc_constraint_prose(sweep: pd.DataFrame) -> list[Block]:
    out: list[Block] = []
    diverged = sweep[sweep["com_max_m"] > 1.0]
    for variant, group in sweep.groupby("constraints"):
        bad = sorted(diverged.loc[diverged["constraints"] == variant, "preview_s"].unique())
        stable = group[~group.index.isin(diverged.index)]
        text = (
            f"`{variant}`: diverges (CoM error above 1 m) at horizons of "
            f"{', '.join(f'{h:.1f}' for h in bad)} s; "
            if bad
            else f"`{variant}`: "
        )
        if len(stable):
            text += (
                f"where it stays bounded the realized ZMP leaves the support polygon by "
                f"at most {fmt_mm(stable['support_violation_max_m'].max())} and its CoM "
                f"error against `exact` is at most {fmt_mm(stable['com_max_m'].max())}."
            )
        else:
            text += "it diverges at every horizon swept."
        out.append(Text(text))
    return out


def extra(extras: object, key: str, default: float) -> float:
    """One value from a row's ``extras`` JSON, or ``default`` where it has none."""
    try:
        return float(json.loads(extras).get(key, default))
    except (TypeError, ValueError, AttributeError):
        return default


def _backend_blocks(backends: pd.DataFrame, rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    failed = backends["extras"].map(lambda e: extra(e, "failed_ticks", 0.0)).astype(int)
    backends = backends.assign(failed_ticks=failed)
    agg = backends.groupby("param_solver").agg(
        tick_median_us=("step_us_median", "median"),
        tick_p99_us=("step_us_p99", "median"),
        tick_max_us=("step_us_max", "max"),
        setup_ms=("setup_ms", "median"),
        failed_ticks=("failed_ticks", "sum"),
        com_max_mm=("com_max_m", "max"),
        zmp_realized_max_mm=("zmp_realized_max_m", "max"),
        runs=("scenario", "count"),
    )
    agg["com_max_mm"] *= MM
    agg["zmp_realized_max_mm"] *= MM
    if "osqp" in agg.index:
        agg["median / osqp"] = agg["tick_median_us"] / agg.loc["osqp", "tick_median_us"]
    spread = _backend_spread(backends, ctx)
    if spread is not None:
        agg["CoM vs active-set [mm]"] = spread * MM
    agg = agg.sort_values("tick_median_us")
    n_sc = backends["scenario"].nunique()
    out: list[Block] = [
        Table(
            f"QP back ends on the same problems ({n_sc} scenarios, constraints on, 16 steps): "
            "per-tick time (median of the scenarios' medians and p99s, max of the maxima), "
            "set-up time, failed ticks and the errors they reach.",
            agg.reset_index().rename(columns={"param_solver": "solver"}),
        )
    ]
    skipped = rows[(rows["status"] == "skipped") & rows["params"].str.contains("solver")]
    if len(skipped):
        names = sorted({json.loads(p)["solver"] for p in skipped["params"]})
        out.append(Text(f"Not installed here, so skipped: {', '.join(names)}."))
    ranked = [f"{s} ({agg.loc[s, 'tick_median_us']:.3g} us)" for s in agg.index]
    out.append(Text(f"Median per-tick time, fastest first: {', '.join(ranked)}."))
    fig, ax = plots.plt.subplots(figsize=(8, 4))
    y = np.arange(len(agg))
    ax.scatter(agg["tick_median_us"], y, label="median", zorder=3)
    ax.scatter(agg["tick_p99_us"], y, marker="|", s=200, label="p99", zorder=3)
    ax.scatter(agg["tick_max_us"], y, marker="x", label="max", zorder=3)
    ax.set_yticks(y, agg.index.tolist())
    ax.set_xscale("log")
    ax.set_xlabel("time per tick [us] (log)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("mpc per-tick time by QP back end")
    plots.save(fig, ctx.figure_path("backends.png"))
    out.append(ctx.figure("backends.png", "Per-tick time of mpc by QP back end"))
    return out


def _backend_spread(backends: pd.DataFrame, ctx: SectionContext) -> pd.Series | None:
    """Max CoM distance of each back end's run from an active-set solver's, where saved."""
    saved = {}
    for _, row in backends.iterrows():
        name = row.get("trajectory_file")
        if isinstance(name, str) and ctx.trajectory_path(name).exists():
            saved[row["param_solver"]] = load_trajectory(ctx.trajectory_path(name))["com"]
    anchor = next((s for s in ("quadprog", "daqp") if s in saved), None)
    if anchor is None:
        return None
    return pd.Series(
        {s: float(np.abs(c[:, 0] - saved[anchor][:, 0]).max()) for s, c in saved.items()}
    )


# -- replanning ---------------------------------------------------------------------------
@builder("replanning")
def replanning_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = rows[rows["status"] == "ok"]
    ids = ok["scenario"].map(parse_scenario)
    ok = ok.assign(change=ids.map(lambda s: s.name), lead_s=ids.map(lambda s: s.lead_s))
    out: list[Block] = []
    for change, group in ok.groupby("change", sort=True):
        stem = stem_of(change)
        plots.error_against(
            group,
            "lead_s",
            [
                ("zmp_realized_max_m", "realized ZMP error, max [m]"),
                ("com_max_m", "CoM error vs exact, max [m]"),
                ("support_violation_max_m", "support violation, max [m]"),
            ],
            ctx.figure_path(f"{stem}.png"),
            f"Error against announcement lead time, {change}",
            "lead time L [s]",
        )
        out.append(ctx.figure(f"{stem}.png", f"Error against lead time, {change} {LOG_NOTE}"))
        out.append(
            Table(
                f"Realized ZMP error, max [mm], on `{change}` against lead time.",
                pivot_mm(group, "generator", "lead_s", "zmp_realized_max_m"),
            )
        )
        out += _replanning_prose(group, change)
    return out


def _replanning_prose(group: pd.DataFrame, change: str) -> list[Block]:
    errors = group.pivot_table(index="lead_s", columns="generator", values="zmp_realized_max_m")
    preview = group.groupby("generator")["preview_s"].first()
    parts = []
    for gen in errors.columns:
        series = errors[gen].dropna()
        settled = series.iloc[-1]
        near = series.index[series <= 1.1 * settled]
        enough = near.min() if len(near) else float("nan")
        parts.append(
            f"`{gen}` (preview {preview[gen]:.3g} s) is within 10 % of its "
            f"{series.index.max():g} s error from L = {enough:g} s on"
        )
    return [Text(f"On `{change}`: " + "; ".join(parts) + ".")]


# -- robustness ---------------------------------------------------------------------------
@builder("robustness")
def robustness_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = rows[rows["status"] == "ok"]
    out: list[Block] = []
    for scenario, group in ok.groupby("scenario", sort=False):
        table = pd.DataFrame(
            {
                "generator": group["generator"].to_numpy(),
                "start offset [mm]": group["start_offset_m"].to_numpy() * MM,
                "CoM vs exact from rest, max [mm]": group["com_max_m"].to_numpy() * MM,
                "realized ZMP max [mm]": group["zmp_realized_max_m"].to_numpy() * MM,
                "support violation [mm]": group["support_violation_max_m"].to_numpy() * MM,
            }
        )
        out.append(Table(f"Perturbed start on `{scenario}`.", table))
        honour = group.loc[group["start_offset_m"] < 1e-9, "generator"].tolist()
        ignore = group.loc[group["start_offset_m"] >= 1e-9, "generator"].tolist()
        text = f"On `{scenario}`, {len(honour)} generator(s) start from the perturbed state"
        text += f" ({', '.join(honour)})" if honour else ""
        text += f"; {', '.join(ignore)} start elsewhere." if ignore else "."
        out.append(Text(text))
    return out


# -- compute ------------------------------------------------------------------------------
@builder("timing")
def timing_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = rows[rows["status"] == "ok"]
    out: list[Block] = []
    online = ok[ok["step_us_median"].notna()]
    fig, ax = plots.plt.subplots(figsize=(8, 4.5))
    for j, (gen, group) in enumerate(online.groupby("generator", sort=True)):
        g = group.groupby("preview_s").agg(
            median=("step_us_median", "median"), p99=("step_us_p99", "median")
        )
        ax.plot(g.index, g["median"], marker="o", color=f"C{j}", label=f"{gen} median")
        ax.plot(g.index, g["p99"], ls=":", color=f"C{j}", label=f"{gen} p99")
    ax.set_yscale("log")
    ax.set_xlabel("preview [s]")
    ax.set_ylabel("time per tick [us] (log)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("Per-tick compute against preview (both axes per tick)")
    plots.save(fig, ctx.figure_path("per-tick.png"))
    out.append(
        ctx.figure(
            "per-tick.png",
            "Per-tick compute per generator against preview (median solid, p99 dotted; log scale)",
        )
    )
    table = ok.groupby(["generator", "preview_s"]).agg(
        tick_median_us=("step_us_median", "median"),
        tick_p99_us=("step_us_p99", "median"),
        tick_max_us=("step_us_max", "max"),
        setup_ms=("setup_ms", "median"),
        compute_ms=("compute_ms", "median"),
        com_max_mm=("com_max_m", "max"),
    )
    table["com_max_mm"] *= MM
    out.append(
        Table(
            "Compute per generator and preview (median over scenarios; CoM error: worst scenario).",
            table.reset_index(),
        )
    )
    # accuracy against compute: the Pareto front over every run
    per_run = ok.assign(label=[label(r) for _, r in ok.iterrows()])
    agg = per_run.groupby("label").agg(
        compute_ms=("compute_ms", "median"),
        com_max_m=("com_max_m", "max"),
        generator=("generator", "first"),
    )
    agg = agg[agg["com_max_m"] > 0]  # exact's own CoM error is zero by definition
    diverged = agg[agg["com_max_m"] > 1.0]  # a CoM 1 m off is a failure, not a trade-off
    agg = agg[agg["com_max_m"] <= 1.0]
    front = pareto_front(agg["compute_ms"].to_numpy(), agg["com_max_m"].to_numpy())
    fig, ax = plots.plt.subplots(figsize=(8, 5))
    for j, (gen, group) in enumerate(agg.groupby("generator")):
        ax.scatter(group["compute_ms"], group["com_max_m"], color=f"C{j}", label=gen)
    pts = agg.iloc[front].sort_values("compute_ms")
    ax.plot(pts["compute_ms"], pts["com_max_m"], color="k", lw=1, ls="--", label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("compute for the whole walk [ms] (set-up + ticks, log)")
    ax.set_ylabel("CoM error vs exact, max [m] (log)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("Accuracy against compute")
    ax.xaxis.set_minor_formatter(plots.plt.NullFormatter())
    plots.save(fig, ctx.figure_path("pareto.png"))
    out.append(
        ctx.figure(
            "pareto.png",
            "Accuracy against compute, every configuration; the dashed line joins the "
            "Pareto-optimal ones (exact, whose CoM error is zero by definition, is not drawn)",
        )
    )
    if len(diverged):
        names = ", ".join(f"`{c}`" for c in diverged.index)
        out.append(
            Text(
                f"Left out of the figure and the front because their CoM ends more "
                f"than 1 m off (they diverge): {names}."
            )
        )
    front_table = pts.reset_index().rename(columns={"label": "configuration"})
    front_table["com_max_m"] *= MM
    out.append(
        Table(
            "The Pareto front: no other configuration is both faster and more "
            "accurate (CoM error in mm).",
            front_table.rename(columns={"com_max_m": "com_max_mm"}),
        )
    )
    return out


def pareto_front(cost: np.ndarray, error: np.ndarray) -> list[int]:
    """Indices of the points no other point beats in both cost and error."""
    keep = []
    for i in range(len(cost)):
        dominated = np.any(
            (cost <= cost[i]) & (error <= error[i]) & ((cost < cost[i]) | (error < error[i]))
        )
        if not dominated:
            keep.append(i)
    return keep


# -- external peers -----------------------------------------------------------------------
@builder("peers")
def peers_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = rows[rows["status"] == "ok"]
    # time per QP solve: the peers record theirs; mpc solves one QP at every tick
    solve_us = ok["extras"].map(lambda e: extra(e, "solve_us_median", np.nan))
    solve_us = solve_us.where(ok["generator"] != "mpc", ok["step_us_median"])
    ok = ok.assign(label=[label(r) for _, r in ok.iterrows()], solve_us=solve_us)
    out: list[Block] = []
    table = ok.groupby("label").agg(
        zmp_realized_max_mm=("zmp_realized_max_m", "max"),
        com_max_mm=("com_max_m", "max"),
        support_violation_mm=("support_violation_max_m", "max"),
        tick_median_us=("step_us_median", "median"),
        tick_p99_us=("step_us_p99", "median"),
        solve_median_us=("solve_us", "median"),
        setup_ms=("setup_ms", "median"),
        compute_ms=("compute_ms", "median"),
    )
    for column in ("zmp_realized_max_mm", "com_max_mm", "support_violation_mm"):
        table[column] *= MM
    out.append(
        Table(
            f"Every configuration over {ok['scenario'].nunique()} scenarios: errors "
            "(worst scenario), per-tick and per-solve time (median), set-up and total "
            "compute.",
            table.reset_index().rename(columns={"label": "generator"}),
        )
    )
    out += _peer_ratios(ok)
    skipped = rows[rows["status"] == "skipped"]
    if len(skipped):
        out.append(
            Text(
                f"Skipped for a missing optional package: "
                f"{', '.join(sorted(set(skipped['generator'])))} "
                f"({skipped['error'].iloc[0]})."
            )
        )
    return out


def _peer_ratios(ok: pd.DataFrame) -> list[Block]:
    """Ratios against each peer on the scenarios both ran, one table per pair."""

    def pick(generator: str, **params) -> pd.DataFrame:
        rows = ok[ok["generator"] == generator]
        keep = [all(json.loads(p).get(k) == v for k, v in params.items()) for p in rows["params"]]
        return rows[keep].drop_duplicates("scenario").set_index("scenario")

    pairs = [
        (
            "exact",
            pick("exact"),
            "drake-zmp (r = 1e-6)",
            pick("drake-zmp", r=1e-6),
            "compute_ms",
            "whole-plan compute",
        ),
        (
            "mpc",
            pick("mpc"),
            "placo-lipm",
            pick("placo-lipm"),
            "solve_us",
            "time per QP solve (equal horizon)",
        ),
        (
            "kajita-preview",
            pick("kajita-preview"),
            "drake-zmp-receding (1.6 s window)",
            pick("drake-zmp-receding"),
            "compute_ms",
            "whole-walk compute",
        ),
    ]
    out: list[Block] = []
    for ours, a, peer, b, time_col, time_name in pairs:
        common = a.index.intersection(b.index)
        if common.empty:
            continue
        frame = pd.DataFrame(
            {
                "scenario": common,
                # exact's CoM error is zero by definition: show both, not their ratio
                f"{ours} CoM error [mm]": a.loc[common, "com_max_m"].to_numpy() * MM,
                "peer CoM error [mm]": b.loc[common, "com_max_m"].to_numpy() * MM,
                "realized ZMP error ratio": (
                    a.loc[common, "zmp_realized_max_m"] / b.loc[common, "zmp_realized_max_m"]
                ).to_numpy(),
                f"{time_name} ratio": (
                    a.loc[common, time_col] / b.loc[common, time_col]
                ).to_numpy(),
            }
        )
        out.append(Table(f"`{ours}` against {peer} (ratio < 1: zmpbench's is smaller).", frame))
    return out


# -- memory -------------------------------------------------------------------------------
@builder("memory")
def memory_section(rows: pd.DataFrame, ctx: SectionContext) -> list[Block]:
    ok = rows[rows["status"] == "ok"]
    table = pd.DataFrame(
        {
            "generator": ok["generator"].to_numpy(),
            "scenario": ok["scenario"].to_numpy(),
            "ticks": ok["n_samples"].to_numpy(),
            "peak memory [MB]": ok["peak_rss_mb"].to_numpy(),
            "compute [s]": ok["compute_ms"].to_numpy() / 1e3,
            "tick median [us]": ok["step_us_median"].to_numpy(),
        }
    ).sort_values("peak memory [MB]")
    out: list[Block] = [
        Table(
            "Peak resident memory (imports included) and compute of one run, "
            "each in a fresh interpreter.",
            table,
        )
    ]
    if len(table):
        low = table.iloc[0]
        high = table.iloc[-1]
        out.append(
            Text(
                f"Peak memory ranges from {low['peak memory [MB]']:.0f} MB (`{low['generator']}`) "
                f"to {high['peak memory [MB]']:.0f} MB (`{high['generator']}`); "
                f"{int((table['peak memory [MB]'] < 200).sum())} of {len(table)} runs stay under "
                "200 MB."
            )
        )
    return out
