"""Does it walk in physics? The patterns executed by a robot in MuJoCo, open loop and
under the admittance stabilizer: which walk, their CoP against the reference and the
multibody ZMP, margins, torques, slip, tilt and the simulation's cost.

``[report]``: ``subject`` (optional; the generator whose saved runs draw the figure
first) and ``compensated`` (optional; a generator corrected on the multibody model, whose
CoP errors are also compared apart from the cart-table generators'). Whether the
generators can be told apart under the stabilizer is computed from
the rows: the spread of the CoP error across the generators that walked a scenario,
against the error itself. See ``docs/methods.md#physics``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from zmpbench.report import plots
from zmpbench.report.blocks import Block, Table, Text
from zmpbench.report.context import SectionContext
from zmpbench.report.spec import ReportSpec
from zmpbench.report.tables import MM, ok_rows, stem_of
from zmpbench.report.trajectories import saved_rows

#: the per-generator table: column -> (title, aggregate over scenarios, scale)
COLUMNS = {
    "cop_ref_rms_m": ("CoP - reference RMS [mm]", "median", MM),
    "cop_ref_p95_m": ("CoP - reference p95 [mm]", "max", MM),
    "cop_multibody_rms_m": ("CoP - multibody RMS [mm]", "median", MM),
    "com_tracking_rms_m": ("CoM tracking RMS [mm]", "median", MM),
    "com_tracking_max_m": ("CoM tracking max [mm]", "max", MM),
    "cop_margin_min_m": ("CoP margin min [mm]", "min", MM),
    "cop_outside_s": ("CoP outside [s]", "max", 1.0),
    "torque_saturation_frac": ("torque saturated [%]", "max", 100.0),
    "foot_slip_max_m": ("foot slip max [mm]", "max", MM),
    "tilt_max_deg": ("tilt max [deg]", "max", 1.0),
    "physics_s_per_s": ("wall s per simulated s", "median", 1.0),
    "physics_cpu_s_per_s": ("CPU s per simulated s", "median", 1.0),
}
#: why the section draws no strip of rendered frames: no row keeps configurations
NO_FRAMES = (
    "No strip of rendered frames: no row here keeps the simulated configurations of a walk "
    "(the runs whose trajectories are saved keep a few in their extras)."
)
#: the spread of the CoP error across generators, as a share of its median, below which
#: they are called indistinguishable
INDISTINGUISHABLE_SHARE = 0.1


def _physics_rows(rows: pd.DataFrame) -> pd.DataFrame:
    return ok_rows(rows)[lambda f: f["fell"].notna()]


def build(rows: pd.DataFrame, ctx: SectionContext, spec: ReportSpec) -> list[Block]:
    ok = _physics_rows(rows)
    out: list[Block] = []
    skipped = rows[rows["status"].isin(["skipped", "unsupported"]) & rows["error"].notna()]
    kicks = _kick_rows(rows)
    if ok.empty and kicks.empty:
        reasons = sorted(set(rows["error"].dropna()) - {""})
        why = f" ({reasons[0]})" if reasons else ""
        return [Text(f"No physics run completed here{why}.")]
    if not ok.empty:
        out += _executions(ok, rows, spec)
    if not skipped.empty:
        reasons = skipped.groupby(["robot", "scenario"])["error"].first().reset_index()
        out.append(Table("Rows not run here (skipped or out of a robot's reach) and why.", reasons))
    if not kicks.empty:
        out.append(
            Table(
                "Kicks: the largest CoM velocity kick survived in physics (MuJoCo, under the "
                "stabilizer) and, for the same pattern, kick and bisection, on the cart-table "
                "in stabilizer mode [m/s].",
                _kick_table(kicks),
            )
        )
        out.append(Text(_kick_sentence(kicks)))
    out += _figures(ok, ctx, spec)
    out += _frame_strip(ok, ctx, spec)
    return out


def _frame_strip(ok: pd.DataFrame, ctx: SectionContext, spec: ReportSpec) -> list[Block]:
    """A strip of rendered frames of one walk: the first run that keeps configurations
    (``frames`` in its extras; the subject's first, under the stabilizer first), drawn by
    :func:`zmpbench.robots.render.render_frames` where offscreen rendering works."""
    candidates = []
    for _, row in ok.iterrows():
        extras = json.loads(row["extras"]) if isinstance(row["extras"], str) else {}
        if extras.get("frames"):
            rank = (row["generator"] != spec.subject, row["stabilizer"] == "open")
            candidates.append((rank, row, extras["frames"]))
    if not candidates:
        return [Text(NO_FRAMES)]
    _, row, frames = min(candidates, key=lambda c: c[0])
    from zmpbench.errors import MissingDependency
    from zmpbench.robots import get_robot
    from zmpbench.robots.render import RenderUnavailable, render_frames

    try:
        images = render_frames(get_robot(row["robot"]), frames["q"])
    except (MissingDependency, RenderUnavailable) as exc:
        return [Text(f"No strip of rendered frames: {exc}.")]
    fig, axes = plots.plt.subplots(1, len(images), figsize=(2.0 * len(images), 3.0))
    for ax, image, t in zip(np.atleast_1d(axes), images, frames["t_s"], strict=True):
        ax.imshow(image)
        ax.set_title(f"t = {t:.2f} s", fontsize=8)
        ax.axis("off")
    title = (
        f"`{row['generator']}` on {row['scenario']}, `{row['robot']}` in MuJoCo "
        f"({_mode_name(row['stabilizer'])}): the simulated configurations over the walk"
    )
    filename = f"{row['robot']}-{stem_of(row['scenario'])}-frames.png"
    plots.save(fig, ctx.figure_path(filename))
    return [ctx.figure(filename, title)]


def _executions(ok: pd.DataFrame, rows: pd.DataFrame, spec: ReportSpec) -> list[Block]:
    """The overview, the walks that complete and the per-generator tables of the
    executions (rows with ``fell``), and whether the generators can be told apart."""
    out: list[Block] = [Text(_overview(ok, rows))]
    out.append(Table("Which walks complete, per robot, mode and generator.", _walks(ok)))
    for (robot, stabilizer), group in ok.groupby(["robot", "stabilizer"], sort=True):
        out.append(
            Table(
                f"`{robot}`, {_mode_name(stabilizer)}: per generator over its scenarios "
                "(RMS and cost: median; p95, max, saturation, slip, tilt: worst; margin: "
                "smallest); a run that fell counts up to its fall.",
                _per_generator(group),
            )
        )
    out.append(Text(_distinguishable(ok, spec.compensated)))
    return out


def _kick_rows(rows: pd.DataFrame) -> pd.DataFrame:
    if "kick_max_cart_table_m_s" not in rows:
        return rows.iloc[:0]
    return ok_rows(rows)[lambda f: f["kick_max_m_s"].notna()]


def _kick_table(kicks: pd.DataFrame) -> pd.DataFrame:
    table = kicks.assign(
        physics=kicks["kick_max_m_s"],
        cart=kicks["kick_max_cart_table_m_s"],
    )
    table = table.assign(ratio=table["physics"] / table["cart"])
    columns = ["robot", "scenario", "generator", "push_direction", "kick_t_s", "physics"]
    columns += ["cart", "ratio", "kick_trials"]
    return (
        table[columns]
        .rename(
            columns={
                "push_direction": "direction",
                "kick_t_s": "kick at [s]",
                "physics": "in physics",
                "cart": "cart-table",
                "ratio": "physics / cart-table",
                "kick_trials": "physics trials",
            }
        )
        .sort_values(["robot", "scenario", "direction", "generator"])
        .reset_index(drop=True)
    )


def _resolution(kicks: pd.DataFrame) -> str:
    """The bisection's bracket and resolution, from the rows' extras (one for all, or
    nothing)."""
    brackets = set()
    for extras in kicks["extras"]:
        bracket = (json.loads(extras) if isinstance(extras, str) else {}).get("kick_bracket_m_s")
        brackets.add(tuple(bracket) if bracket else None)
    if len(brackets) != 1 or None in brackets:
        return ""
    top, step = brackets.pop()
    return f" (bisected in [0, {top:g}] m/s to {step:g} m/s)"


def _kick_sentence(kicks: pd.DataFrame) -> str:
    """What the kick table says, per direction, computed from the rows."""
    parts = []
    for direction, group in kicks.groupby("push_direction", sort=True):
        both = group.dropna(subset=["kick_max_cart_table_m_s"])
        phys, cart = both["kick_max_m_s"], both["kick_max_cart_table_m_s"]
        n = len(both)
        if n == 0:
            continue
        more, less = int((phys > cart).sum()), int((phys < cart).sum())
        which = f"`{both['generator'].iloc[0]}`" if n == 1 else f"each of the {n} generators"
        if more == n:
            verdict = f"more than on the cart-table for {which}"
        elif less == n:
            verdict = f"less than on the cart-table for {which}"
        elif more + less == 0:
            verdict = f"as much as on the cart-table for {which}"
        else:
            verdict = (
                f"more than on the cart-table for {more}, less for {less} and as much for "
                f"{n - more - less} of the {n} generators"
            )
        parts.append(
            f"kicked {direction}, {_span(phys)} m/s in physics against {_span(cart)} m/s on "
            f"the cart-table: {verdict}"
        )
    if not parts:
        return "No kick was bisected on the cart-table beside physics."
    robots = ", ".join(f"`{r}`" for r in sorted(kicks["robot"].unique()))
    return (
        f"On {robots}{_resolution(kicks)}, {'; '.join(parts)}. Survived in physics: no fall "
        "to the end of the walk; on the cart-table: no fall and the CoM at rest over the "
        "last ZMP at the end (the push-recovery criterion)."
    )


def _span(values: pd.Series) -> str:
    lo, hi = values.min(), values.max()
    return f"{lo:.2f}" if abs(hi - lo) < 5e-3 else f"{lo:.2f}-{hi:.2f}"


def _mode_name(stabilizer: str) -> str:
    return "open loop (joint PD)" if stabilizer == "open" else f"stabilizer `{stabilizer}`"


def _overview(ok: pd.DataFrame, rows: pd.DataFrame) -> str:
    walked = ok[~ok["fell"].astype(bool)]
    cost = ok["physics_s_per_s"].median()
    cpu = ok["physics_cpu_s_per_s"].median()
    failed = rows[rows["status"] == "failed"]
    fail_note = ""
    if not failed.empty:
        fail_note = f" {len(failed)} runs failed (e.g. {failed['error'].iloc[0]})."
    return (
        f"{len(ok)} executions in MuJoCo on {', '.join(sorted(ok['robot'].unique()))}; "
        f"{len(walked)} walked to the end of their plan without falling.{fail_note} The "
        f"simulation (1 ms steps, the CoP from the contact forces, the stabilizer) costs "
        f"{cost:.3f} s of wall time per simulated second (median over runs; "
        f"{ok['physics_s_per_s'].max():.3f} at most) and {cpu:.3f} s of CPU time (median): "
        "where the two differ, the machine was shared with other work."
    )


def _walks(ok: pd.DataFrame) -> pd.DataFrame:
    table = []
    for (robot, stabilizer, generator), group in ok.groupby(
        ["robot", "stabilizer", "generator"], sort=True
    ):
        fell = group["fell"].astype(bool)
        table.append(
            {
                "robot": robot,
                "mode": stabilizer,
                "generator": generator,
                "walked": f"{int((~fell).sum())} of {len(group)}",
                "earliest fall [s]": group.loc[fell, "fall_time_s"].min() if fell.any() else None,
                "steps completed (min)": int(group["steps_completed"].min()),
            }
        )
    return pd.DataFrame(table)


def _per_generator(group: pd.DataFrame) -> pd.DataFrame:
    out = {}
    for column, (title, how, scale) in COLUMNS.items():
        out[title] = group.groupby("generator")[column].agg(how) * scale
    return pd.DataFrame(out).reset_index()


def _distinguishable(ok: pd.DataFrame, compensated: str | None = None) -> str:
    stab = ok[(ok["stabilizer"] != "open") & ~ok["fell"].astype(bool)]
    if stab.empty:
        return "No run walked under the stabilizer: nothing to compare."
    out = [_spread(stab, "")]
    if compensated and compensated in set(stab["generator"]):
        rest = stab[stab["generator"] != compensated]
        out.append(_spread(rest, f" on the cart-table (all but `{compensated}`)"))
    return " ".join(out)


def _spread(stab: pd.DataFrame, which: str) -> str:
    """The verdict on the CoP errors' spread across the generators in ``stab`` (rows that
    walked under the stabilizer), per (robot, scenario)."""
    parts, shares = [], []
    for (robot, scenario), group in stab.groupby(["robot", "scenario"], sort=True):
        if group["generator"].nunique() < 2:
            continue
        err = group["cop_ref_rms_m"]
        spread = err.max() - err.min()
        shares.append(spread / err.median())
        parts.append(f"{scenario} on {robot} {spread * MM:.1f} mm of {err.median() * MM:.0f} mm")
    if not parts:
        return f"Fewer than two generators{which} walked any scenario under the stabilizer."
    worst = max(shares)
    if worst < INDISTINGUISHABLE_SHARE:
        verdict = (
            f"Under the stabilizer the generators{which} are not distinguishable in nominal "
            f"walking: their CoP errors against the reference differ by at most {worst:.0%} "
            "of the error itself on every scenario. What this stage adds for them is pass or "
            "fail, margins and pushes, not a finer ranking than the cart-table's."
        )
    else:
        verdict = (
            f"Under the stabilizer the CoP errors of the generators{which} differ by up to "
            f"{worst:.0%} of the error itself on some scenario: they can be told apart there."
        )
    return f"{verdict} Spread across them (CoP-reference RMS): {'; '.join(parts)}."


def _figures(ok: pd.DataFrame, ctx: SectionContext, spec: ReportSpec) -> list[Block]:
    out: list[Block] = []
    saved = ok[ok["trajectory_file"].map(lambda n: isinstance(n, str))]
    if saved.empty:
        return out
    order = saved["generator"].ne(spec.subject) if spec.subject else None
    if order is not None:
        saved = saved.assign(_o=order).sort_values("_o", kind="stable")
    for (robot, scenario), group in saved.groupby(["robot", "scenario"], sort=False):
        runs = saved_rows(group, ctx, "cop")
        if not runs:
            continue
        filename = f"{robot}-{stem_of(scenario)}-physics.png"
        title = (
            f"{scenario} on `{robot}` in MuJoCo: CoP, reference and multibody ZMP; base "
            "height and tilt"
        )
        _figure(runs, ctx.figure_path(filename), title)
        out.append(ctx.figure(filename, title))
    return out


def _figure(runs: list[tuple[pd.Series, dict]], path: Path, title: str) -> None:
    fig, axes = plots.plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    t = runs[0][1]["t"]
    for i in range(2):
        ax = axes[i]
        ax.plot(t, runs[0][1]["zmp_ref"][:, i], color="k", lw=1.4, label="reference ZMP")
        ax.plot(t, runs[0][1]["zmp_multibody"][:, i], color="0.5", lw=1.0, ls="--",
                label=f"{runs[0][0]['generator']}: multibody ZMP")  # fmt: skip
        for j, (row, data) in enumerate(runs):
            ax.plot(t, data["cop"][:, i], color=f"C{j}", lw=0.8, label=_label(row))
        ax.set_ylabel(f"{plots.AXIS_NAMES[i]} [m]")
        ax.grid(alpha=0.3)
    for j, (row, data) in enumerate(runs):
        axes[2].plot(t, data["base_z_tilt"][:, 0], color=f"C{j}", lw=1.0, label=_label(row))
        axes[3].plot(t, data["base_z_tilt"][:, 1], color=f"C{j}", lw=1.0, label=_label(row))
    axes[2].set_ylabel("base height [m]")
    axes[3].set_ylabel("tilt [deg]")
    for ax in axes[2:]:
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time from the start of the walk [s]")
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, ncol=2, loc="best")
    axes[2].legend(fontsize=7, ncol=2, loc="best")
    plots.save(fig, path)


def _label(row: pd.Series) -> str:
    params = "" if row["params"] in ("{}", None) else f" {json.loads(row['params'])}"
    return f"{row['generator']}{params} ({row['stabilizer']})"
