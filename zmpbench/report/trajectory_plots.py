"""The report's figures of runs against time (trajectories, errors in small multiples, a
step's decomposition) and the top view of a walk (matplotlib, Agg backend); the summary
figures are :mod:`zmpbench.report.plots`, which re-exports these."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from zmpbench.geometry import foot_polygon
from zmpbench.model import CartTable
from zmpbench.reference import Reference
from zmpbench.report import drawing
from zmpbench.report.decomposition import Decomposition
from zmpbench.report.drawing import AXIS_NAMES, LOG, LOG_FLOOR_M, plt


def trajectories_against_time(
    runs: list[tuple[str, dict]],
    path: Path,
    title: str,
    window_s: tuple[float, float] | None = None,
    model: CartTable | None = None,
    axes: list[plt.Axes] | None = None,
) -> None:
    """Reference ZMP, each run's desired/model ZMP and CoM against time, x and y panels.

    runs : (label, saved trajectory dict) pairs from ``zmpbench.trajectory.load_trajectory``.
    window_s : the time span drawn [s] (default: all of it).
    axes : two panels to draw in (then nothing is saved), as :func:`run_figure` does.
    """
    model = model or CartTable()
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True) if axes is None else (None, axes)
    t = runs[0][1]["t"]
    sel = slice(None)
    if window_s is not None:
        sel = (t >= window_s[0]) & (t <= window_s[1])
    for i, ax in enumerate(axes):
        ax.plot(t[sel], runs[0][1]["zmp_ref"][sel, i], color="k", lw=1.6, label="reference ZMP")
        for j, (label, data) in enumerate(runs):
            color = f"C{j}"
            zmp = data["zmp_claimed"] if data["zmp_claimed"] is not None else model.zmp(data["com"])
            ax.plot(
                t[sel], zmp[sel, i], color=color, lw=1.0, ls="--", label=f"{label}: desired ZMP"
            )
            ax.plot(t[sel], data["com"][sel, 0, i], color=color, lw=1.2, label=f"{label}: CoM")
        ax.set_ylabel(f"{AXIS_NAMES[i]} [m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title)
    # one column for one or two runs: a two-column box of long labels finds no free corner
    axes[0].legend(fontsize=7, ncol=2 if len(runs) > 2 else 1, loc="best")
    if fig is not None:
        drawing.save(fig, path)


def top_view(
    reference: Reference,
    runs: list[tuple[str, dict]],
    path: Path,
    title: str,
    ax: plt.Axes | None = None,
) -> None:
    """Footprints, reference ZMP and each run's CoM path seen from above.

    ax : the panel to draw in (then nothing is saved), as :func:`run_figure` does.
    """
    if ax is None:  # a figure of the walk's own proportions, the legend beside it
        span = np.ptp(reference.zmp, axis=0) + 0.4
        width = 11.0
        height = float(np.clip(width * 0.7 * span[1] / max(span[0], 1e-9), 1.6, 8.0)) + 1.2
        fig, ax = plt.subplots(figsize=(width, height))
    else:
        fig = None
    if reference.plan is not None:
        plan = reference.plan
        feet = [plan.left, plan.right] + [s.foot for s in plan.steps]
        for foot in feet:
            poly = foot_polygon(foot, plan.foot_length_m, plan.foot_width_m)
            ax.fill(poly[:, 0], poly[:, 1], facecolor="0.85", edgecolor="0.5", lw=0.8)
    ax.plot(reference.zmp[:, 0], reference.zmp[:, 1], color="k", lw=1.2, label="reference ZMP")
    for j, (label, data) in enumerate(runs):
        ax.plot(
            data["com"][:, 0, 0], data["com"][:, 0, 1], color=f"C{j}", lw=1.0, label=f"{label}: CoM"
        )
        if reference.plan is not None and data.get("footsteps") is not None:
            # a generator that places its own footsteps (mpc-stepping): where it put them
            plan = reference.plan
            for i, (step, (x, y)) in enumerate(zip(plan.steps, data["footsteps"], strict=True)):
                moved = foot_polygon(
                    replace(step.foot, x=float(x), y=float(y)),
                    plan.foot_length_m,
                    plan.foot_width_m,
                )
                ax.fill(
                    *np.vstack([moved, moved[:1]]).T, facecolor="none", edgecolor=f"C{j}", lw=1.0,
                    ls="--", label=f"{label}: the feet it chose" if i == 0 else None,
                )  # fmt: skip
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if fig is not None:
        ax.set_adjustable("datalim")  # equal scales that fill the panel
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        drawing.save(fig, path)
    else:
        ax.legend(fontsize=7, loc="upper right")


def run_figure(
    reference: Reference,
    runs: list[tuple[str, dict]],
    path: Path,
    title: str,
    model: CartTable | None = None,
) -> None:
    """One figure of a run of one's own, or of several on one plan:
    :func:`trajectories_against_time` (x and y panels), the realized ZMP error of each run
    against time (reference minus the ZMP of its positions, 2-D norm, log scale) and the
    :func:`top_view` (``zmpbench generate --plot``, ``zmpbench.plot``)."""
    from zmpbench.metrics import realized_zmp

    model = model or CartTable()
    fig = plt.figure(figsize=(14, 12))
    grid = fig.add_gridspec(3, 2, height_ratios=(1.0, 0.8, 1.1))
    left = fig.add_subplot(grid[0, 0])
    axes = [left, fig.add_subplot(grid[0, 1], sharex=left)]
    trajectories_against_time(runs, path, "x against time", model=model, axes=axes)
    axes[0].set_xlabel("time [s]")
    axes[1].set_title("y against time")
    error = fig.add_subplot(grid[1, :], sharex=left)
    for j, (label, data) in enumerate(runs):
        t, com = data["t"], data["com"][:, 0, :]
        err = np.linalg.norm(data["zmp_ref"][1:-1] - realized_zmp(model, com), axis=1)
        error.plot(t[1:-1], np.maximum(err, LOG_FLOOR_M), color=f"C{j}", lw=0.9, label=label)
    error.axhline(LOG_FLOOR_M, color="0.6", ls=":", lw=1, label="floor: smaller values drawn here")
    error.set_yscale(LOG)
    error.set_ylabel("|p_ref - p_realized| [m] (log)")
    error.set_xlabel("time [s]")
    error.set_title("realized ZMP error: reference minus the ZMP of the CoM positions")
    error.grid(alpha=0.3, which="both")
    error.legend(fontsize=7, loc="upper right")
    top = fig.add_subplot(grid[2, :])
    top_view(reference, runs, path, "top view", ax=top)
    top.set_adjustable("datalim")  # equal scales that fill the panel
    fig.suptitle(title)
    drawing.save(fig, path)


def decomposition(t: np.ndarray, d: Decomposition, k: int, half_s: float, path: Path) -> None:
    """The realized ZMP error of a compensated run and its two terms (eq. (4.7)) against
    time, x and y panels, within ``half_s`` [s] of interior sample ``k``.

    t : (n - 2,) times [s] of the interior samples the terms are given at.
    """
    sel = np.abs(t - t[k]) <= half_s
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t[sel], d.realized[sel, i], "k.-", lw=1.6, ms=5, label="realized error")
        ax.plot(t[sel], d.floor[sel, i], "C0.-", lw=1.0, ms=4, label="floor term (PZCSA's gap)")
        ax.plot(t[sel], d.compensation[sel, i], "C3.-", lw=1.0, ms=4, label="compensation term")
        ax.axvline(t[k], color="0.5", lw=0.8, ls=":", label="the sample taken apart")
        ax.set_ylabel(f"{AXIS_NAMES[i]} [m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(fontsize=7, loc="best")
    axes[0].set_title("Realized ZMP error = floor term + compensation term (eq. (4.7))")
    drawing.save(fig, path)


def errors_against_time(
    runs: list[tuple[str, dict]],
    path: Path,
    title: str,
    model: CartTable | None = None,
    baseline: dict | None = None,
    zoom_s: tuple[float, float] | None = None,
) -> None:
    """What differs between runs: per run (one row of small multiples, shared scales),
    the reference minus the realized ZMP (the ZMP of the emitted positions) and, given
    ``baseline`` (a saved run), the CoM minus the baseline's; 2-D norms [mm] against time,
    with a zoom on ``zoom_s`` (one step) in a second column where given.

    runs : (label, saved trajectory dict) pairs; the baseline's own row is left out.
    """
    from zmpbench.metrics import realized_zmp

    model = model or CartTable()
    quantities = ["realized ZMP error |p_ref - p| [mm]"]
    if baseline is not None:
        quantities.append("CoM minus baseline |c - c_exact| [mm]")
    spans = [None] if zoom_s is None else [None, zoom_s]
    n = len(runs)
    fig, axes = plt.subplots(
        n, len(quantities) * len(spans), figsize=(5.2 * len(quantities) * len(spans), 1.5 * n + 1),
        sharex="col", sharey="col", squeeze=False,
    )  # fmt: skip
    for i, (label, data) in enumerate(runs):
        t = data["t"]
        com = data["com"][:, 0, :]
        series = [np.full(len(t), np.nan)]
        series[0][1:-1] = np.linalg.norm(data["zmp_ref"][1:-1] - realized_zmp(model, com), axis=1)
        if baseline is not None:
            series.append(np.linalg.norm(com - baseline["com"][:, 0, :], axis=1))
        for q, values in enumerate(series):
            for z, span in enumerate(spans):
                ax = axes[i][q * len(spans) + z]
                sel = slice(None) if span is None else (t >= span[0]) & (t <= span[1])
                ax.plot(t[sel], values[sel] * 1e3, color=f"C{i}", lw=0.9, label=label)
                ax.grid(alpha=0.3)
                ax.legend(fontsize=7, loc="upper right", handlelength=1.0)
                if i == 0:
                    where = "whole walk" if span is None else f"zoom {span[0]:.2f}-{span[1]:.2f} s"
                    ax.set_title(f"{quantities[q]}, {where}", fontsize=9)
                if i == n - 1:
                    ax.set_xlabel("time [s]")
    fig.suptitle(title)
    drawing.save(fig, path)
