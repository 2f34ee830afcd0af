"""The criteria of the findings matrix (:mod:`zmpbench.report.sections.findings`), each
declared once: the builder of the experiment whose rows hold it, how a generator's value
is computed from those rows, whether smaller or larger is better, and how two values are
told apart (by a fraction, or by the spread measured over repeats)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from zmpbench.report.construction import kind_of
from zmpbench.report.tables import (
    convention_of,
    fmt_length,
    offline,
    swing_clearance_of,
)
from zmpbench.robots.swing import CLEARANCE_M
from zmpbench.scenarios import parse_scenario

#: the CoM error [m] the preview criterion asks the least preview for
TARGET_COM_M = 1e-3
#: the announcement lead [s] the replanning criterion is judged at
REPLAN_LEAD_S = 0.5
#: previews within this fraction of the most common one count as that preview (the
#: PZCSA family reads m + 1 samples where the others read N)
SAME_PREVIEW_FRACTION = 0.02


@dataclass(frozen=True)
class Criterion:
    """One column of the findings matrix.

    name : the column's title; builder : the ``[report] builder`` of the experiment whose
    rows hold it (the first by order with completed rows), None for the rows of every
    experiment; values : those rows -> a frame indexed by generator with ``value`` and
    optionally ``spread`` (an IQR, for ``noise = "spread"``) and ``note`` (text shown in
    the cell instead of the number, e.g. a zero by construction); unit : "m", "s",
    "ms/s", "m/s" or "share"; noise : "relative" (ties within :data:`TIE_FRACTION`) or
    "spread"; better : "lower" or "higher"; what : the sentence's description of the
    value.
    """

    name: str
    builder: str | None
    values: Callable[[pd.DataFrame], pd.DataFrame]
    what: str
    unit: str = "m"
    noise: str = "relative"
    better: str = "lower"


def _worst(column: str, convention: str | None = None) -> Callable[[pd.DataFrame], pd.DataFrame]:
    """Per generator: the largest ``column`` over the rows (of one convention), marked
    with its zero label where every row's cell is zero by construction."""

    def values(rows: pd.DataFrame) -> pd.DataFrame:
        if convention is not None:
            rows = rows[rows["scenario"].map(convention_of) == convention]
        rows = rows[rows[column].notna()]
        if rows.empty:
            return _empty()
        zero = (
            kind_of(rows, column)
            .groupby(rows["generator"])
            .agg(lambda k: k.iloc[0] if (k != "").all() and k.nunique() == 1 else "")
        )
        out = rows.groupby("generator")[column].max().to_frame("value")
        return out.assign(note=zero.reindex(out.index).fillna(""))

    return values


def _empty() -> pd.DataFrame:
    return pd.DataFrame({"value": pd.Series(dtype=float)})


def _at_default_preview(rows: pd.DataFrame) -> pd.DataFrame:
    """The rows at the preview most finite-preview rows read, and the offline ones."""
    reads_all = rows["generator"].map(offline(rows)).astype(bool)
    online = rows[~reads_all]
    if online.empty:
        return rows
    preview = float(online["preview_s"].mode().iloc[0])
    near = np.isclose(online["preview_s"], preview, rtol=SAME_PREVIEW_FRACTION, atol=0)
    return pd.concat([online[near], rows[reads_all]])


def per_second(rows: pd.DataFrame) -> pd.Series:
    """Compute per simulated second [ms/s] of each row (``compute_ms_per_s``, or
    ``compute_ms`` over the walk's duration where the column is missing)."""
    duration = rows["n_samples"].astype(float) * rows["dt_s"]
    derived = rows["compute_ms"] / duration
    if "compute_ms_per_s" not in rows:
        return derived
    return rows["compute_ms_per_s"].fillna(derived)


def compute_values(rows: pd.DataFrame) -> pd.DataFrame:
    """Per generator at its default preview: the median compute per simulated second
    [ms/s] over scenarios, and the median IQR over repeats, per simulated second."""
    rows = _at_default_preview(rows)
    if rows.empty:
        return _empty()
    duration = rows["n_samples"].astype(float) * rows["dt_s"]
    iqr = rows["compute_ms_iqr"] / duration if "compute_ms_iqr" in rows else np.nan
    frame = rows.assign(value=per_second(rows), spread=iqr)
    return frame.groupby("generator")[["value", "spread"]].median()


def preview_values(rows: pd.DataFrame) -> pd.DataFrame:
    """Per generator: the least preview [s] whose worst CoM error over the scenarios is at
    most :data:`TARGET_COM_M` (inf, shown as more than the longest swept, if none)."""
    if rows.empty:
        return _empty()
    worst = rows.groupby(["generator", "preview_s"])["com_max_m"].max().reset_index()
    longest = worst["preview_s"].max()
    out = {}
    for generator, group in worst.groupby("generator"):
        reach = group[group["com_max_m"] <= TARGET_COM_M]
        out[generator] = reach["preview_s"].min() if len(reach) else np.inf
    frame = pd.Series(out, dtype=float).to_frame("value")
    return frame.assign(note=np.where(np.isinf(frame["value"]), f"> {longest:.3g} s", ""))


def replan_values(rows: pd.DataFrame) -> pd.DataFrame:
    """Per generator: the worst realized ZMP error over the replans announced
    :data:`REPLAN_LEAD_S` ahead."""
    lead = rows["scenario"].map(lambda s: parse_scenario(s).lead_s).astype(float)
    return _worst("zmp_realized_max_m")(rows[np.isclose(lead, REPLAN_LEAD_S)])


def multibody_values(rows: pd.DataFrame) -> pd.DataFrame:
    """Per generator at its default parameters and swing clearance: the worst multibody
    ZMP error over the named ramped scenarios (the gap sweep's plan files and clearances,
    run for one generator only, left out so every generator is taken on the same walks)."""
    same = (rows["params"] == "{}") & ~rows["scenario"].str.startswith("file:")
    same &= np.isclose(swing_clearance_of(rows), CLEARANCE_M)
    return _worst("zmp_multibody_max_m", "ramped")(rows[same])


def model_error_values(rows: pd.DataFrame) -> pd.DataFrame:
    """Per generator: the worst realized ZMP error over every design height and ramped
    scenario (the true model's included), in open loop (the closed-loop rows, a plant of
    another height, are the experiment's section's)."""
    if "loop" in rows:
        rows = rows[rows["loop"].fillna("open") == "open"]
    return _worst("zmp_realized_max_m", "ramped")(rows)


def kick_values(rows: pd.DataFrame) -> pd.DataFrame:
    """Per generator: the largest kick survived in feedback mode (the generator closing the
    loop itself), per direction and phase the smaller over the walks, then the mean over
    the direction/phase cases (the push-recovery section's average); the cart-table
    rows only (the physics experiment's kicks are its section's)."""
    if "kick_max_m_s" not in rows or "loop" not in rows:
        return _empty()
    rows = rows[rows["kick_max_m_s"].notna() & (rows["loop"] == "feedback")]
    if "physics" in rows:
        rows = rows[rows["physics"].isna()]
    if rows.empty:
        return _empty()
    cases = rows.groupby(["generator", "push_direction", "push_phase"])["kick_max_m_s"].min()
    return cases.groupby(level="generator").mean().to_frame("value")


#: the matrix's columns, in order
CRITERIA: tuple[Criterion, ...] = (
    Criterion(
        "realized ZMP, ramped",
        "overview",
        _worst("zmp_realized_max_m", "ramped"),
        "worst realized ZMP error over the ramped walks",
    ),
    Criterion(
        "realized ZMP, stepped",
        "overview",
        _worst("zmp_realized_max_m", "stepped"),
        "worst realized ZMP error over the stepped walks",
    ),
    Criterion(
        "CoM vs exact",
        "overview",
        _worst("com_max_m"),
        "worst CoM error against the exact solution, at each generator's default preview",
    ),
    Criterion(
        "preview for 1 mm CoM",
        "preview-sweep",
        preview_values,
        f"least preview with a worst CoM error of {fmt_length(TARGET_COM_M)}",
        unit="s",
    ),
    Criterion(
        "compute [ms/s]",
        "timing",
        compute_values,
        "compute per simulated second [ms/s] at the default preview, median over "
        "scenarios (a tie: the intervals median +- IQR / 2 over repeats overlap)",
        unit="ms/s",
        noise="spread",
    ),
    Criterion(
        f"replan {REPLAN_LEAD_S:g} s ahead",
        "replanning",
        replan_values,
        f"worst realized ZMP error over the replans announced {REPLAN_LEAD_S:g} s ahead",
    ),
    Criterion(
        "kick survived, feedback",
        "push-recovery",
        kick_values,
        "largest kick survived in feedback mode, mean over the kick's direction and phase "
        "of the smaller over the walks (bisection to 0.01 m/s)",
        unit="m/s",
        better="higher",
    ),
    Criterion(
        "multibody ZMP",
        "multibody",
        multibody_values,
        "worst multibody ZMP error of the pattern executed by the robot (ramped walks)",
    ),
    Criterion(
        "model error",
        "model-error",
        model_error_values,
        "worst realized ZMP error over the wrong design CoM heights (ramped walks)",
    ),
)
