"""Whole-body validation: the cart-table ZMP error against the multibody ZMP error of the
same patterns executed by a robot, as far as the numbers hold.

``[report]``: ``subject`` (the cart-table method the correction starts from),
``compensated`` (its two-stage correction, ``kajita-2stage``) and ``baseline`` (the
pattern whose multibody error is the common mode: the exact solution; without it the
ranking after the common mode, the gap sweep and the stepped comparison are left out).
The section states the conditions of the execution, then the spread between the
generators against the model gap common to all of them (:data:`BAND_M`), then a ranking
test after that common mode is removed: row by row per scenario, each pattern's
multibody error minus that of the baseline pattern, set against its cart-table error
minus the baseline's (Kendall's tau per scenario over the patterns whose multibody excess
is resolved, beyond :data:`RESOLVED_FRACTION` of the baseline's multibody error). Then
the gap against the walk (the baseline's runs on plan files: stride and single-support
time, read from the plans) and against the swing clearance (its runs at other
clearances), the two-stage gain, its gain when designed at another swing
clearance than it is executed with, and on stepped walks the baseline's multibody error
beside the correction's. Every number is computed from the rows.
See ``docs/methods.md#whole-body-validation``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from zmpbench.metrics import realized_zmp
from zmpbench.model import CartTable
from zmpbench.plans import CONVENTIONS
from zmpbench.report import drawing, plots
from zmpbench.report.blocks import Block, Table, Text
from zmpbench.report.context import SectionContext
from zmpbench.report.sections import multibody_corrections as corrections
from zmpbench.report.spec import ReportSpec
from zmpbench.report.tables import (
    MM,
    aggregate,
    base_name,
    convention_of,
    extras_column,
    fmt_mm,
    ok_rows,
    stem_of,
    swing_clearance_of,
)
from zmpbench.report.trajectories import saved_rows
from zmpbench.robots.swing import CLEARANCE_M

#: the side-by-side table: results column -> title (errors at the worst scenario)
COLUMNS = {
    "zmp_realized_max_m": "cart-table ZMP max [mm]",
    "zmp_multibody_max_m": "multibody ZMP max [mm]",
    "zmp_realized_rms_m": "cart-table ZMP RMS [mm]",
    "zmp_multibody_rms_m": "multibody ZMP RMS [mm]",
    "zmp_model_gap_max_m": "multibody - cart-table max [mm]",
    "support_violation_max_m": "support violation, cart-table [mm]",
    "support_violation_multibody_max_m": "support violation, multibody [mm]",
    "ik_residual_max_m": "IK residual max [mm]",
    "wholebody_ms": "whole-body evaluation [ms]",
}
#: the time span of the ZMP figures [s]
WINDOW_S = 2.4
#: Kendall's tau from which the ranking is said to survive (at most 1 pair in 10 swaps)
SURVIVES_TAU = 0.8
#: patterns whose multibody error is within this distance [m] of the median one are
#: "within the band" of each other
BAND_M = 5e-3
#: a multibody excess over the baseline's within this fraction of the baseline's error
#: is not resolved (the findings' tie rule)
RESOLVED_FRACTION = 0.02


def build(rows: pd.DataFrame, ctx: SectionContext, spec: ReportSpec) -> list[Block]:
    ok = ok_rows(rows)
    ok = ok[ok["zmp_multibody_max_m"].notna()]
    if ok.empty:
        reasons = sorted(set(rows["error"].dropna()) - {""})
        why = f" ({reasons[0]})" if reasons else ""
        return [Text(f"No whole-body run completed here{why}.")]
    # the gap sweep: plan files and swing clearances other than the default, apart
    swept = ok["scenario"].str.startswith("file:")
    swept |= ~np.isclose(swing_clearance_of(ok), CLEARANCE_M)
    default = ok["params"].isin(["{}", None]) | (ok["generator"] != spec.compensated)
    main, sweep = ok[~swept & default], ok[swept]
    baseline = spec.baseline
    out: list[Block] = [Text(_overview(ok, baseline))]
    for convention in CONVENTIONS:
        sel = main[main["scenario"].map(convention_of) == convention]
        if sel.empty:
            continue
        out.append(Text(_spread(sel, spec, convention)))
        worst = aggregate(sel, "generator", COLUMNS)
        n_sc = sel["scenario"].nunique()
        out.append(
            Table(
                f"Worst case over the {n_sc} {convention} scenarios, per generator (whole-body "
                "evaluation time: median).",
                worst.reset_index(),
            )
        )
        excess = common_mode_removed(sel, spec)
        if excess is not None:
            out.append(
                Table(
                    f"Multibody ZMP error (max) minus `{baseline}`'s, per {convention} scenario "
                    "[mm]: the common mode removed row by row.",
                    excess,
                )
            )
        out.append(Text(_ranking(sel, spec, convention)))
    if baseline is not None:
        out += corrections.gap_sweep(
            pd.concat([main, sweep]).query("generator == @baseline"), ctx, baseline
        )
    out += corrections.two_stage(main, spec)
    at_default = np.isclose(swing_clearance_of(ok), CLEARANCE_M)  # executed at the default
    out += corrections.design_mismatch(ok[(ok["generator"] == spec.compensated) & at_default], spec)
    out += corrections.stepped(main, spec)
    out += _figures(main, ctx, spec)
    return out


def _overview(ok: pd.DataFrame, baseline: str | None) -> str:
    robot = ok["robot"].iloc[0]
    height = ok["com_height_m"].iloc[0]
    ticks = ok["n_samples"].astype(float)
    per_tick_us = (ok["wholebody_ms"] / ticks * 1e3).median()
    longest = ok.loc[ticks.idxmax()]
    largest = ok.loc[ok["zmp_model_gap_max_m"].idxmax()]
    other = ~np.isclose(swing_clearance_of(ok), CLEARANCE_M)
    varied = " (other clearances in the sweep of the gap below)" if other.any() else ""
    return (
        f"{len(ok)} patterns executed by `{robot}` at the cart-table CoM height "
        f"{height:.4f} m (its nominal posture's). Conditions: the inverse kinematics holds "
        "the whole-body CoM at the pattern and at that constant height, so the vertical "
        "term of the multibody ZMP is zero and the gap is the horizontal momentum the "
        "cart-table leaves out; the torso, arms and head are held at their nominal "
        "angles (no arm swing), the base upright; the swing feet follow a fixed profile "
        f"of {CLEARANCE_M * 100:g} cm clearance{varied}. The whole-body evaluation (swing feet, "
        f"inverse kinematics, multibody ZMP) takes {per_tick_us:.0f} us per tick (median), "
        f"{longest['wholebody_ms'] / 1e3:.2f} s for the longest walk "
        f"({int(longest['n_samples'])} ticks); the largest IK residual of any run is "
        f"{ok['ik_residual_max_m'].max():.2g} m. The multibody ZMP differs from the "
        f"cart-table ZMP of the same CoM positions by "
        f"{fmt_mm(ok['zmp_model_gap_max_m'].min())} to "
        f"{fmt_mm(largest['zmp_model_gap_max_m'])} (max over a walk), the largest on "
        f"`{largest['scenario']}`." + _upper_body(ok, baseline)
    )


def _upper_body(ok: pd.DataFrame, baseline: str | None) -> str:
    """What part of the gap the upper body makes (the extras ``gap_upper_body_*`` of the
    baseline's runs on the named ramped walks), "" where the rows do not have them."""
    sel = ok[(ok["generator"] == baseline) & ~ok["scenario"].str.startswith("file:")]
    sel = sel[np.isclose(swing_clearance_of(sel), CLEARANCE_M)]
    sel = sel[sel["scenario"].map(convention_of) == "ramped"]
    at = extras_column(sel, "gap_upper_body_at_worst_m", np.nan)
    size = extras_column(sel, "gap_at_worst_m", np.nan)
    share = extras_column(sel, "gap_upper_body_share", np.nan)
    if at.isna().all():
        return ""
    parts = [
        f"`{base_name(sc)}` {fmt_mm(a)} of {fmt_mm(g)}"
        for sc, a, g in zip(sel["scenario"], at, size, strict=True)
        if np.isfinite(a)
    ]
    return (
        " The gap is not the legs' swing alone: with the CoM held on the pattern, "
        "the upper body (base, torso, arms, head) translates against the swinging legs, "
        f"and its angular momentum about the CoM makes, on `{baseline}`'s ramped walks at "
        "the sample of the largest gap, " + ", ".join(parts) + " (its share of the gap over "
        f"the walk, by projection: {share.min():.0%} to {share.max():.0%}); the legs' "
        "own angular momentum the rest."
    )


def _spread(sel: pd.DataFrame, spec: ReportSpec, convention: str) -> str:
    """The spread of the cart-table patterns' multibody errors against the common gap."""
    patterns = sel[sel["generator"] != spec.compensated]
    worst = patterns.groupby("generator")[["zmp_multibody_max_m", "zmp_model_gap_max_m"]].max()
    body = worst["zmp_multibody_max_m"]
    median = float(body.median())
    band = body[(body - median).abs() <= BAND_M]
    pairs = []
    for _, runs in patterns.groupby("scenario"):
        rms = runs.set_index("generator")["zmp_multibody_rms_m"].to_numpy(dtype=float)
        i, j = np.triu_indices(len(rms), k=1)
        pairs.append(np.abs(rms[i] - rms[j]))
    diffs = np.concatenate(pairs) if pairs else np.array([np.nan])
    most = 2 * len(band) >= len(body)
    head = "differ little next to" if most else "differ by more than a band around"
    within = f"{fmt_mm(band.min())} to {fmt_mm(band.max())}; " if len(band) else ""
    return (
        f"**On {convention} walks the generators {head} the common gap.** "
        f"{len(band)} of {len(body)} cart-table patterns have a worst multibody ZMP error "
        f"within {fmt_mm(BAND_M)} of the median ({within}all: {fmt_mm(body.min())} to "
        f"{fmt_mm(body.max())}), under "
        f"a gap between the multibody and the cart-table ZMP of the same CoM of "
        f"{fmt_mm(worst['zmp_model_gap_max_m'].median())} (median over the patterns of "
        f"the worst-case gap) common to them all. Their multibody RMS errors differ "
        f"pairwise by {fmt_mm(np.median(diffs))} (median over pairs and scenarios; at most "
        f"{fmt_mm(np.max(diffs))})."
    )


def common_mode_removed(sel: pd.DataFrame, spec: ReportSpec) -> pd.DataFrame | None:
    """Per cart-table generator and scenario: its multibody ZMP error (max) minus that of
    ``baseline`` on the same scenario [mm], with the same for the cart-table error in
    the last column (worst over scenarios of the row-by-row difference); None without the
    baseline's rows."""
    baseline = spec.baseline
    patterns = sel[sel["generator"] != spec.compensated]
    excess = _excess(patterns, baseline)
    if excess is None:
        return None
    body = excess.pivot_table(index="generator", columns="scenario", values="body") * MM
    body.columns = [base_name(c) for c in body.columns]
    cart = excess.groupby("generator")["cart"].max() * MM
    body[f"cart-table minus `{baseline}`, worst [mm]"] = cart
    return body.drop(index=baseline, errors="ignore").reset_index()


def _excess(rows: pd.DataFrame, baseline: str | None) -> pd.DataFrame | None:
    """Rows with ``body`` and ``cart``: the multibody and cart-table (realized) errors
    (max) minus the baseline's on the same scenario [m], and ``floor``: the fraction of
    the baseline's multibody error below which an excess is not resolved [m]."""
    base = rows[rows["generator"] == baseline].set_index("scenario")
    if baseline is None or base.empty:
        return None
    on = rows[rows["scenario"].isin(base.index)]
    ref_body = on["scenario"].map(base["zmp_multibody_max_m"])
    ref_cart = on["scenario"].map(base["zmp_realized_max_m"])
    return on.assign(
        body=on["zmp_multibody_max_m"] - ref_body,
        cart=on["zmp_realized_max_m"] - ref_cart,
        floor=RESOLVED_FRACTION * ref_body,
    )


def ranking(cart: np.ndarray, body: np.ndarray) -> dict[str, float]:
    """Rank agreement of generators by their cart-table errors ``cart`` and multibody
    errors ``body`` (n,): Kendall's tau, Spearman's rho, swapped pairs out of all pairs."""
    i, j = np.triu_indices(len(cart), k=1)
    swapped = int(np.sum(np.sign(cart[i] - cart[j]) * np.sign(body[i] - body[j]) < 0))
    return {
        "tau": float(stats.kendalltau(cart, body).statistic),
        "rho": float(stats.spearmanr(cart, body).statistic),
        "swapped": swapped,
        "pairs": len(i),
    }


def _ranking(sel: pd.DataFrame, spec: ReportSpec, convention: str) -> str:
    """The ranking test after the common mode is removed: per scenario, Kendall's tau
    between the cart-table and the multibody excess over the baseline of the patterns
    whose multibody excess is resolved."""
    baseline = spec.baseline
    ranked = sel[sel["generator"] != spec.compensated]
    excess = _excess(ranked, baseline)
    if excess is None or ranked["generator"].nunique() < 3:
        return f"Too few generators on {convention} references to rank."
    taus, resolved, total = [], [], 0
    for _, runs in excess.groupby("scenario"):
        runs = runs[runs["generator"] != baseline]
        total = max(total, len(runs))
        keep = runs[runs["body"].abs() > runs["floor"]]
        resolved.append(len(keep))
        if len(keep) >= 3:
            taus.append(ranking(keep["cart"].to_numpy(), keep["body"].to_numpy())["tau"])
    n_sc = excess["scenario"].nunique()
    body = excess[excess["generator"] != baseline]["body"]
    head = (
        f"Ranking with the common mode removed ({convention}; each pattern's multibody error "
        f"minus `{baseline}`'s on the same scenario, against its cart-table error minus "
        f"`{baseline}`'s): the multibody excess ranges from {fmt_mm(body.min())} to "
        f"{fmt_mm(body.max())}; it is resolved (beyond {RESOLVED_FRACTION:.0%} of "
        f"`{baseline}`'s multibody error) for {min(resolved)} to {max(resolved)} of the "
        f"{total} patterns per scenario."
    )
    if not taus:
        return head + " Too few resolved patterns to rank."
    tau = np.array(taus)
    verdict = "agree" if tau.min() >= SURVIVES_TAU else "do not agree"
    return head + (
        f" Over them, Kendall's tau between the two excesses is {tau.min():.2f} to "
        f"{tau.max():.2f} over {len(tau)} of {n_sc} scenarios: the two rankings {verdict} "
        f"(agreement: tau >= {SURVIVES_TAU}). A lower cart-table error can give a larger "
        "multibody error here: a pattern's own departure from the reference partly "
        "offsets or adds to the common gap at its worst sample."
    )


def _figures(ok: pd.DataFrame, ctx: SectionContext, spec: ReportSpec) -> list[Block]:
    out: list[Block] = []
    for scenario, group in ok.groupby("scenario", sort=False):
        runs = saved_rows(group, ctx, "zmp_multibody")
        if not runs:
            continue
        filename = f"{stem_of(scenario)}-multibody.png"
        title = (
            f"{scenario}: ZMP errors, cart-table and multibody, on `{runs[0][0]['robot']}` "
            f"({WINDOW_S:g} s from 40 % of the walk)"
        )
        _zmp_figure(runs, ctx.figure_path(filename), title)
        out.append(ctx.figure(filename, title))
    return out


def _zmp_figure(runs: list[tuple[pd.Series, dict]], path: Path, title: str) -> None:
    """Each run's reference minus cart-table (realized) ZMP (dashed) and reference minus
    multibody ZMP (solid) [mm] against time, x and y, over :data:`WINDOW_S` from 40 % of
    the walk (three steps): the errors on a scale where the runs can be told apart."""
    fig, axes = plots.plt.subplots(2, 1, figsize=(13, 6.5), sharex=True)
    t = runs[0][1]["t"]
    start = 0.4 * t[-1]
    sel = (t >= start) & (t <= start + WINDOW_S)
    for i, ax in enumerate(axes):
        ax.axhline(0.0, color="k", lw=0.8, label="reference ZMP (zero error)")
        for j, (row, data) in enumerate(runs):
            model = CartTable(com_height_m=float(row["com_height_m"]), dt_s=float(row["dt_s"]))
            cart = np.full((len(t), 2), np.nan)
            cart[1:-1] = realized_zmp(model, data["com"][:, 0, :])
            name = row["generator"] + (
                "" if row["params"] in ("{}", None) else f" {json.loads(row['params'])}"
            )
            ref = data["zmp_ref"][sel, i]
            ax.plot(t[sel], (ref - cart[sel, i]) * MM, color=f"C{j}", lw=1.0, ls="--",
                    label=f"{name}: reference - cart-table ZMP")  # fmt: skip
            ax.plot(t[sel], (ref - data["zmp_multibody"][sel, i]) * MM, color=f"C{j}", lw=1.3,
                    label=f"{name}: reference - multibody ZMP")  # fmt: skip
        ax.set_ylabel(f"{plots.AXIS_NAMES[i]} error [mm]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    drawing.save(fig, path)
