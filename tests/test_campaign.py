"""A whole run: batching, resume, the lock against a second run, interrupts, progress."""

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from zmpbench.bench import Job
from zmpbench.campaign import Batch, Progress, plan_batches, run_batches
from zmpbench.executors import FreshProcessExecutor, LocalExecutor
from zmpbench.experiments import load_experiment
from zmpbench.results import ResultsStore

ROOT = Path(__file__).resolve().parent.parent
GRID = "grid = { preview_samples = [40, 60, 80, 100, 120, 140, 160, 180, 200, 220] }\n"


def write_experiment(
    directory: Path,
    name: str = "many",
    extra: str = "",
    scenarios: str = '"straight:ramped", "straight:stepped"',
) -> Path:
    directory.mkdir(exist_ok=True)
    path = directory / f"{name}.toml"
    path.write_text(
        f'title = "{name}"\nscenarios = [{scenarios}]\n{extra}'
        f'[[runs]]\ngenerator = "kajita-preview"\n{GRID}'
    )
    return path


def start_run(experiments: Path, out: Path) -> subprocess.Popen:
    """``zmpbench run all`` in a child whose SIGINT is the default, as a terminal's is: a
    test run in the background of a shell inherits SIGINT ignored, and so would the run."""
    return subprocess.Popen(
        [sys.executable, "-m", "zmpbench", "run", "all", "--experiments", str(experiments),
         "--out", str(out), "--jobs", "1"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip


def wait_for_rows(path: Path, n: int, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and len(ResultsStore(path).read()) >= n:
            return
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n} rows in {path} after {timeout_s} s")


def test_batches_follow_what_each_experiment_measures(tmp_path):
    shared = load_experiment(write_experiment(tmp_path, "shared"))
    alone = load_experiment(write_experiment(tmp_path, "alone", "exclusive = true\n"))
    fresh = load_experiment(write_experiment(tmp_path, "fresh", "fresh_process = true\n"))
    executor = LocalExecutor(2)
    batches = plan_batches([shared, alone, fresh], executor, 60.0)
    # one local batch: fresh-interpreter runs first (the longest), timing runs marked for
    # a core of their own (zmpbench.executors)
    (batch,) = batches
    assert batch.executor is executor and batch.jobs == fresh.jobs + alone.jobs + shared.jobs
    assert all(j.fresh_process for j in fresh.jobs) and not any(
        j.fresh_process for j in shared.jobs + alone.jobs
    )
    assert all(j.exclusive for j in alone.jobs)
    assert not any(j.exclusive for j in shared.jobs + fresh.jobs)
    # another executor does not know fresh interpreters: they run apart, one at a time
    other = plan_batches([shared, alone, fresh], object(), 60.0)
    assert [b.name for b in other] == ["shared", "one at a time", "fresh interpreter"]
    assert isinstance(other[1].executor, LocalExecutor) and other[1].executor.n_jobs == 1
    assert isinstance(other[2].executor, FreshProcessExecutor) and other[2].executor.n_jobs == 1
    # on a cluster every job goes to the cluster's executor
    (only,) = plan_batches([shared, alone, fresh], executor, 60.0, distributed=True)
    assert only.jobs == shared.jobs + alone.jobs + fresh.jobs


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_keeps_every_finished_row_and_exits_130(tmp_path, signum):
    experiments = tmp_path / "experiments"
    write_experiment(experiments)
    out = tmp_path / "out"
    proc = start_run(experiments, out)
    wait_for_rows(out / "results.csv", 3)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    kept = ResultsStore(out / "results.csv").read()
    assert 3 <= len(kept) < 20 and (kept["status"] == "ok").all()
    assert kept["run_key"].is_unique
    assert f"interrupted: {len(kept)} rows kept; run again to resume" in err
    assert "Traceback" not in err


def test_a_second_run_on_the_same_folder_stops_with_a_clear_message(tmp_path):
    experiments = tmp_path / "experiments"
    # runs of a 500 s walk: the first run still holds the folder when the second starts
    write_experiment(experiments, scenarios='"straight:ramped", "paper-500s:ramped"')
    out = tmp_path / "out"
    first = start_run(experiments, out)
    wait_for_rows(out / "results.csv", 1)
    second = start_run(experiments, out)
    _, err = second.communicate(timeout=60)
    assert second.returncode == 2
    assert "another zmpbench run is writing" in err and "Traceback" not in err
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    rows = ResultsStore(out / "results.csv").read()
    assert len(rows) == 20 and rows["run_key"].is_unique


def test_progress_on_a_log_prints_plain_lines_with_counts_and_eta():
    stream = io.StringIO()
    progress = Progress(20, stream=stream)
    for i in range(20):
        progress.update({"experiment": "sweep", "status": "failed" if i == 3 else "ok"})
    progress.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10 and "\r" not in stream.getvalue()
    assert lines[-1].startswith("20/20 runs, 1 failed, sweep; elapsed ")
    assert "ETA" in lines[0]


def test_jobs_must_be_at_least_one(tmp_path):
    experiments = tmp_path / "experiments"
    write_experiment(experiments)
    for jobs in ("0", "-1"):
        proc = subprocess.run(
            [sys.executable, "-m", "zmpbench", "run", "all", "--experiments", str(experiments),
             "--out", str(tmp_path / "out"), "--jobs", jobs],
            cwd=ROOT, capture_output=True, text=True, env=os.environ,
        )  # fmt: skip
        assert proc.returncode == 2
        assert "--jobs must be at least 1" in proc.stderr and jobs in proc.stderr


class Replay:
    """An executor whose every job ends with ``status``, as evaluate would record it."""

    def __init__(self, status: str) -> None:
        self.status = status

    def map_unordered(self, jobs):
        from zmpbench.bench import base_row

        for job in jobs:
            yield {**base_row(job), "status": self.status, "error": f"{self.status} here"}


def test_rows_carry_their_command_and_a_skip_never_replaces_a_measured_row(tmp_path):
    job = Job("e", "straight-v1:ramped", "exact")
    store = ResultsStore(tmp_path / "results.csv")
    run_batches([Batch("b", [job], Replay("ok"))], store, command="zmpbench run e")
    (row,) = store.read().to_dict("records")
    assert row["command"] == "zmpbench run e" and row["packages"].startswith("numpy ")
    store.write(store.read().assign(machine="another-machine"))  # measured elsewhere
    summary = run_batches([Batch("b", [job], Replay("skipped"))], store, command="x")
    assert summary.kept_measured == 1 and summary.ran == 0
    (kept,) = store.read().to_dict("records")
    assert kept["status"] == "ok" and kept["command"] == "zmpbench run e"
    # a failure here is a measurement: it replaces the row, stamped with its own command
    run_batches([Batch("b", [job], Replay("failed"))], store, command="zmpbench run e --rerun")
    (failed,) = store.read().to_dict("records")
    assert failed["status"] == "failed" and failed["command"] == "zmpbench run e --rerun"


class Recording:
    """An in-process executor that evaluates every job and records which it ran."""

    def __init__(self) -> None:
        self.ran: list[Job] = []

    def map_unordered(self, jobs):
        from zmpbench.bench import evaluate

        for job in jobs:
            self.ran.append(job)
            yield {**evaluate(job), "wall_ms": 12.5}


def test_a_run_several_experiments_ask_for_runs_once_and_each_gets_its_row(tmp_path):
    from zmpbench.model import CartTable

    scenario = "straight-v1:ramped"
    fresh = Job("memory", scenario, "kajita-preview", fresh_process=True)
    shared = Job("overview", scenario, "kajita-preview")
    alone = Job("timing", scenario, "kajita-preview")
    other_model = Job("model-error", scenario, "kajita-preview", model=CartTable(0.9))
    saves = Job("figures", scenario, "kajita-preview", trajectory_dir=str(tmp_path / "t"))
    executors = {name: Recording() for name in ("shared", "alone", "fresh")}
    batches = [
        Batch("shared", [shared, other_model, saves], executors["shared"]),
        Batch("one at a time", [alone], executors["alone"], rank=1),
        Batch("fresh interpreter", [fresh], executors["fresh"], rank=0),
    ]
    store = ResultsStore(tmp_path / "results.csv")
    summary = run_batches(batches, store, progress=False)
    # the fresh interpreter's run serves the shared and the one-at-a-time experiments; a
    # different model is other work, and a run that saves its trajectory is kept first
    assert executors["fresh"].ran == [fresh] and executors["alone"].ran == []
    assert executors["shared"].ran == [other_model, saves]
    rows = store.read().set_index("experiment")
    assert summary.ran == 5 and sorted(rows.index) == sorted(
        ["memory", "overview", "timing", "model-error", "figures"]
    )
    for name in ("overview", "timing"):
        copy, source = rows.loc[name], rows.loc["memory"]
        assert copy["measured_in"] == "memory" and pd.isna(copy["wall_ms"])
        assert copy["run_key"] == {"overview": shared, "timing": alone}[name].key
        assert copy["zmp_realized_max_m"] == source["zmp_realized_max_m"]  # one run's row
    assert pd.isna(rows.loc["memory", "measured_in"]) and rows.loc["memory", "wall_ms"] > 0
    assert rows.loc["figures", "trajectory_file"] and pd.isna(rows.loc["memory", "trajectory_file"])
    assert rows.loc["model-error", "com_height_m"] != rows.loc["memory", "com_height_m"]
    # resumed: nothing runs again
    again = {name: Recording() for name in executors}
    for batch, name in zip(batches, ("shared", "alone", "fresh"), strict=True):
        object.__setattr__(batch, "executor", again[name])
    assert run_batches(batches, store, progress=False).resumed == 5
    assert not any(e.ran for e in again.values())
