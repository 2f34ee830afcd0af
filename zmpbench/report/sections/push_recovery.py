"""Push recovery: the largest kick each generator survives, per loop mode, direction and
phase (docs/methods.md#push-recovery).

Per loop mode: a table of ``kick_max_m_s`` (generator x direction/phase, the smaller of
the walks' values where there are several), a grouped-bar figure of every generator's
recovery region, the generators that survive the largest kicks (ties within the
bisection's resolution) and, where ``[report]`` names a ``subject`` (a constraint-aware
MPC) and a ``baseline`` (preview control), whether the subject in feedback survives kicks
the baseline does not (Wieber 2006); where it names ``stepping`` (a generator that places
its own footsteps), whether that one in feedback survives larger kicks than every
fixed-footstep method in any mode (Herdt 2010). Every number is computed from the rows.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from zmpbench.push import DEFAULT_RESOLUTION_M_S, DIRECTIONS, PHASES
from zmpbench.report import plots
from zmpbench.report.blocks import Block, Table, Text
from zmpbench.report.context import SectionContext
from zmpbench.report.spec import ReportSpec

#: loop modes in the order they are shown
MODES = ("stabilizer", "feedback")


def cells(rows: pd.DataFrame) -> pd.DataFrame:
    """The push rows that completed, one column ``cell`` ('forward / single', ...)."""
    ok = rows[(rows["status"] == "ok") & rows["kick_max_m_s"].notna()].copy()
    ok["cell"] = ok["push_direction"] + " / " + ok["push_phase"]
    return ok


def cell_order(present: pd.Index) -> list[str]:
    """The cells in :data:`DIRECTIONS` x :data:`PHASES` order, those present."""
    order = [f"{d} / {p}" for d in DIRECTIONS for p in PHASES]
    return [c for c in order if c in set(present)]


def kick_table(ok: pd.DataFrame) -> pd.DataFrame:
    """generator x cell: the smallest ``kick_max_m_s`` over the walks [m/s]."""
    table = ok.pivot_table(index="generator", columns="cell", values="kick_max_m_s", aggfunc="min")
    return table[cell_order(table.columns)]


def resolution(ok: pd.DataFrame) -> float:
    """The bisection's resolution [m/s]: the largest of the rows' (default 0.01 m/s)."""
    return DEFAULT_RESOLUTION_M_S


def most_robust(table: pd.DataFrame, tol_m_s: float) -> tuple[list[str], pd.Series]:
    """The generators whose mean largest kick over the cells is within ``tol_m_s`` of the
    best, best first, and every generator's mean [m/s]."""
    score = table.mean(axis=1).sort_values(ascending=False)
    best = score.iloc[0]
    return [g for g, v in score.items() if v >= best - tol_m_s - 1e-12], score


def wieber_counts(ok: pd.DataFrame, subject: str, baseline: str, tol_m_s: float) -> pd.DataFrame:
    """Per mode of ``baseline``: in how many (walk, direction, phase) cases ``subject`` in
    feedback mode survives a larger kick than it (by more than ``tol_m_s``), a smaller
    one, or the same, with the largest and the mean difference [m/s]."""
    keys = ["scenario", "push_direction", "push_phase"]
    mine = ok[(ok["generator"] == subject) & (ok["loop"] == "feedback")]
    mine = mine.set_index(keys)["kick_max_m_s"]
    out = []
    for mode in MODES:
        theirs = ok[(ok["generator"] == baseline) & (ok["loop"] == mode)]
        diff = (mine - theirs.set_index(keys)["kick_max_m_s"]).dropna()
        if diff.empty:
            continue
        more, less = int((diff > tol_m_s).sum()), int((diff < -tol_m_s).sum())
        base = float(theirs["kick_max_m_s"].mean())
        out.append(
            {
                "mode": mode,
                "baseline_mean": base,
                "larger": more,
                "smaller": less,
                "same": len(diff) - more - less,
                "max_gain": float(diff.max()),
                "mean_gain": float(diff.mean()),
            }
        )
    return pd.DataFrame(out)


def wieber(ok: pd.DataFrame, subject: str, baseline: str, tol_m_s: float) -> str | None:
    """Whether ``subject`` in feedback mode survives kicks ``baseline`` does not (Wieber
    2006): it reproduces where, against the baseline in every mode, the subject survives
    a larger kick in more cases than a smaller or the same one; None without both."""
    counts = wieber_counts(ok, subject, baseline, tol_m_s)
    if counts.empty:
        return None
    holds = counts["larger"] > counts["smaller"] + counts["same"]
    parts = [
        f"against `{baseline}` in {r.mode} mode it {'holds' if h else 'does not hold'}: "
        f"`{subject}` in feedback survives a larger kick in {r.larger} of "
        f"{r.larger + r.smaller + r.same} cases, a smaller one in {r.smaller} and the same "
        f"(within {tol_m_s:g} m/s) in {r.same}, by {r.mean_gain:+.3f} m/s on average "
        f"({100 * r.mean_gain / r.baseline_mean:+.0f} % of the baseline's "
        f"{r.baseline_mean:.3f} m/s; largest gain {r.max_gain:+.2f} m/s)"
        for r, h in zip(counts.itertuples(), holds, strict=True)
    ]
    verdict = (
        "reproduces"
        if holds.all()
        else "reproduces in part"
        if holds.any()
        else "does not reproduce"
    )
    return (
        "Wieber 2006's claim (constraint-aware MPC re-solved from the measured state "
        f"survives kicks that preview control does not) {verdict} here; "
        + "; ".join(parts)
        + f". `{subject}` and `{baseline}` keep the planned footsteps, so the edge of the "
        "stance foot bounds the ZMP either can apply."
    )


def herdt_table(ok: pd.DataFrame, stepping: str) -> pd.DataFrame:
    """Per (walk, direction, phase) case where ``stepping`` ran in feedback mode: its
    largest kick, the largest of every other generator in any mode (the fixed-footstep
    methods) and which one that is, and the difference [m/s]."""
    keys = ["scenario", "push_direction", "push_phase"]
    mine = ok[(ok["generator"] == stepping) & (ok["loop"] == "feedback")]
    fixed = ok[ok["generator"] != stepping].copy()
    if mine.empty or fixed.empty:
        return pd.DataFrame()
    fixed["method"] = fixed["generator"] + " (" + fixed["loop"] + ")"
    best = fixed.loc[fixed.groupby(keys)["kick_max_m_s"].idxmax()].set_index(keys)
    table = mine.set_index(keys)[["kick_max_m_s"]].rename(columns={"kick_max_m_s": stepping})
    table = table.join(best[["kick_max_m_s", "method"]], how="inner")
    table = table.rename(columns={"kick_max_m_s": "best fixed", "method": "best fixed method"})
    table["gain"] = table[stepping] - table["best fixed"]
    return table.reset_index().rename(
        columns={"scenario": "walk", "push_direction": "direction", "push_phase": "phase"}
    )


def herdt(table: pd.DataFrame, stepping: str, tol_m_s: float) -> str | None:
    """Herdt 2010's claim on :func:`herdt_table`: adapting the footsteps survives larger
    kicks than every fixed-footstep method; it reproduces where that holds in every case
    (by more than ``tol_m_s``), in part where in some; None without a case."""
    if table.empty:
        return None
    gain = table["gain"]
    larger, smaller = int((gain > tol_m_s).sum()), int((gain < -tol_m_s).sum())
    same, cases = len(gain) - larger - smaller, len(gain)
    verdict = (
        "reproduces"
        if larger == cases
        else "reproduces in part"
        if larger
        else "does not reproduce"
    )
    text = (
        f"Herdt 2010's claim (adapting the footsteps survives larger kicks than every "
        f"fixed-footstep method) {verdict} here: `{stepping}` in feedback survives a larger "
        f"kick than the best fixed-footstep method of the case in {larger} of {cases} "
        f"cases, a smaller one in {smaller} and the same (within {tol_m_s:g} m/s) in "
        f"{same}; by {gain.mean():+.3f} m/s on average (from {gain.min():+.2f} to "
        f"{gain.max():+.2f} m/s)."
    )
    if larger < cases:
        worse = table[gain <= tol_m_s]
        where = ", ".join(f"{r.direction} / {r.phase} on `{r.walk}`" for r in worse.itertuples())
        text += f" It does not survive a larger kick in: {where}."
    return text


def _robust_text(mode: str, best: list[str], score: pd.Series, tol: float, cases: int) -> str:
    """The finding "most robust to pushes" of one mode, ties named as such."""
    mean = f"on average over the {cases} direction/phase cases"
    if len(best) == len(score) and len(score) > 1:
        return (
            f"Most robust to pushes in {mode} mode: no generator stands out; all "
            f"{len(score)} are tied within {tol:g} m/s, surviving {score.iloc[-1]:.3f} to "
            f"{score.iloc[0]:.3f} m/s {mean}."
        )
    names = ", ".join(f"`{g}`" for g in best)
    tied = f" (tied within {tol:g} m/s)" if len(best) > 1 else ""
    return (
        f"Most robust to pushes in {mode} mode: {names}{tied}, surviving "
        f"{score.iloc[0]:.3f} m/s {mean}; the least, `{score.index[-1]}`, "
        f"{score.iloc[-1]:.3f} m/s."
    )


def recovery_bars(tables: dict[str, pd.DataFrame], path, title: str) -> None:
    """One panel per loop mode: grouped bars, a group per cell (direction / phase), a bar
    per generator (legend), the largest kick survived [m/s]."""
    fig, axes = plots.plt.subplots(len(tables), 1, figsize=(11, 3.4 * len(tables)), squeeze=False)
    names = sorted({g for t in tables.values() for g in t.index})
    width = 0.8 / max(1, len(names))
    for ax, (mode, table) in zip(axes[:, 0], tables.items(), strict=True):
        x = np.arange(len(table.columns))
        for j, name in enumerate(names):
            if name not in table.index:
                continue
            ax.bar(
                x + (j - (len(names) - 1) / 2) * width,
                table.loc[name].to_numpy(dtype=float),
                width,
                color=f"C{j % 10}",
                hatch="//" if j >= 10 else None,
                label=name,
            )
        ax.set_xticks(x, list(table.columns), fontsize=8)
        ax.set_ylabel("largest kick survived [m/s]")
        ax.set_title(f"{mode} mode", fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    # one legend for every panel's bars: a generator run in one mode only (mpc-stepping:
    # feedback) is named too
    handles: dict = {}
    for ax in axes[:, 0]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    shown = [n for n in names if n in handles]
    axes[0, 0].legend(
        [handles[n] for n in shown], shown, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0)
    )
    fig.suptitle(title)
    plots.save(fig, path)


def build(rows: pd.DataFrame, ctx: SectionContext, spec: ReportSpec) -> list[Block]:
    if "kick_max_m_s" not in rows:
        return [Text("No push-recovery run completed here.")]
    ok = cells(rows)
    out: list[Block] = []
    unsupported = rows[rows["status"] == "unsupported"]
    if ok.empty:
        return [Text("No push-recovery run completed here.")]
    tol = resolution(ok)
    walks = ", ".join(f"`{s}`" for s in sorted(ok["scenario"].unique()))
    steps = sorted(ok["push_step"].dropna().astype(int).unique())
    tables: dict[str, pd.DataFrame] = {}
    for mode in MODES:
        sel = ok[ok["loop"] == mode]
        if sel.empty:
            continue
        table = kick_table(sel)
        tables[mode] = table
        shown = table.round(3).reset_index()
        out.append(
            Table(
                f"Largest kick survived [m/s] in {mode} mode, by direction (relative to the "
                f"stance foot) and phase of step {', '.join(map(str, steps))} (mid single or "
                f"double support); the smaller over {walks}; bisection to {tol:g} m/s.",
                shown,
            )
        )
        best, score = most_robust(table, tol)
        out.append(Text(_robust_text(mode, best, score, tol, table.shape[1])))
    if not unsupported.empty:
        names = sorted(unsupported["generator"].unique())
        out.append(
            Text(
                "Not run in feedback mode (no feedback mode: they do not receive the "
                "measured state): " + ", ".join(f"`{g}`" for g in names) + "."
            )
        )
    if spec.subject and spec.baseline:
        text = wieber(ok, spec.subject, spec.baseline, tol)
        if text:
            out.append(Text(text))
    if spec.stepping:
        table = herdt_table(ok, spec.stepping)
        if not table.empty:
            out.append(
                Table(
                    f"Largest kick survived [m/s] by `{spec.stepping}` in feedback mode (it "
                    "moves its next footsteps) against the best method that keeps the "
                    "planned footsteps, in any mode, per walk, direction and phase.",
                    table.round(3),
                )
            )
            out.append(Text(herdt(table, spec.stepping, tol)))
    if tables:
        filename = "push-recovery.png"
        title = "Largest kick survived per direction / phase (smaller over the walks)"
        recovery_bars(tables, ctx.figure_path(filename), title)
        out.append(ctx.figure(filename, title))
    return out
