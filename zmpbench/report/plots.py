"""Figure helpers shared by the report sections (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from zmpbench.model import CartTable  # noqa: E402
from zmpbench.scenarios import Reference  # noqa: E402

AXIS_NAMES = ("x", "y")


def save(fig: plt.Figure, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def trajectories_against_time(
    runs: list[tuple[str, dict]],
    path: Path,
    title: str,
    window_s: tuple[float, float] | None = None,
    model: CartTable | None = None,
) -> None:
    """Reference ZMP, each run's desired/model ZMP and CoM against time, x and y panels.

    runs : (label, saved trajectory dict) pairs from ``bench.load_trajectory``.
    """
    model = model or CartTable()
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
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
    axes[0].legend(fontsize=7, ncol=2, loc="best")
    save(fig, path)


def top_view(reference: Reference, runs: list[tuple[str, dict]], path: Path, title: str) -> None:
    """Footprints, reference ZMP and each run's CoM path seen from above."""
    fig, ax = plt.subplots(figsize=(8, 5))
    if reference.plan is not None:
        from zmpbench.scenarios import foot_polygon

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
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    save(fig, path)


def error_against(
    frame: pd.DataFrame,
    x: str,
    ys: list[tuple[str, str]],
    path: Path,
    title: str,
    xlabel: str,
    group: str = "generator",
) -> None:
    """One panel per (column, label) in ys: the column against x, one line per group."""
    fig, axes = plt.subplots(1, len(ys), figsize=(4.6 * len(ys), 4), squeeze=False)
    for ax, (column, label) in zip(axes[0], ys, strict=True):
        for j, (name, rows) in enumerate(frame.groupby(group, sort=True)):
            rows = rows.sort_values(x)
            values = rows[column].to_numpy(dtype=float)
            if np.all(np.isnan(values)):
                continue
            ax.plot(rows[x], np.maximum(values, 1e-12), marker="o", ms=3, color=f"C{j}", label=name)
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(title)
    save(fig, path)
