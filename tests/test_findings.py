"""The findings matrix (zmpbench.report.sections.findings): computed from the rows, ranks
with ties by the declared rule, failure modes named.

Each test builds the rows it needs, changes one number and checks that the matrix follows.
"""

import numpy as np
import pandas as pd
import pytest

from tests.test_sections import experiment, rows_of
from zmpbench.report.sections import findings


def overview_rows(com_a: float = 0.001, zmp_b: float = 0.07) -> pd.DataFrame:
    """Two online generators a, b and an offline one on two scenarios per convention."""
    runs = []
    for scenario in ("straight:ramped", "turn:ramped", "straight:stepped", "turn:stepped"):
        runs += [
            {"generator": "a", "scenario": scenario, "com_max_m": com_a,
             "zmp_realized_max_m": 0.08, "support_violation_max_m": 0.0},
            {"generator": "b", "scenario": scenario, "com_max_m": 0.002,
             "zmp_realized_max_m": zmp_b, "support_violation_max_m": 0.01},
            {"generator": "o", "scenario": scenario, "com_max_m": 0.0,
             "zmp_realized_max_m": 0.0601, "support_violation_max_m": 0.0,
             "preview_samples": 1999, "preview_s": 10.0,
             "extras": '{"zero_by_construction": {"com": "definition"}}'},
        ]  # fmt: skip
    return rows_of(*runs, experiment="ov")


OVERVIEW = [experiment("ov", "overview", baseline="o")]


def cell(table: pd.DataFrame, generator: str, criterion: str) -> str:
    names = table["generator"].str.replace(" (offline)", "", regex=False)
    return str(table.set_index(names).loc[generator, criterion])


def test_the_matrix_is_computed_from_the_rows_and_a_changed_cell_moves_the_rank():
    table = findings.matrix(findings.evaluate(overview_rows(), OVERVIEW))
    assert cell(table, "a", "CoM vs exact") == "1 mm (1)"
    assert cell(table, "b", "CoM vs exact") == "2 mm (2)"
    # the baseline's zero is a tautology of the definition: shown, never ranked
    assert cell(table, "o", "CoM vs exact") == "0 (definition), not ranked"
    table = findings.matrix(findings.evaluate(overview_rows(com_a=0.003), OVERVIEW))
    assert cell(table, "a", "CoM vs exact") == "3 mm (2)"
    assert cell(table, "b", "CoM vs exact") == "2 mm (1)"
    # realized ZMP: the offline plan first, then b (70 mm) before a (80 mm) ...
    table = findings.matrix(findings.evaluate(overview_rows(), OVERVIEW))
    assert cell(table, "o", "realized ZMP, ramped") == "60.1 mm (1)"
    assert cell(table, "b", "realized ZMP, ramped") == "70 mm (2)"
    # ... and within 2 % of a (79 against 80 mm), b ties with it
    table = findings.matrix(findings.evaluate(overview_rows(zmp_b=0.079), OVERVIEW))
    assert cell(table, "b", "realized ZMP, ramped") == "79 mm (=2)"
    assert cell(table, "a", "realized ZMP, ramped") == "80 mm (=2)"
    shown = findings.findings_section(overview_rows(), OVERVIEW)[0].frame
    assert shown["generator"].tolist()[0] == "o (offline)"


def test_a_criterion_without_rows_is_not_shown():
    columns = findings.evaluate(overview_rows(), OVERVIEW)
    names = [c.criterion.name for c in columns]
    assert names == ["realized ZMP, ramped", "realized ZMP, stepped", "CoM vs exact"]
    assert findings.findings_section(overview_rows(), [experiment("ov", "default")]) == []


def test_the_kick_criterion_appears_once_push_rows_exist_and_ranks_higher_first():
    rows = overview_rows()
    assert "kick survived, feedback" not in findings.matrix(findings.evaluate(rows, OVERVIEW))
    pushes = []
    # a: 0.3 and 0.5 m/s over two cases (its smaller over two walks); b: 0.2 and 0.4;
    # the offline o has no feedback mode and no row; a stabilizer row is not counted
    for gen, kicks in {"a": (0.3, 0.5), "b": (0.2, 0.4)}.items():
        for direction, kick in zip(("forward", "outward"), kicks, strict=True):
            for walk, extra in (("straight:ramped", 0.0), ("straight:stepped", 0.1)):
                pushes.append(
                    {"generator": gen, "scenario": walk, "loop": "feedback",
                     "push_direction": direction, "push_phase": "single",
                     "kick_max_m_s": kick + extra}
                )  # fmt: skip
    pushes.append(
        {"generator": "b", "scenario": "straight:ramped", "loop": "stabilizer",
         "push_direction": "forward", "push_phase": "single", "kick_max_m_s": 2.0}
    )  # fmt: skip
    push = [experiment("pr", "push-recovery")]
    both = pd.concat([rows, rows_of(*pushes, experiment="pr")], ignore_index=True)
    table = findings.matrix(findings.evaluate(both, OVERVIEW + push))
    assert cell(table, "a", "kick survived, feedback") == "0.4 m/s (1)"  # higher is better
    assert cell(table, "b", "kick survived, feedback") == "0.3 m/s (2)"
    assert cell(table, "o", "kick survived, feedback") == ""  # not measured


def test_the_tie_rule_relative_for_errors_and_by_spread_for_timings():
    values = pd.Series({"a": 1.00, "b": 1.019, "c": 1.05, "d": np.inf})
    ranks = findings.rank_with_ties(values)
    assert ranks.loc["a", "rank"] == 1 and ranks.loc["b", "rank"] == 1  # within 2 %
    assert ranks.loc["a", "tied"] and ranks.loc["b", "tied"]
    assert ranks.loc["c", "rank"] == 3  # 3 % above b: neither ties with it
    assert not ranks.loc["d", "tied"] and ranks.loc["d", "rank"] == 4  # never reached: last
    assert ranks.loc["c", "rank"] == 1 + sum(
        v < values["c"] and abs(v - values["c"]) > 0.02 * values["c"] for v in values
    )
    # timings: intervals median +- IQR / 2 that overlap tie, whatever the fraction
    time = pd.Series({"x": 1.0, "y": 1.5, "z": 3.0})
    spread = pd.Series({"x": 0.6, "y": 0.6, "z": 0.1})
    ranks = findings.rank_with_ties(time, spread)
    assert ranks.loc["y", "rank"] == 1 and ranks.loc["y", "tied"]  # |1.5 - 1| <= 0.6
    assert ranks.loc["z", "rank"] == 3 and not ranks.loc["z", "tied"]
    narrow = findings.rank_with_ties(time, spread / 10)
    assert narrow.loc["y", "rank"] == 2 and not narrow.loc["y", "tied"]
    # higher is better: the order reverses
    assert findings.rank_with_ties(time, better="higher").index[0] == "z"


def test_no_winner_is_announced_within_the_timing_noise():
    rows = rows_of(
        {"generator": "a", "scenario": "s", "compute_ms_per_s": 1.0, "compute_ms_iqr": 5.0},
        {"generator": "b", "scenario": "s", "compute_ms_per_s": 1.1, "compute_ms_iqr": 5.0},
        experiment="tm", n_samples=1000,  # 5 s walks: an IQR of 1 ms/s
    )  # fmt: skip
    exps = [experiment("tm", "timing", baseline="a")]
    column = findings.evaluate(rows, exps)[0]
    assert "no single best" in findings.sentence(column)
    apart = rows.assign(compute_ms_per_s=[1.0, 3.0])
    assert "best `a`" in findings.sentence(findings.evaluate(apart, exps)[0])


def test_every_divergence_is_named_with_its_runs():
    runs = [
        {"generator": g, "scenario": f"replan-longer:ramped@{lead}", "zmp_realized_max_m": e}
        for g, e in (("a", 0.05), ("d", 200.0))
        for lead in (0.5, 1)
    ]
    rows = rows_of(*runs, experiment="rp")
    exps = [experiment("rp", "replanning")]
    modes = findings.failure_modes(rows, exps)
    assert modes["generator"].tolist() == ["d"]
    assert modes.loc[0, "runs"] == "2 of 2" and modes.loc[0, "worst"] == pytest.approx(200.0)
    assert "0.5 to 1 s ahead" in modes.loc[0, "which"]
    blocks = findings.findings_section(rows, exps)
    assert any("`d` (up to 200 m)" in getattr(b, "text", "") for b in blocks)
    calm = rows.assign(zmp_realized_max_m=0.05)
    assert findings.failure_modes(calm, exps).empty


def test_the_model_error_criterion_reads_the_open_loop_rows():
    from zmpbench.report.criteria import model_error_values

    rows = rows_of(
        {"generator": "a", "scenario": "straight:ramped", "zmp_realized_max_m": 0.002,
         "loop": "open"},
        {"generator": "a", "scenario": "straight:ramped+height:0.7", "zmp_realized_max_m": 0.05,
         "loop": "stabilizer"},
    )  # fmt: skip
    assert model_error_values(rows).loc["a", "value"] == pytest.approx(0.002)
