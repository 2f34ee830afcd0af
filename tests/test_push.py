"""Tests of zmpbench.push: the kick's time and direction from the plan, the bisection's
boundary in both loop modes, the experiment files and the report sections."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from zmpbench.cli import main
from zmpbench.disturbances import Disturbances, parse_disturbances
from zmpbench.errors import ExperimentError, UsageError
from zmpbench.experiments import find_experiments_dir, load_experiment
from zmpbench.loop import bisect_largest, run_loop, survived
from zmpbench.looprecord import DcmLaw
from zmpbench.model import CartTable
from zmpbench.plant import Lipm, close_loop
from zmpbench.push import (
    DIRECTIONS,
    FeedbackKicks,
    Push,
    StabilizerKicks,
    kick_direction,
    kick_text,
    kick_time,
    push_settings,
    viability_bounds,
)
from zmpbench.registry import make
from zmpbench.report.context import SectionContext
from zmpbench.report.spec import ReportSpec
from zmpbench.results import to_frame
from zmpbench.runner import run
from zmpbench.scenarios import get_scenario

MODEL = CartTable()
RESOLUTION_M_S = 0.01


@pytest.fixture(scope="module")
def walk():
    return get_scenario("straight:ramped")


def test_kick_times_fall_in_the_phases_of_the_step(walk):
    """Mid single support of step 4: the ZMP rests on its stance foot, alone in the support
    polygon; mid double support: the polygon holds both feet and the ramped ZMP is halfway
    between them."""
    stance, previous = walk.plan.support_feet[3], walk.plan.support_feet[2]
    k = round(kick_time(walk.plan, Push("forward", "single")) / walk.dt_s)
    assert np.allclose(walk.zmp[k], stance.xy, atol=1e-12)
    single = walk.polygons[walk.polygon_index[k]]
    assert single.shape[0] == 4 and np.ptp(single[:, 1]) == pytest.approx(0.1)
    k = round(kick_time(walk.plan, Push("forward", "double")) / walk.dt_s)
    assert np.allclose(walk.zmp[k], (stance.xy + previous.xy) / 2, atol=0.01)
    both = walk.polygons[walk.polygon_index[k]]
    assert np.ptp(both[:, 1]) > 0.25


def test_directions_are_relative_to_the_stance_foot():
    """On a turning walk the four directions are unit vectors, forward along the stance
    foot's heading, outward away from the other foot, each opposed to its pair."""
    plan = get_scenario("turn:ramped").plan
    for step in range(1, len(plan.steps) + 1):
        stance = plan.support_feet[step - 1]
        other = plan.support_feet[step - 2] if step > 1 else plan.left
        d = {n: np.array(kick_direction(plan, Push(n, "single", step))) for n in DIRECTIONS}
        assert all(abs(np.linalg.norm(v) - 1) < 1e-12 for v in d.values())
        heading = np.array([math.cos(stance.yaw), math.sin(stance.yaw)])
        assert np.allclose(d["forward"], heading) and np.allclose(d["backward"], -heading)
        assert abs(d["outward"] @ heading) < 1e-12
        assert d["outward"] @ (stance.xy - other.xy) > 0
        assert np.allclose(d["inward"], -d["outward"])


def _boundary_holds(walk, loop, gid, kick_max, t_s, direction):
    """kick_max survives and kick_max + 0.02 does not, each as a full closed-loop run."""
    for speed, expected in ((kick_max, True), (kick_max + 2 * RESOLUTION_M_S, False)):
        traj = run_loop(make(gid), walk, MODEL, loop, kick_text(t_s, direction, speed))
        assert survived(traj, walk) is expected, (gid, loop, speed)


@pytest.mark.parametrize(
    ("loop", "gid", "push"),
    [
        ("stabilizer", "exact", Push("forward", "single")),
        ("stabilizer", "dcm-vrp", Push("outward", "double")),
        ("feedback", "kajita-preview", Push("forward", "single")),
        ("feedback", "hong-pzcsa", Push("inward", "single")),
        ("feedback", "dcm-vrp", Push("backward", "double")),
    ],
)
def test_the_survival_boundary_is_monotone(walk, loop, gid, push):
    """The bisection's answer, checked by full runs (no resumed state, no early stop):
    kick_max survives, kick_max + 0.02 m/s falls."""
    t_s, direction = kick_time(walk.plan, push), kick_direction(walk.plan, push)
    if loop == "stabilizer":
        kicks = StabilizerKicks(run(make(gid), walk, MODEL), walk, MODEL, 3.0, t_s, direction)
    else:
        kicks = FeedbackKicks(lambda: make(gid), walk, MODEL, t_s, direction)
    kick_max, trials = bisect_largest(kicks.survives, 2.0, RESOLUTION_M_S)
    assert 0 < kick_max < 2.0 and trials == 9  # 2 m/s, then 2 / 2^8 < 0.01 m/s
    _boundary_holds(walk, loop, gid, kick_max, t_s, direction)


def _excess(rows: list, viable: list, w: float, k0: int) -> np.ndarray:
    """Per tick from k0: how far the plant's DCM is beyond its worst viability half-plane."""
    out = []
    for k in range(k0, len(rows)):
        cx, cy, vx, vy = rows[k][:4]
        xx, xy = cx + vx / w, cy + vy / w
        bounds = zip(viable.normals, viable.bounds[k], strict=True)
        out.append(max(nx * xx + ny * xy - h for (nx, ny), h in bounds))
    return np.array(out)


@pytest.mark.parametrize("gid", ["exact", "kajita-preview"])
def test_viability_is_necessary_for_survival(walk, gid):
    """Full runs (no guide) kicked forward and outward at several speeds: a run whose
    plant DCM ever leaves the viability bounds after the kick does not survive, and every
    run that survives stays inside them (the undisturbed one among them)."""
    pattern = run(make(gid), walk, MODEL)
    law = DcmLaw(pattern.com, MODEL.omega, MODEL.omega2, 1.0 + 3.0 / MODEL.omega)
    plant = Lipm.of(MODEL)
    viable = viability_bounds(walk, plant)
    push = Push("forward", "single")
    t_s = kick_time(walk.plan, push)
    calm, _ = close_loop(walk, plant, pattern.com[0], law, Disturbances(), 0)
    assert _excess(calm.rows, viable, plant.omega, 0).max() <= 0
    seen = set()
    for direction in ((1.0, 0.0), (0.0, 1.0)):
        for speed in (0.1, 0.3, 0.5, 0.8, 1.5):
            kick = parse_disturbances([kick_text(t_s, direction, speed)])
            record, _ = close_loop(walk, plant, pattern.com[0], law, kick, 0)
            k0 = int(math.ceil(t_s / walk.dt_s - 1e-9))
            ok = record.fall_index is None and survived_rows(record.rows, walk)
            doomed = bool((_excess(record.rows, viable, plant.omega, k0) > 0).any())
            assert not (ok and doomed), (direction, speed)
            seen.add(ok)
    assert seen == {True, False}  # both outcomes were exercised


def survived_rows(rows: list, walk) -> bool:
    cx, cy, vx, vy = rows[-1][:4]
    end = np.abs([cx - walk.zmp[-1, 0], cy - walk.zmp[-1, 1]]).max()
    return bool(end <= 0.05 and max(abs(vx), abs(vy)) <= 0.05)


def test_a_trial_that_cannot_survive_stops_at_the_kick(walk):
    """A kick far beyond what the feet can absorb stops as a fall at the kick's tick."""
    pattern = run(make("exact"), walk, MODEL)
    push = Push("forward", "single")
    kicks = StabilizerKicks(pattern, walk, MODEL, 3.0, kick_time(walk.plan, push), (1.0, 0.0))
    controller, start = kicks._restore()
    kick = parse_disturbances([kick_text(kicks.t_s, kicks.direction, 2.0)])
    record, _ = kicks._loop(controller, kick, start, guide=kicks.guide)
    assert record.fall_index == kicks.k and len(record.rows) == kicks.k


def test_push_jobs_of_one_walk_share_the_pattern(tmp_path, monkeypatch):
    """In a run's shared folder the second push job of a generator on a walk reuses the
    first one's pattern (one pattern computed), and its row is the same as computed alone."""
    import zmpbench.push as push_module
    from zmpbench.bench import evaluate
    from zmpbench.shared import SHARED_DIR_ENV, shared_folder

    monkeypatch.delenv(SHARED_DIR_ENV, raising=False)
    exp = load_experiment(find_experiments_dir() / "push-recovery.toml", quick=False)
    jobs = [j for j in exp.jobs if j.generator == "kajita-preview" and j.loop == "stabilizer"]
    jobs = [j for j in jobs if j.scenario.startswith("straight-v1:ramped")][:2]
    alone = [evaluate(j) for j in jobs]  # no folder: each computes its own
    calls = []
    monkeypatch.setattr(push_module, "run", lambda *a: calls.append(1) or run(*a))
    with shared_folder() as folder:
        assert folder.is_dir()
        rows = [evaluate(j) for j in jobs]
    assert not folder.exists() and SHARED_DIR_ENV not in __import__("os").environ
    assert len(calls) == 1
    for a, b in zip(alone, rows, strict=True):
        assert a["status"] == b["status"] == "ok"
        assert a["kick_max_m_s"] == b["kick_max_m_s"] and a["kick_trials"] == b["kick_trials"]


def test_shared_values_are_computed_once_per_folder(tmp_path, monkeypatch):
    from zmpbench.shared import SHARED_DIR_ENV, shared

    monkeypatch.delenv(SHARED_DIR_ENV, raising=False)
    assert shared("k", lambda: 1) == (1, True) and shared("k", lambda: 2) == (2, True)
    monkeypatch.setenv(SHARED_DIR_ENV, str(tmp_path))
    assert shared("k", lambda: np.arange(3))[1]
    value, computed = shared("k", lambda: None)
    assert not computed and list(value) == [0, 1, 2]
    assert shared("other", lambda: lambda: 0)[1]  # unpicklable: computed, not stored
    assert shared("other", lambda: 5) == (5, True)


def test_bisection_brackets_a_threshold():
    """On a step function the answer is within the resolution below the threshold."""
    for threshold in (0.0, 0.123, 1.0, 1.999):
        value, trials = bisect_largest(lambda v, t=threshold: v <= t, 2.0, 0.01)
        assert value <= threshold < value + 0.01 or threshold == value
    assert bisect_largest(lambda v: True, 2.0, 0.01) == (2.0, 1)


def test_push_settings_refuse_what_cannot_run():
    assert push_settings({}) == [None]
    pushes = push_settings({"push": {"directions": ["forward", "inward"], "phases": ["double"]}})
    assert [p.text for p in pushes] == ["forward@double:4", "inward@double:4"]
    for bad in ({"directions": ["up"]}, {"step": 0}, {"max_m_s": -1}, {"resolution_m_s": 3},
                {"speed": 1}):  # fmt: skip
        with pytest.raises(UsageError, match="push"):
            push_settings({"push": bad})


def test_experiment_file_refuses_an_open_loop_push_and_a_short_walk(tmp_path):
    base = 'title = "t"\nscenarios = ["straight:ramped"]\n[[runs]]\ngenerator = "exact"\n'
    for extra, problem in (
        ('loop = "open"\n[push]\n', "closed loop"),
        ("[push]\nstep = 40\n", "fewer than step 40"),
        ('scenarios = ["straight:ramped+delay:1"]\n[push]\n', "no disturbances"),
    ):
        path = tmp_path / "p.toml"
        text = (
            base.replace('scenarios = ["straight:ramped"]\n', "") if "scenarios" in extra else base
        )
        path.write_text(extra.split("[push]")[0] + text + "[push]" + extra.split("[push]")[1])
        with pytest.raises(ExperimentError, match=problem):
            load_experiment(path)


def test_the_shipped_files_load_and_the_push_enters_the_key():
    directory = find_experiments_dir()
    full = load_experiment(directory / "push-recovery.toml")
    quick = load_experiment(directory / "push-recovery.toml", quick=True)
    generators = {j.generator for j in full.jobs}
    pairs = {(j.generator, j.loop) for j in full.jobs}  # the stepping MPC: feedback only
    assert ("mpc-stepping", "feedback") in pairs and ("mpc-stepping", "stabilizer") not in pairs
    assert len(pairs) == len(generators) * 2 - 1
    assert len(full.jobs) == len(pairs) * 8 * 2  # pushes x walks
    assert len({j.key for j in full.jobs}) == len(full.jobs)
    assert {(j.push.text, j.scenario) for j in quick.jobs} == {
        ("forward@single:4", "straight-v1:ramped")
    }
    assert {j.generator for j in quick.jobs} == generators
    assert load_experiment(directory / "noise-delay.toml", quick=True).jobs


def test_quick_push_recovery_runs(tmp_path):
    """The quick subset into tmp: every generator in stabilizer mode has a largest kick,
    in feedback mode either one or an unsupported row, never a failed one."""
    assert main(["run", "push-recovery", "--quick", "--out", str(tmp_path)]) == 0
    rows = pd.read_csv(next(tmp_path.rglob("results.csv")))
    assert not (rows["status"] == "failed").any()
    ok = rows[rows["status"] == "ok"]
    in_stabilizer = set(rows.loc[rows["loop"] == "stabilizer", "generator"])
    assert set(ok.loc[ok["loop"] == "stabilizer", "generator"]) == in_stabilizer
    assert "mpc-stepping" in set(ok.loc[ok["loop"] == "feedback", "generator"])
    assert ((ok["kick_max_m_s"] >= 0) & (ok["kick_max_m_s"] <= 2.0)).all()
    assert (ok["kick_trials"] >= 1).all()
    unsupported = rows[rows["status"] == "unsupported"]
    assert (unsupported["loop"] == "feedback").all() and "exact" in set(unsupported["generator"])
    assert (tmp_path / "quick" / "push-recovery" / "push-recovery.png").exists()


def _push_rows(values: dict) -> pd.DataFrame:
    runs = [
        {"experiment": "pr", "scenario": sc, "generator": g, "loop": mode, "status": "ok",
         "params": "{}", "extras": "{}", "push_direction": d, "push_phase": p, "push_step": 4,
         "kick_max_m_s": v + (0.001 if sc.endswith("stepped") else 0.0)}
        for (g, mode), v in values.items()
        for d in DIRECTIONS for p in ("single", "double")
        for sc in ("straight-v1:ramped", "straight-v1:stepped")
    ]  # fmt: skip
    runs.append({"experiment": "pr", "scenario": "straight-v1:ramped", "generator": "off",
                 "loop": "feedback", "status": "unsupported", "params": "{}"})  # fmt: skip
    return to_frame(runs)


def test_push_section_ties_and_wieber_from_rows(tmp_path):
    from zmpbench.report.sections import push_recovery

    rows = _push_rows(
        {("mpc", "feedback"): 0.40, ("kp", "feedback"): 0.30, ("kp", "stabilizer"): 0.395,
         ("mpc", "stabilizer"): 0.37, ("off", "stabilizer"): 0.392}
    )  # fmt: skip
    ctx = SectionContext("pr", "t", "d", tmp_path)
    blocks = push_recovery.build(
        rows, ctx, ReportSpec("push-recovery", subject="mpc", baseline="kp")
    )
    text = " ".join(getattr(b, "text", "") for b in blocks)
    assert "Most robust to pushes in stabilizer mode: `kp`, `off` (tied within 0.01 m/s)" in text
    assert "the least, `mpc`" in text
    assert "Most robust to pushes in feedback mode: `mpc`, surviving" in text
    assert "reproduces in part" in text
    assert "in stabilizer mode it does not hold" in text and "in feedback mode it holds" in text
    assert "`off`" in text.split("Not run in feedback mode")[1]
    table = next(b.frame for b in blocks if "stabilizer mode" in getattr(b, "title", ""))
    assert table.shape == (3, 9)  # generator + 4 directions x 2 phases
    assert table.set_index("generator").loc["kp"].min() == pytest.approx(0.395)  # min of walks
    assert (tmp_path / "pr" / "push-recovery.png").exists()


def test_push_section_herdt_against_the_best_fixed_footstep_method(tmp_path):
    """The stepping generator's case-by-case comparison takes the best of every other
    generator in any mode, and the verdict follows the counts."""
    from zmpbench.report.sections import push_recovery

    rows = _push_rows(
        {("st", "feedback"): 0.45, ("mpc", "feedback"): 0.40, ("kp", "stabilizer"): 0.42}
    )
    rows.loc[(rows["generator"] == "st") & (rows["push_direction"] == "inward"), "kick_max_m_s"] = (
        0.3
    )
    ctx = SectionContext("pr", "t", "d", tmp_path)
    blocks = push_recovery.build(rows, ctx, ReportSpec("push-recovery", stepping="st"))
    table = next(b.frame for b in blocks if "against the best method" in getattr(b, "title", ""))
    assert len(table) == 16  # 2 walks x 4 directions x 2 phases
    assert set(table["best fixed method"]) == {"kp (stabilizer)"}
    forward = table[table["direction"] == "forward"]
    assert forward["gain"].to_numpy() == pytest.approx(forward["st"] - forward["best fixed"])
    text = " ".join(getattr(b, "text", "") for b in blocks)
    assert "Herdt 2010's claim" in text and "reproduces in part" in text
    assert "in 12 of 16 cases, a smaller one in 4" in text
    assert "inward / single on `straight-v1:ramped`" in text


def test_noise_delay_section_builds(tmp_path):
    from zmpbench.report.sections import noise_delay

    runs = [
        {"experiment": "nd", "scenario": sc, "generator": "g", "loop": "stabilizer",
         "status": "ok", "params": "{}", "extras": "{}", "zmp_realized_rms_m": 0.01 + e,
         "com_deviation_max_m": e, "survived": s}
        for sc, e, s in (("straight-v1:ramped+delay-v1:0", 0.0, True),
                         ("straight-v1:ramped+noise-v1:0.002,0.02", 0.002, True),
                         ("straight-v1:ramped+delay-v1:2", 0.004, True),
                         ("straight-v1:ramped+kick-v1@5.35:0.2,0", 0.05, True),
                         ("straight-v1:ramped+kick-v1@5.35:0.2,0+delay-v1:4", 0.5, False))
    ]  # fmt: skip
    blocks = noise_delay.build(to_frame(runs), SectionContext("nd", "t", "d", tmp_path), None)
    text = " ".join(getattr(b, "text", "") for b in blocks)
    assert "kick + delay 4 by `g (stabilizer)`" in text
    titles = [getattr(b, "title", "") for b in blocks]
    assert sum("against noise sigma" in t for t in titles) == 2
    assert (tmp_path / "nd" / "noise-delay-delay.png").exists()
