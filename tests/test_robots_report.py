"""The multibody and model-error report sections, from small results tables (no pinocchio):
the answers follow the numbers."""

import numpy as np
import pandas as pd
import pytest

from zmpbench.report.blocks import Table, Text
from zmpbench.report.context import SectionContext
from zmpbench.report.sections import model_error, multibody
from zmpbench.report.spec import ReportSpec
from zmpbench.results import to_frame

SPEC = ReportSpec(builder="multibody", subject="a", compensated="two", baseline="exact")


def rows_of(*runs: dict) -> pd.DataFrame:
    defaults = {
        "status": "ok", "params": "{}", "extras": "{}", "dt_s": 0.005, "robot": "r",
        "com_height_m": 0.9, "design_com_height_m": 0.9, "n_samples": 2521,
        "wholebody_ms": 300.0, "ik_residual_max_m": 1e-9, "zmp_model_gap_max_m": 0.06,
        "support_violation_max_m": 0.0, "support_violation_multibody_max_m": 0.01,
    }  # fmt: skip
    return to_frame([{**defaults, **run} for run in runs])


def walk(generators: dict[str, tuple[float, float]], scenario: str = "straight:ramped"):
    """One run per generator: (cart-table, multibody) errors, RMS a tenth of max."""
    return [
        {"generator": g, "scenario": scenario, "zmp_realized_max_m": c, "zmp_multibody_max_m": m,
         "zmp_realized_rms_m": c / 10, "zmp_multibody_rms_m": m / 10}
        for g, (c, m) in generators.items()
    ]  # fmt: skip


@pytest.mark.parametrize("order, tau", [([1, 2, 3, 4], 1.0), ([4, 3, 2, 1], -1.0)])
def test_the_rank_agreement_counts_swapped_pairs(order, tau):
    r = multibody.ranking(np.array([1.0, 2.0, 3.0, 4.0]), np.array(order, dtype=float))
    assert r["tau"] == pytest.approx(tau) and r["pairs"] == 6
    assert r["swapped"] == (0 if tau > 0 else 6)


def _text(blocks) -> str:
    return " ".join(b.text for b in blocks if isinstance(b, Text))


def test_the_ranking_is_tested_after_removing_the_common_mode(tmp_path):
    ctx = SectionContext("multibody", "t", "", tmp_path)
    base = {"exact": (0.001, 0.05), "two": (0.05, 0.01)}
    kept = {**base, "a": (0.002, 0.055), "b": (0.003, 0.06), "c": (0.004, 0.07)}
    blocks = multibody.build(rows_of(*walk(kept)), ctx, SPEC)
    text = _text(blocks)
    assert "tau between the two excesses is 1.00 to 1.00" in text and "rankings agree" in text
    assert "ranges from 5 mm to 20 mm" in text  # 55, 60 and 70 mm less exact's 50 mm
    excess = next(b.frame for b in blocks if isinstance(b, Table) and "minus" in b.title)
    assert excess.set_index("generator").loc["c", "straight"] == pytest.approx(20.0)
    assert "exact" not in set(excess["generator"]) and "two" not in set(excess["generator"])
    swapped = {**kept, "a": (0.002, 0.08)}  # the cart-table's best is now the robot's worst
    text = _text(multibody.build(rows_of(*walk(swapped)), ctx, SPEC))
    assert "is -0.33 to -0.33" in text and "do not agree" in text
    # an excess within 2 % of exact's multibody error (1 mm here) is not resolved
    tied = {**kept, "b": (0.003, 0.0505)}
    text = _text(multibody.build(rows_of(*walk(tied)), ctx, SPEC))
    assert "for 2 to 2 of the 3 patterns" in text and "Too few resolved" in text


def test_the_spread_is_stated_against_the_common_gap(tmp_path):
    ctx = SectionContext("multibody", "t", "", tmp_path)
    close = {"exact": (0.001, 0.120), "a": (0.002, 0.121), "b": (0.1, 0.108), "two": (0.1, 0.02)}
    text = _text(multibody.build(rows_of(*walk(close)), ctx, SPEC))
    # b, 108 mm, is 12 mm from the median (120 mm): two of three within 5 mm
    assert "differ little next to the common gap" in text
    assert "2 of 3 cart-table patterns" in text and "all: 108 mm to 121 mm" in text


def test_the_two_stage_gain_is_the_ratio_of_the_errors(tmp_path):
    ctx = SectionContext("multibody", "t", "", tmp_path)
    runs = walk({"a": (0.001, 0.06), "b": (0.002, 0.05), "c": (0.003, 0.07), "two": (0.05, 0.01)})
    blocks = multibody.build(rows_of(*runs), ctx, SPEC)
    table = next(b.frame for b in blocks if isinstance(b, Table) and "Two-stage" in b.title)
    assert table["max gain"].iloc[0] == pytest.approx(6.0)
    assert table["RMS gain"].iloc[0] == pytest.approx(6.0)


def test_without_whole_body_rows_the_section_says_why(tmp_path):
    ctx = SectionContext("multibody", "t", "", tmp_path)
    rows = rows_of({"generator": "a", "scenario": "straight:ramped", "status": "skipped",
                    "error": "robot 'r': needs pinocchio"})  # fmt: skip
    assert "needs pinocchio" in _text(multibody.build(rows, ctx, SPEC))


def test_model_error_growth_is_the_worst_scale_over_the_true_model(tmp_path):
    runs = []
    for scale, err in ((0.9, 0.004), (1.0, 0.002), (1.1, 0.006)):
        for g, factor in (("a", 1.0), ("b", 2.0)):
            runs.append({"generator": g, "scenario": "straight:ramped",
                         "design_com_height_m": 0.9 * scale,
                         "zmp_realized_max_m": err * (factor if scale != 1.0 else 1.0),
                         "zmp_multibody_max_m": 0.05 + err})  # fmt: skip
    rows = model_error.with_scale(rows_of(*runs))
    worst = rows.set_index(["generator", "scale"])
    growth = model_error.growth(worst, "zmp_realized_max_m")
    assert growth["a"] == pytest.approx(3.0) and growth["b"] == pytest.approx(6.0)
    ctx = SectionContext("model-error", "t", "", tmp_path)
    text = _text(model_error.build(rows_of(*runs), ctx, ReportSpec(builder="model-error")))
    assert "by 3 (`a`" in text and "to 6 (`b`" in text
    assert (tmp_path / "model-error" / "model-error-ramped.png").exists()


def test_the_gap_divides_between_the_legs_and_the_upper_body():
    from zmpbench.robots.evaluate import gap_parts

    rng = np.random.default_rng(3)
    gap = rng.normal(size=(50, 2)) * 0.05
    assert gap_parts(gap, None) == {}
    all_legs = gap_parts(gap, gap.copy())
    assert abs(all_legs["gap_upper_body_share"]) < 1e-12
    assert abs(all_legs["gap_upper_body_at_worst_m"]) < 1e-12
    none = gap_parts(gap, np.zeros_like(gap))
    assert abs(none["gap_upper_body_share"] - 1.0) < 1e-12
    assert abs(none["gap_upper_body_at_worst_m"] - none["gap_at_worst_m"]) < 1e-12
    half = gap_parts(gap, gap / 2)  # the parts add up to the gap
    assert abs(half["gap_upper_body_share"] - 0.5) < 1e-12
    assert abs(none["gap_at_worst_m"] - np.linalg.norm(gap, axis=1).max()) < 1e-15


def _sweep_rows(clearance_gaps: dict[float, float]):
    """Cart-table patterns on straight, exact also on a plan of half the stride and at
    the swing clearances of ``clearance_gaps`` (clearance [m] -> gap [m])."""
    from pathlib import Path

    from zmpbench.scenarios import parse_scenario

    root = Path(__file__).resolve().parent.parent / "experiments"
    half = str(parse_scenario("file:plans/gap-stride-0.15.toml", relative_to=root))
    runs = walk({"exact": (0.001, 0.069), "a": (0.002, 0.07), "b": (0.003, 0.071)})
    runs[0]["zmp_model_gap_max_m"] = 0.069
    runs += walk({"exact": (0.001, 0.035)}, half)
    runs[-1]["zmp_model_gap_max_m"] = 0.035
    for clearance_m, gap in clearance_gaps.items():
        runs += walk({"exact": (0.001, gap)})
        runs[-1].update(zmp_model_gap_max_m=gap, swing_clearance_m=clearance_m)
    return rows_of(*runs)


def test_the_gap_is_stated_against_the_clearance_from_the_rows(tmp_path):
    ctx = SectionContext("multibody", "t", "", tmp_path)
    blocks = multibody.build(_sweep_rows({0.0: 0.066, 0.1: 0.072}), ctx, SPEC)
    text = _text(blocks)
    assert "swing clearance 0 / 0.05 / 0.1 m: 66 / 69 / 72 mm" in text
    assert "stride 0.15 / 0.3 m: 35 / 69 mm" in text
    # 6 mm over the clearances against 34 mm over the strides: below a quarter of it
    assert "moves the gap by 6 mm" in text and "The clearance barely matters" in text
    assert ctx.figure_path("gap-sweep.png").exists()
    sweep = next(b.frame for b in blocks if isinstance(b, Table) and "clearance" in b.title)
    assert sorted(sweep["clearance [m]"]) == pytest.approx([0.0, 0.05, 0.05, 0.1])
    # the clearance rows are the sweep's only: exact's worst case is its default run's
    worst = next(b.frame for b in blocks if isinstance(b, Table) and "Worst case" in b.title)
    exact = worst.set_index("generator").loc["exact", "multibody ZMP max [mm]"]
    assert exact == pytest.approx(69.0)
    # a clearance that moves the gap as much as the stride does is said to matter
    text = _text(multibody.build(_sweep_rows({0.0: 0.03, 0.1: 0.11}), ctx, SPEC))
    assert "moves the gap by 80 mm" in text and "matters as much as" in text


def test_the_findings_take_the_multibody_error_at_the_default_clearance_only():
    from zmpbench.report.criteria import multibody_values

    values = multibody_values(_sweep_rows({0.0: 0.066, 0.1: 0.09}))["value"]
    assert values["exact"] == pytest.approx(0.069)  # not 0.09 (another clearance)


def test_model_error_closed_loop_rows_get_their_own_table(tmp_path):
    """Closed-loop rows (plant height from the scenario's height:H) are kept out of the
    open-loop tables and shown per generator and mode at each plant height ratio."""
    open_rows = [{"generator": g, "scenario": "straight:ramped", "design_com_height_m": 0.9 * s,
                  "zmp_realized_max_m": 0.002 * s, "loop": "open"}
                 for g in ("a", "b") for s in (0.9, 1.0, 1.1)]  # fmt: skip
    closed = []
    for g, mode, low, high, dev in (
        ("a", "stabilizer", 0.004, 0.005, 0.001),
        ("a", "feedback", 0.003, 0.006, 0.002),
        ("b", "stabilizer", 0.010, 0.020, 0.004),
    ):
        for height, err in ((0.81, low), (0.99, high)):
            closed.append({"generator": g, "scenario": f"straight:ramped+height:{height}",
                           "zmp_realized_max_m": err, "com_deviation_max_m": dev * height,
                           "loop": mode, "survived": not (g == "b" and height > 0.9)})  # fmt: skip
    rows = rows_of(*open_rows, *closed)
    table = model_error.closed_loop_table(rows[rows["loop"] != "open"])
    row = table.set_index(["generator", "loop"]).loc[("a", "feedback")]
    assert row["x0.9 realized ZMP max [mm]"] == pytest.approx(3.0)
    assert row["x1.1 realized ZMP max [mm]"] == pytest.approx(6.0)
    assert row["x1.1 CoM deviation max [mm]"] == pytest.approx(0.002 * 0.99 * 1e3)
    survived = table.set_index(["generator", "loop"])["x1.1 survived"]
    assert not survived[("b", "stabilizer")] and survived[("a", "stabilizer")]
    ctx = SectionContext("model-error", "t", "", tmp_path)
    blocks = model_error.build(rows, ctx, ReportSpec(builder="model-error"))
    titles = [b.title for b in blocks if isinstance(b, Table)]
    assert sum("Closed loop" in t for t in titles) == 1
    opened = next(b.frame for b in blocks if isinstance(b, Table) and "realized ZMP" in b.title)
    assert list(opened.columns) == ["generator", "x0.9", "x1", "x1.1"]  # no closed row in it
    text = _text(blocks)
    assert "`b (stabilizer)` fall(s)" in text
    assert "from 3 mm (`a`, feedback, x0.9) to 10 mm (`b`, stabilizer, x0.9)" in text
    assert "smaller realized ZMP error than the stabilizer in 1 of 2 runs" in text
