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
def paper_section(rows: pd.DataFrame, ctx: SectionContext) -> str:
    ok = rows[rows["status"] == "ok"]
    first = ok.iloc[0]
    pz = ok[ok["generator"] == "hong-pzcsa"]
    m = json.loads(pz.iloc[0]["params"])["m"] if len(pz) else None
    parts = [
        f"Model: T = {first['dt_s']} s, z_c = {first['com_height_m']} m; PZCSA order m = {m}.",
        "",
    ]
    parts += [plan_summary(sc) for sc in ok["scenario"].unique()] + [""]
    for scenario, group in ok.groupby("scenario", sort=False):
        table = pd.DataFrame({"generator": group["generator"].to_numpy()})
        for column, name in PAPER_COLUMNS.items():
            table[name] = group[column].to_numpy() * MM
        parts += [
            f"Errors on `{scenario}` (2-D norms; claimed only where a generator "
            "reports its own desired ZMP).",
            "",
            to_md(table),
            "",
        ]
        parts += _paper_prose(group)
    for scenario in ok["scenario"].unique():
        parts += _paper_figures(ok[ok["scenario"] == scenario], scenario, ctx)
    return "\n".join(parts)


def _paper_prose(group: pd.DataFrame) -> list[str]:
    by = group.set_index("generator")
    if not {"hong-pzcsa", "pzcsa-lpf"} <= set(by.index):
        return []
    pz, lpf = by.loc["hong-pzcsa"], by.loc["pzcsa-lpf"]
    ratio = pz["com_max_m"] / lpf["com_max_m"]
    realized_cmp = "larger" if lpf["zmp_realized_max_m"] > pz["zmp_realized_max_m"] else "smaller"
    out = [
        f"PZCSA's desired ZMP is off the reference by up to {fmt_mm(pz['zmp_claimed_max_m'])} "
        f"and its CoM by up to {fmt_mm(pz['com_max_m'])} from the exact solution. The "
        f"compensation brings the claimed ZMP error to {fmt_mm(lpf['zmp_claimed_max_m'])} and "
        f"the CoM error to {fmt_mm(lpf['com_max_m'])} ({ratio:.3g} times smaller), but the ZMP "
        f"that its CoM positions realize is off by up to {fmt_mm(lpf['zmp_realized_max_m'])}, "
        f"{realized_cmp} than PZCSA's realized {fmt_mm(pz['zmp_realized_max_m'])}.",
        "",
    ]
    if "pzcsa-dc" in by.index:
        dc = by.loc["pzcsa-dc"]
        out += [
            f"The unit-DC-gain ablation, a one-line change, reaches a claimed error of "
            f"{fmt_mm(dc['zmp_claimed_max_m'])}, a realized error of "
            f"{fmt_mm(dc['zmp_realized_max_m'])} and a CoM error of {fmt_mm(dc['com_max_m'])}.",
            "",
        ]
    return out


def _paper_figures(rows: pd.DataFrame, scenario: str, ctx: SectionContext) -> list[str]:
    runs = {label: data for label, data in saved_runs(rows, ctx)}
    by_gen = {json.loads(json.dumps(d["meta"]))["generator"]: d for d in runs.values()}
    if "hong-pzcsa" not in by_gen:
        return []
    pz = by_gen["hong-pzcsa"]
    t = pz["t"]
    stem = scenario.replace(":", "-")
    center = 350.0 if t[-1] > 360.0 else round(0.7 * t[-1])
    window = (center - 2.0, center + 2.0)
    out = []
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
    out += [
        f"PZCSA error at t = {t[k]:.3f} s on `{scenario}` next to its prediction "
        f"z_u^-m p_r(k+m) (seed eq. (6); z_u = {z_u:.7f}, m = {m}).",
        "",
        table.to_markdown(index=False, floatfmt=".6g"),
        "",
    ]
    exact = by_gen.get("exact")
    plots.trajectories_against_time(
        [("hong-pzcsa", pz)],
        ctx.figure_path(f"fig3-{stem}.png"),
        f"Fig. 3 analogue: PZCSA (m = {m}) over the whole walk, {scenario}",
    )
    zoom = [("hong-pzcsa", pz)] + ([("exact", exact)] if exact is not None else [])
    plots.trajectories_against_time(
        zoom,
        ctx.figure_path(f"fig4-{stem}.png"),
        f"Fig. 4 analogue: PZCSA around {center:.0f} s",
        window_s=window,
    )
    out += [
        ctx.link(f"fig3-{stem}.png", f"Fig. 3 analogue: PZCSA over the whole walk ({scenario})"),
        ctx.link(
            f"fig4-{stem}.png",
            f"Fig. 4 analogue: PZCSA around {center:.0f} s (exact CoM for reference)",
        ),
    ]
    if "pzcsa-lpf" in by_gen:
        comp = [("pzcsa-lpf", by_gen["pzcsa-lpf"])] + (
            [("exact", exact)] if exact is not None else []
        )
        plots.trajectories_against_time(
            comp,
            ctx.figure_path(f"fig5-{stem}.png"),
            f"Fig. 5 analogue: with the LPF compensation around {center:.0f} s",
            window_s=window,
        )
        out.append(
            ctx.link(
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


@builder("preview-sweep")
def preview_sweep_section(rows: pd.DataFrame, ctx: SectionContext) -> str:
    ok = rows[rows["status"] == "ok"]
    parts = []
    for scenario, group in ok.groupby("scenario", sort=False):
        stem = scenario.replace(":", "-")
        plots.error_against(
            group,
            "preview_s",
            SWEEP_PANELS,
            ctx.figure_path(f"{stem}.png"),
            f"Error against preview length, {scenario}",
            "preview [s]",
        )
        parts += [
            ctx.link(
                f"{stem}.png",
                f"Error against preview length on {scenario} "
                "(log scale; values below 1e-12 m are drawn at 1e-12 m)",
            )
        ]
        for column, name in [
            ("com_max_m", "CoM error vs exact, max [mm]"),
            ("zmp_max_m", "model ZMP error, max [mm]"),
            ("zmp_realized_max_m", "realized ZMP error, max [mm]"),
        ]:
            pivot = group.pivot_table(index="generator", columns="preview_s", values=column) * MM
            pivot.columns = [f"{c:.2f} s" for c in pivot.columns]
            parts += [
                f"{name} on `{scenario}`, against preview.",
                "",
                pivot.reset_index().to_markdown(index=False, floatfmt=".3g"),
                "",
            ]
        parts += _sweep_prose(group, scenario)
    return "\n".join(parts)


def _sweep_prose(group: pd.DataFrame, scenario: str) -> list[str]:
    gens = set(group["generator"])
    if not {"hong-pzcsa", "pzcsa-lpf"} <= gens:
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
        f"On `{scenario}` the compensation divides PZCSA's CoM error by {factor}. At the shortest "
        f"preview ({shortest:.2f} s) the compensated CoM error is {fmt_mm(target)}; "
        f"{reach_text}. The realized ZMP error of the compensated pattern is lower than "
        f"PZCSA's at {better} of {len(real)} previews.",
        "",
    ]


# -- linear MPC --------------------------------------------------------------------------
def params_of(rows: pd.DataFrame) -> pd.DataFrame:
    """The JSON params column expanded into columns (missing: NaN)."""
    expanded = pd.DataFrame([json.loads(p) for p in rows["params"]], index=rows.index)
    return rows.join(expanded.add_prefix("param_"))


@builder("mpc")
def mpc_section(rows: pd.DataFrame, ctx: SectionContext) -> str:
    ok = params_of(rows[rows["status"] == "ok"])
    parts = []
    sweep = ok[ok["param_horizon"].notna()] if "param_horizon" in ok else ok.iloc[0:0]
    if not sweep.empty:
        constrained = sweep["param_constraints"].map(lambda v: v is not False)
        capture = sweep.get("param_terminal", pd.Series(index=sweep.index)).eq("capture")
        variant = np.where(constrained, "constrained", "unconstrained")
        sweep = sweep.assign(constraints=np.where(capture, variant + " + capture", variant))
        for scenario, group in sweep.groupby("scenario", sort=False):
            stem = scenario.replace(":", "-")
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
            parts.append(
                ctx.link(
                    f"horizon-{stem}.png",
                    f"mpc against horizon on {scenario} "
                    "(log scale; values below 1e-12 m are drawn at 1e-12 m)",
                )
            )
        table = (
            sweep.pivot_table(
                index=["scenario", "constraints"],
                columns="preview_s",
                values="support_violation_max_m",
            )
            * MM
        )
        table.columns = [f"{c:.1f} s" for c in table.columns]
        parts += [
            "Support violation of the realized ZMP, max [mm], against horizon.",
            "",
            table.reset_index().to_markdown(index=False, floatfmt=".3g"),
            "",
        ]
        table = (
            sweep.pivot_table(
                index=["scenario", "constraints"], columns="preview_s", values="zmp_realized_max_m"
            )
            * MM
        )
        table.columns = [f"{c:.1f} s" for c in table.columns]
        parts += [
            "Realized ZMP error, max [mm], against horizon.",
            "",
            table.reset_index().to_markdown(index=False, floatfmt=".3g"),
            "",
        ]
        parts += _mpc_constraint_prose(sweep)
    backends = ok[ok["param_solver"].notna()] if "param_solver" in ok else ok.iloc[0:0]
    if not backends.empty:
        parts += _backend_section(backends, rows, ctx)
    runs = saved_runs(
        ok[(ok["params"] == "{}") | (ok.get("param_solver") == "osqp")].drop_duplicates("scenario"),
        ctx,
    )
    for label_, data in runs[:1]:
        scenario = data["meta"]["scenario"]
        stem = scenario.replace(":", "-")
        plots.top_view(
            get_scenario(scenario),
            [(label_, data)],
            ctx.figure_path(f"top-{stem}.png"),
            f"{label_} on {scenario}",
        )
        parts.append(
            ctx.link(
                f"top-{stem}.png", f"{label_} on {scenario}: footprints, reference ZMP and CoM path"
            )
        )
    return "\n".join(parts)


def _mpc_constraint_prose(sweep: pd.DataFrame) -> list[str]:
    out = []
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
        out += [text, ""]
    return out


def _backend_section(backends: pd.DataFrame, rows: pd.DataFrame, ctx: SectionContext) -> list[str]:
    def failed_ticks(extras: str) -> int:
        try:
            return int(json.loads(extras).get("failed_ticks", 0))
        except (TypeError, ValueError):
            return 0

    backends = backends.assign(failed_ticks=backends["extras"].map(failed_ticks))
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
    # spread of the CoM between back ends on the scenario whose trajectories are saved
    spread = _backend_spread(backends, ctx)
    if spread is not None:
        agg["CoM vs active-set [mm]"] = spread * MM
    agg = agg.sort_values("tick_median_us")
    skipped = rows[(rows["status"] == "skipped") & rows["params"].str.contains("solver")]
    n_sc = backends["scenario"].nunique()
    parts = [
        f"QP back ends on the same problems ({n_sc} scenarios, constraints on, 16 steps): "
        "per-tick time (median of the scenarios' medians and p99s, max of the maxima), "
        "set-up time, failed ticks and the errors they reach.",
        "",
        agg.reset_index()
        .rename(columns={"param_solver": "solver"})
        .to_markdown(index=False, floatfmt=".3g"),
        "",
    ]
    if len(skipped):
        names = sorted({json.loads(p)["solver"] for p in skipped["params"]})
        parts += [f"Not installed here, so skipped: {', '.join(names)}.", ""]
    ranked = [f"{s} ({agg.loc[s, 'tick_median_us']:.3g} us)" for s in agg.index]
    parts += [f"Median per-tick time, fastest first: {', '.join(ranked)}.", ""]
    fig_path = ctx.figure_path("backends.png")
    fig, ax = plots.plt.subplots(figsize=(8, 4))
    order = agg.index.tolist()
    y = np.arange(len(order))
    ax.scatter(agg["tick_median_us"], y, label="median", zorder=3)
    ax.scatter(agg["tick_p99_us"], y, marker="|", s=200, label="p99", zorder=3)
    ax.scatter(agg["tick_max_us"], y, marker="x", label="max", zorder=3)
    ax.set_yticks(y, order)
    ax.set_xscale("log")
    ax.set_xlabel("time per tick [us] (log)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("mpc per-tick time by QP back end")
    plots.save(fig, fig_path)
    parts.append(ctx.link("backends.png", "Per-tick time of mpc by QP back end"))
    return parts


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
