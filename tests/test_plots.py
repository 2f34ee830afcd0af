"""Every figure function of zmpbench.report.plots (and the trajectory figures it
re-exports) names every line it draws in a legend.

Each function is drawn with small synthetic data (the file is not written: ``save`` is
replaced by a capture), then every line and point collection with data must carry a
label that one of the figure's legends shows.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from zmpbench.report import drawing, plots, trajectory_plots
from zmpbench.report.decomposition import Decomposition
from zmpbench.scenarios import get_scenario


def _run(shift: float) -> dict:
    ref = get_scenario("straight:ramped")
    n = ref.n
    com = np.zeros((n, 3, 2))
    com[:, 0, :] = ref.zmp * 0.9 + shift
    return {"t": ref.t, "zmp_ref": ref.zmp, "com": com, "zmp_claimed": None, "meta": {}}


def _unlabelled(fig) -> list[str]:
    """Artists with data whose label no legend of ``fig`` shows."""
    shown = set()
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is not None:
            shown |= {t.get_text() for t in legend.get_texts()}
    for legend in fig.legends:
        shown |= {t.get_text() for t in legend.get_texts()}
    missing = []
    for ax in fig.axes:
        in_containers = {id(a) for c in ax.containers for a in c.get_children()}
        # error bars drawn apart from their points (no data line) belong to those points
        labelled = [c.get_label() for c in ax.containers if c.lines[0] is not None]
        for line in ax.lines:
            if id(line) in in_containers or len(line.get_xdata()) == 0:
                continue
            labelled.append(line.get_label())
        for coll in ax.collections:
            if id(coll) in in_containers or len(coll.get_offsets()) == 0:
                continue
            labelled.append(coll.get_label())
        missing += [label for label in labelled if label.startswith("_") or label not in shown]
    return missing


FIGURES = {
    "trajectories_against_time": lambda p: plots.trajectories_against_time(
        [("a", _run(0.0)), ("b", _run(0.01))], p, "t"
    ),
    "top_view": lambda p: plots.top_view(
        get_scenario("straight:ramped"), [("a", _run(0.0))], p, "t"
    ),
    "run_figure": lambda p: plots.run_figure(
        get_scenario("straight:ramped"), [("a", _run(0.0)), ("b", _run(0.01))], p, "t"
    ),
    "errors_against_time": lambda p: plots.errors_against_time(
        [("a", _run(0.0)), ("b", _run(0.01))], p, "t", baseline=_run(0.02), zoom_s=(3.0, 4.0)
    ),
    "error_against": lambda p: plots.error_against(
        pd.DataFrame(
            {"generator": ["a", "a", "b", "b"], "x": [1, 2, 1, 2], "e": [1e-3, 1e-4, 0.0, 1e-2]}
        ),
        "x",
        [("e", "error [m]")],
        p,
        "t",
        "x",
        limits={"limit": {"e": 1e-5}},
    ),  # fmt: skip
    "decomposition": lambda p: plots.decomposition(
        np.arange(50) * 0.005,
        Decomposition(*(np.full((50, 2), v) for v in (1e-3, 2e-3, -1e-3, 0.0, 0.0, 0.0))),
        25,
        0.05,
        p,
    ),  # fmt: skip
    "against_effort": lambda p: plots.against_effort(
        pd.DataFrame(
            {
                "generator": ["a", "a", "b"],
                "weight": ["1", "10", ""],
                "effort": [1.0, 2.0, 1.5],
                "e": [1e-3, 1e-4, 1e-3],
            }
        ),
        "effort",
        [("e", "error [m]")],
        p,
        "t",
    ),  # fmt: skip
    "ticks_against_preview": lambda p: plots.ticks_against_preview(
        pd.DataFrame(
            {"median": [1.0, 2.0, 1.5], "p99": [3.0, 4.0, 2.0], "iqr": [0.1] * 3},
            index=pd.MultiIndex.from_tuples([("a", 0.4), ("a", 0.8), ("b", 0.4)]),
        ),
        p,
        "t",
    ),  # fmt: skip
    "accuracy_against_compute": lambda p: plots.accuracy_against_compute(
        pts := pd.DataFrame(
            {
                "generator": ["a", "a", "b"],
                "compute_ms_per_s": [1.0, 2.0, 3.0],
                "com_max_m": [1e-3, 1e-4, 1e-5],
                "compute_iqr_per_s": [0.1] * 3,
                "unresolved": [False, True, False],
            }
        ),
        pts.sort_values("compute_ms_per_s"),
        p,
    ),  # fmt: skip
    "tick_spread": lambda p: plots.tick_spread(
        pd.DataFrame(
            {"tick_median_us": [1.0, 2.0], "tick_p99_us": [2.0, 3.0], "tick_max_us": [5.0, 6.0]},
            index=["a", "b"],
        ),
        p,
        "t",
    ),  # fmt: skip
    "gap_sweep": lambda p: plots.gap_sweep(
        pd.DataFrame(
            {
                "stride [m]": [0.15, 0.3, 0.3, 0.3, 0.3],
                "single support [s]": [0.7, 0.7, 1.4, 0.7, 0.7],
                "clearance [m]": [0.05, 0.05, 0.05, 0.0, 0.1],
                "gap max [mm]": [35.0, 69.0, 26.0, 66.0, 72.0],
                "multibody ZMP max [mm]": [35.0, 69.0, 26.0, 66.0, 72.0],
            }
        ),
        p,
        {"stride [m]": 0.3, "single support [s]": 0.7, "clearance [m]": 0.05},
    ),  # fmt: skip
}


def test_every_figure_function_is_covered():
    drawn = {
        name
        for module in (plots, trajectory_plots)
        for name, f in vars(module).items()
        if callable(f) and getattr(f, "__module__", "") == module.__name__
        and not name.startswith("_") and name not in ("save", "error_figure")
        and not isinstance(f, type)
    }  # fmt: skip
    assert drawn <= set(FIGURES), sorted(drawn - set(FIGURES))


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_every_line_has_a_legend_entry(name, monkeypatch, tmp_path):
    figures = []
    monkeypatch.setattr(drawing, "save", lambda fig, path: figures.append(fig))
    FIGURES[name](Path(tmp_path) / "f.png")
    assert figures, f"{name} drew nothing"
    assert _unlabelled(figures[-1]) == []
    plots.plt.close("all")


def test_the_recovery_bars_name_a_generator_run_in_one_mode_only(monkeypatch, tmp_path):
    """Bars per panel (loop mode): a generator with bars in the feedback panel only (e.g.
    mpc-stepping) is in the one legend as well."""
    from zmpbench.report.sections.push_recovery import recovery_bars

    figures = []
    monkeypatch.setattr(plots, "save", lambda fig, path: figures.append(fig))
    cells = ["forward / single", "outward / single"]
    stabilizer = pd.DataFrame([[0.3, 0.2], [0.31, 0.19]], index=["a", "b"], columns=cells)
    feedback = pd.DataFrame([[0.3, 0.2], [0.5, 0.3]], index=["a", "stepping"], columns=cells)
    recovery_bars({"stabilizer": stabilizer, "feedback": feedback}, tmp_path / "f.png", "t")
    legends = [ax.get_legend() for ax in figures[-1].axes if ax.get_legend() is not None]
    shown = {t.get_text() for legend in legends for t in legend.get_texts()}
    drawn = {c.get_label() for ax in figures[-1].axes for c in ax.containers}
    assert drawn == {"a", "b", "stepping"} and drawn <= shown
    plots.plt.close("all")


def test_the_top_view_draws_the_feet_a_generator_chose(tmp_path):
    """A run with ``footsteps`` (mpc-stepping's chosen positions) gets one dashed outline
    per step at those positions, named once in the legend."""
    ref = get_scenario("straight:ramped")
    chosen = np.array([[s.foot.x, s.foot.y] for s in ref.plan.steps])
    chosen[3] += [0.2, 0.0]  # one step moved forward
    com = np.zeros((ref.n, 3, 2))
    com[:, 0] = ref.zmp
    fig, ax = plots.plt.subplots()
    trajectory_plots.top_view(ref, [("g", {"com": com, "footsteps": chosen})], tmp_path, "t", ax)
    dashed = [p for p in ax.patches if p.get_linestyle() == "--"]
    assert len(dashed) == len(ref.plan.steps)
    moved = dashed[3].get_xy()[:, 0]
    assert abs(moved.mean() - chosen[3, 0]) < 0.05  # the outline sits at the chosen x
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels.count("g: the feet it chose") == 1
    plots.plt.close("all")
