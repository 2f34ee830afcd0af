"""Saved trajectories in the report: which have an extract, loaded and labelled, and the
two figures every section draws from them (against time, and from above).

The report reads the extracts committed next to the results
(:meth:`SectionContext.trajectory_path`, :mod:`zmpbench.report.extracts`), never the
whole trajectories a run leaves behind.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from zmpbench.report import plots
from zmpbench.report.blocks import Block
from zmpbench.report.context import SectionContext
from zmpbench.report.tables import label, stem_of
from zmpbench.scenarios import get_scenario
from zmpbench.trajectory import load_trajectory


def saved_rows(
    rows: pd.DataFrame, ctx: SectionContext, needs: str | None = None
) -> list[tuple[pd.Series, dict]]:
    """(row, trajectory) of every row whose saved trajectory has an extract (holding the
    array ``needs``, where given), in order; trajectories as
    :func:`zmpbench.trajectory.load_trajectory` reads them."""
    out = []
    for _, row in rows.iterrows():
        name = row.get("trajectory_file")
        if isinstance(name, str) and ctx.trajectory_path(name).exists():
            data = load_trajectory(ctx.trajectory_path(name))
            if needs is None or data.get(needs) is not None:
                out.append((row, data))
    return out


def saved_runs(rows: pd.DataFrame, ctx: SectionContext) -> list[tuple[str, dict]]:
    """(label, trajectory) of every row whose saved trajectory has an extract, in order."""
    return [(label(row), data) for row, data in saved_rows(rows, ctx)]


def by_generator(rows: pd.DataFrame, ctx: SectionContext) -> dict[str, dict]:
    """Saved trajectories of ``rows`` by generator id (the last one saved wins)."""
    return {data["meta"]["generator"]: data for _, data in saved_runs(rows, ctx)}


def trajectory_figures(
    rows: pd.DataFrame, ctx: SectionContext, baseline: str | None = None
) -> list[Block]:
    """Per scenario with saved runs: the errors against time of every run in small
    multiples (:func:`~zmpbench.report.plots.errors_against_time`; the CoM against the
    ``baseline``'s saved run where there is one), a top view, and for the first scenario
    only the plain ZMP and CoM against time."""
    out: list[Block] = []
    first = True
    for scenario in rows["scenario"].unique():
        sel = rows[rows["scenario"] == scenario]
        runs = saved_runs(sel, ctx)
        if not runs:
            continue
        stem = stem_of(scenario)
        base = by_generator(sel[sel["generator"] == baseline], ctx).get(baseline or "")
        compared = [
            (name, data) for name, data in runs if data["meta"].get("generator") != baseline
        ]
        if compared:
            zoom = _zoom(compared)
            plots.errors_against_time(
                compared,
                ctx.figure_path(f"{stem}-errors.png"),
                f"{scenario}: what differs between the generators",
                baseline=base,
                zoom_s=zoom,
            )
            against = f", CoM minus `{baseline}`'s" if base is not None else ""
            out.append(
                ctx.figure(
                    f"{stem}-errors.png",
                    f"{scenario}: realized ZMP error (reference minus the ZMP of the emitted "
                    f"positions){against}, per generator on shared scales; right: zoom on "
                    "the second around the largest error.",
                )
            )
        if first:
            plots.trajectories_against_time(
                runs, ctx.figure_path(f"{stem}-time.png"), f"{scenario}: ZMP and CoM against time"
            )
            out.append(ctx.figure(f"{stem}-time.png", f"{scenario}: ZMP and CoM against time"))
            first = False
        plots.top_view(
            get_scenario(scenario),
            runs,
            ctx.figure_path(f"{stem}-top.png"),
            f"{scenario}: footprints, reference ZMP and CoM paths",
        )
        out.append(ctx.figure(f"{stem}-top.png", f"{scenario}: top view"))
    return out


def _zoom(runs: list[tuple[str, dict]], half_s: float = 0.5) -> tuple[float, float]:
    """A window of 2 ``half_s`` [s] around the largest realized ZMP error of any run."""
    from zmpbench.metrics import realized_zmp
    from zmpbench.model import CartTable

    model = CartTable()
    best_t, best = 0.0, -1.0
    for _, data in runs:
        err = np.linalg.norm(
            data["zmp_ref"][1:-1] - realized_zmp(model, data["com"][:, 0, :]), axis=1
        )
        if np.isfinite(err).any() and np.nanmax(err) > best:
            best, best_t = float(np.nanmax(err)), float(data["t"][1 + int(np.nanargmax(err))])
    return (best_t - half_s, best_t + half_s)
