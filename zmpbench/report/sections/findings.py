"""Findings: every generator against every criterion a user chooses by, first.

The findings are a matrix, generator x criterion (:data:`CRITERIA`), each cell the
generator's value and its rank, then one sentence per criterion and the failure modes.
A criterion is declared once, in :mod:`zmpbench.report.criteria`: the builder of the
experiment whose rows hold it, how a generator's value is computed from those rows,
whether smaller or larger is better, and how two values are told apart
(:func:`rank_with_ties`):

- deterministic errors and lengths tie when within :data:`TIE_FRACTION` of each other;
- timings tie when their intervals, median +- IQR / 2 over repeats, overlap (the IQR
  measured on the same machine; no spread measured: they tie only when equal).

A generator's rank is one more than the number of generators better than it *and not
tied with it*; a rank shared by a tie reads ``=k``. A criterion whose experiment has no
rows here is left out of the matrix, and so is a generator with no cell. Every run of any
experiment whose realized ZMP or CoM error exceeds :data:`~zmpbench.results.DIVERGED_M`
is named under the matrix (:func:`failure_modes`), not only drawn in a figure. Nothing
here names a generator or types a number: change the results and the matrix changes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from zmpbench.report.blocks import Block, Table, Text, anchor
from zmpbench.report.construction import LABELS
from zmpbench.report.criteria import CRITERIA, Criterion
from zmpbench.report.tables import (
    DIVERGED_M,
    base_name,
    fmt_length,
    label,
    offline,
    ok_rows,
)
from zmpbench.scenarios import parse_scenario

#: deterministic values within this fraction of each other tie
TIE_FRACTION = 0.02


def rank_with_ties(
    values: pd.Series,
    spread: pd.Series | None = None,
    fraction: float = TIE_FRACTION,
    better: str = "lower",
) -> pd.DataFrame:
    """Ranks of ``values`` (indexed by generator; NaN left out), with ties.

    Two values tie when within ``fraction`` of the larger magnitude, or, given
    ``spread`` (an IQR per value; NaN counts as 0), when their intervals value +-
    spread / 2 overlap. A value's rank is 1 + the number of values better than it that
    do not tie with it; ``tied`` says whether another value ties with it. inf (never
    reached) ranks after every finite value and ties only with another inf.

    Returns a frame indexed like the finite-or-inf values, columns ``value``, ``rank``
    (int) and ``tied`` (bool), best first.
    """
    values = values.dropna().astype(float)
    v = values.to_numpy()
    sign = 1.0 if better == "lower" else -1.0
    if spread is not None:
        half = np.nan_to_num(spread.reindex(values.index).to_numpy(dtype=float)) / 2.0
        with np.errstate(invalid="ignore"):
            close = np.abs(v[:, None] - v[None, :]) <= half[:, None] + half[None, :]
    else:
        scale = np.maximum(np.abs(v[:, None]), np.abs(v[None, :]))
        with np.errstate(invalid="ignore"):
            close = np.abs(v[:, None] - v[None, :]) <= fraction * scale
    both_inf = np.isinf(v[:, None]) & np.isinf(v[None, :]) & (v[:, None] == v[None, :])
    close = np.where(np.isinf(v[:, None]) | np.isinf(v[None, :]), both_inf, close)
    with np.errstate(invalid="ignore"):
        better_than = sign * v[None, :] < sign * v[:, None]  # [i, j]: j is better than i
    rank = 1 + np.sum(better_than & ~close, axis=1)
    np.fill_diagonal(close, False)
    out = pd.DataFrame({"value": v, "rank": rank.astype(int), "tied": close.any(axis=1)})
    out.index = values.index
    return out.sort_values(["rank", "value"], ascending=[True, better == "lower"])


def _fmt(value: float, unit: str) -> str:
    if unit == "m":
        return fmt_length(value)
    if unit == "s":
        return f"{value:.3g} s"
    if unit == "share":
        return f"{value:.0%}"
    if unit == "m/s":
        return f"{value:.3g} m/s"
    return f"{value:.3g}"


def _cell(line: pd.Series, note: str, unit: str) -> str:
    shown = note or _fmt(line["value"], unit)
    if unit == "m" and line["value"] > DIVERGED_M:
        shown += ", diverged"
    return f"{shown} ({'=' if line['tied'] else ''}{line['rank']})"


#: zero labels that are a tautology of a definition: shown in the matrix, never ranked
UNRANKED = (LABELS["definition"], LABELS[""])


@dataclass(frozen=True)
class Column:
    """One criterion as measured: its ranks and cells, the evidence's link."""

    criterion: Criterion
    ranks: pd.DataFrame
    cells: pd.Series
    link: str
    spread_measured: bool


def evaluate(
    results: pd.DataFrame,
    experiments: Sequence[Any],
    criteria: Sequence[Criterion] = CRITERIA,
) -> list[Column]:
    """Every criterion with rows here, ranked (:func:`rank_with_ties`)."""
    out = []
    for criterion in criteria:
        rows, link = _evidence(results, experiments, criterion.builder)
        if rows.empty:
            continue
        values = criterion.values(rows)
        if values.empty or values["value"].dropna().empty:
            continue
        notes = values["note"] if "note" in values else pd.Series("", index=values.index)
        notes = notes.fillna("").astype(str)
        # a zero that is a tautology of a definition is no result: shown, not ranked
        tautology = notes.isin(UNRANKED)
        spread = values["spread"] if criterion.noise == "spread" else None
        ranks = rank_with_ties(values["value"][~tautology], spread, better=criterion.better)
        cells = pd.Series(
            {g: _cell(line, notes.get(g, ""), criterion.unit) for g, line in ranks.iterrows()}
        )
        cells = pd.concat([cells, notes[tautology].map(lambda n: f"{n}, not ranked")])
        measured = spread is not None and bool(spread.notna().any() and (spread > 0).any())
        out.append(Column(criterion, ranks, cells, link, measured))
    return out


def matrix(columns: Sequence[Column], offline_ids: Sequence[str] = ()) -> pd.DataFrame:
    """The findings matrix: one line per generator, one column per criterion, each cell
    'value (rank)' ('=rank' for a tie), empty where not measured. Generators ranked on
    at least half the criteria come first, each group by mean rank; ``offline_ids`` (plans
    of the whole walk, whose preview is not finite) are marked so."""
    table = pd.DataFrame({c.criterion.name: c.cells for c in columns})
    ranks = pd.DataFrame({c.criterion.name: c.ranks["rank"] for c in columns})
    ranks = ranks.reindex(table.index)
    few = ranks.notna().sum(axis=1) < len(columns) / 2
    order = pd.DataFrame({"few": few, "mean": ranks.mean(axis=1)}).sort_values(
        ["few", "mean"], kind="stable"
    )
    table = table.loc[order.index].fillna("")
    names = [f"{g} (offline)" if g in set(offline_ids) else g for g in table.index]
    return table.set_axis(names).rename_axis("generator").reset_index()


def sentence(column: Column) -> str:
    """One sentence per criterion: who is first, who ties with them, who is last, and
    the link to the evidence; no winner where the first place is shared."""
    c, ranks = column.criterion, column.ranks
    notes = column.cells[ranks.index].str.replace(r" \(=?\d+\)$", "", regex=True)
    first = ranks[ranks["rank"] == 1].index.tolist()
    named = ", ".join(f"`{g}` ({notes[g]})" for g in first)
    why = "within the measured IQR" if c.noise == "spread" else f"within {TIE_FRACTION:.0%}"
    if len(first) == 1:
        head = f"best {named}"
    else:
        head = f"no single best: {named} tie ({why})"
    if c.noise == "spread" and not column.spread_measured:
        head += " (no spread measured: repeats needed to tell these apart)"
    last = ranks.index[-1]
    tail = f"; last `{last}` ({notes[last]})" if last not in first else ""
    return f"**{c.name}**, {c.what}: {head}{tail}. {column.link}"


def findings_section(results: pd.DataFrame, experiments: Sequence[Any]) -> list[Block]:
    """The Findings blocks: the matrix, one sentence per criterion and the failure modes
    (empty if no criterion has data)."""
    columns = evaluate(results, experiments)
    if not columns:
        return []
    ok = ok_rows(results)
    reads_all = offline(ok) if len(ok) else pd.Series(dtype=bool)
    table = matrix(columns, [g for g, whole in reads_all.items() if whole])
    out: list[Block] = [
        Table(
            "Every generator against every criterion: value (rank; '=' a tie: within "
            f"{TIE_FRACTION:.0%} for errors and previews, within the IQR over repeats for "
            "compute); generators by mean rank, those ranked on fewer than half the "
            "criteria last. Empty: not measured.",
            table,
        )
    ]
    out += [Text(sentence(c)) for c in columns]
    failures = failure_modes(results, experiments)
    if not failures.empty:
        worst = failures.groupby("generator")["worst"].max().sort_values(ascending=False)
        named = ", ".join(f"`{g}` (up to {fmt_length(v)})" for g, v in worst.items())
        out.append(
            Text(
                f"**Failure modes above {fmt_length(DIVERGED_M)}** (realized ZMP or CoM "
                f"error: divergences, not tracking errors): {named}. Which runs:"
            )
        )
        shown = failures.assign(worst=failures["worst"].map(fmt_length))
        out.append(
            Table(
                f"Runs whose realized ZMP or CoM error exceeds {fmt_length(DIVERGED_M)}, per "
                "generator and section.",
                shown.rename(columns={"worst": "largest error"}),
            )
        )
    return out


def _evidence(
    results: pd.DataFrame, experiments: Sequence[Any], builder: str | None
) -> tuple[pd.DataFrame, str]:
    """The completed rows of the first experiment (by order) built by ``builder`` and its
    link text (every experiment's rows, no link, for None; empty rows if there is none)."""
    if builder is None:
        return ok_rows(results), ""
    for experiment in sorted(experiments, key=lambda e: getattr(e, "order", 0)):
        if experiment.report.builder != builder:
            continue
        rows = ok_rows(results[results["experiment"] == experiment.name])
        if len(rows):
            return rows, f"[{experiment.title}](#{anchor(experiment.title)})"
    return results.iloc[0:0], ""


def failure_modes(results: pd.DataFrame, experiments: Sequence[Any]) -> pd.DataFrame:
    """Every generator and experiment with a run whose realized ZMP or CoM error exceeds
    :data:`~zmpbench.results.DIVERGED_M`: ``generator``, ``section`` (the experiment's
    title), ``runs`` ('k of n'), ``worst`` [m] and ``which`` (leads, parameters or
    scenarios), in section order; empty if none."""
    columns = ["generator", "section", "runs", "worst", "which"]
    ok = ok_rows(results)
    if ok.empty:
        return pd.DataFrame(columns=columns)
    error = ok[["zmp_realized_max_m", "com_max_m"]].max(axis=1)
    bad = ok[error > DIVERGED_M]
    titles = {e.name: (e.title, getattr(e, "order", 0)) for e in experiments}
    lines = []
    for (name, generator), runs in bad.groupby(["experiment", "generator"]):
        total = int(((ok["experiment"] == name) & (ok["generator"] == generator)).sum())
        title, order = titles.get(name, (name, 0))
        lines.append(
            {
                "generator": generator,
                "section": title,
                "runs": f"{len(runs)} of {total}",
                "worst": float(error[runs.index].max()),
                "which": _where(runs),
                "_order": order,
            }
        )
    if not lines:
        return pd.DataFrame(columns=columns)
    frame = pd.DataFrame(lines).sort_values(["_order", "section", "generator"], kind="stable")
    return frame[columns].reset_index(drop=True)


def _where(runs: pd.DataFrame) -> str:
    """Which runs a group of diverged rows are: the announcement leads of replans, else
    the parameters that vary, else the scenarios."""
    leads = runs["scenario"].map(lambda s: parse_scenario(s).lead_s)
    if leads.notna().all():
        scenarios = sorted({base_name(s).split("@")[0] for s in runs["scenario"]})
        low, high = leads.min(), leads.max()
        span = f"{low:g} s" if low == high else f"{low:g} to {high:g} s"
        return f"replans announced {span} ahead, on " + ", ".join(scenarios)
    configs = sorted({label(row) for _, row in runs.iterrows()})
    if len(configs) > 1 or configs[0] != runs["generator"].iloc[0]:
        shown = ", ".join(configs[:3]) + (
            f" and {len(configs) - 3} more" if len(configs) > 3 else ""
        )
        return shown
    return ", ".join(sorted(set(runs["scenario"])))
