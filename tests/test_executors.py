"""Failure isolation, time limits, resume after SIGKILL, and the Dask executor."""

import io
import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from zmpbench import cpus, executors
from zmpbench.bench import Job
from zmpbench.campaign import Batch, run_batches
from zmpbench.executors import LocalExecutor, core_split
from zmpbench.results import TIMING_COLUMNS, ResultsStore

ROOT = Path(__file__).resolve().parent.parent


def execute(jobs, path, executor=None, rerun=False):
    """Run jobs into the results file at path; (ran, failed, resumed)."""
    summary = run_batches(
        [Batch("t", jobs, executor or LocalExecutor(1))],
        ResultsStore(path),
        rerun=rerun,
        progress=False,
    )
    return summary.ran, summary.failed, summary.resumed


def read_results(path):
    return ResultsStore(path).read()


@pytest.fixture
def faulty_registered(register_generator):
    register_generator("test-faulty", "tests.doubles:Faulty")


def test_failing_generators_become_failed_rows(tmp_path, faulty_registered):
    jobs = [
        Job("t", "straight-v1:ramped", "test-faulty", {"mode": m})
        for m in ("raise", "nan", "sleep")
    ]
    jobs.append(Job("t", "straight-v1:ramped", "kajita-preview", {"preview_samples": 80}))
    path = tmp_path / "results.csv"
    ran, failed, skipped = execute(jobs, path, LocalExecutor(2, timeout_s=3.0))
    assert (ran, failed, skipped) == (4, 3, 0)
    rows = read_results(path).set_index("params")
    assert "deliberate failure in the third tick" in rows.loc['{"mode": "raise"}', "error"]
    assert "not finite" in rows.loc['{"mode": "nan"}', "error"]
    assert "timed out after 3 s" in rows.loc['{"mode": "sleep"}', "error"]
    good = rows.loc['{"preview_samples": 80}']
    assert good["status"] == "ok" and good["zmp_max_m"] > 0 and good["step_us_median"] > 0


def test_a_torn_last_line_is_ignored_and_repaired(tmp_path):
    path = tmp_path / "results.csv"
    jobs = [
        Job("t", "straight-v1:ramped", "kajita-preview", {"preview_samples": n}) for n in (40, 80)
    ]
    execute(jobs[:1], path)
    with open(path, "a") as fh:
        fh.write('t,straight-v1:ramped,kajita-preview,"{')  # killed while appending
    assert len(read_results(path)) == 1
    ran, _, skipped = execute(jobs, path)
    assert (ran, skipped) == (1, 1)
    assert len(read_results(path)) == 2


def write_experiment(directory: Path) -> None:
    directory.mkdir()
    (directory / "resume.toml").write_text(
        'title = "resume"\nscenarios = ["straight:ramped", "straight:stepped"]\n'
        '[[runs]]\ngenerator = "kajita-preview"\n'
        "grid = { preview_samples = [40, 60, 80, 100, 120, 140, 160, 180, 200, 220] }\n"
    )


def run_cli(args, **kwargs):
    return subprocess.Popen(
        [sys.executable, "-m", "zmpbench", *args],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        **kwargs,
    )


def comparable(frame: pd.DataFrame) -> pd.DataFrame:
    frame = frame.drop(columns=[*TIMING_COLUMNS, "extras", "measured_at", "command", "slots"])
    frame = frame.sort_values("run_key")
    return frame.reset_index(drop=True)


def test_sigkill_then_rerun_loses_and_recomputes_nothing(tmp_path):
    experiments = tmp_path / "experiments"
    write_experiment(experiments)
    out = tmp_path / "killed"
    args = ["run", "resume", "--experiments", str(experiments), "--out", str(out), "--jobs", "1"]
    proc = run_cli(args)
    results = out / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if results.exists() and len(read_results(results)) >= 4:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read_results(results)
    assert 4 <= len(before) < 20, "kill the run in the middle"
    assert run_cli(args).wait() == 0
    after = read_results(results)
    assert len(after) == 20 and after["run_key"].is_unique
    # the rows finished before the kill are still there, with their original timings
    kept = after.set_index("run_key").loc[before["run_key"]]
    assert np.array_equal(kept["step_us_median"].to_numpy(), before["step_us_median"].to_numpy())
    # and the table is the uninterrupted run's
    clean = tmp_path / "clean"
    assert (
        run_cli(
            ["run", "resume", "--experiments", str(experiments), "--out", str(clean), "--jobs", "2"]
        ).wait()
        == 0
    )
    pd.testing.assert_frame_equal(
        comparable(after), comparable(read_results(clean / "results.csv"))
    )


def test_dask_executor_gives_the_local_table(tmp_path):
    distributed = pytest.importorskip("distributed")
    from zmpbench.executors import DaskExecutor

    jobs = [
        Job("t", sc, "kajita-preview", {"preview_samples": n})
        for sc in ("straight-v1:ramped", "turn-v1:stepped")
        for n in (40, 160)
    ]
    jobs.append(Job("t", "straight-v1:ramped", "kajita-preview", {"preview_samples": -1}))
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        executor = DaskExecutor(cluster.scheduler_address, timeout_s=60)
        try:
            _, failed, _ = execute(jobs, tmp_path / "dask.csv", executor)
        finally:
            executor.close()
    assert failed == 1
    execute(jobs, tmp_path / "local.csv", LocalExecutor(2))
    pd.testing.assert_frame_equal(
        comparable(read_results(tmp_path / "dask.csv")),
        comparable(read_results(tmp_path / "local.csv")),
    )


def test_rows_from_another_machine_are_measured_again(tmp_path, monkeypatch):
    from zmpbench import machine

    path = tmp_path / "results.csv"
    jobs = [Job("t", "straight-v1:ramped", "kajita-preview", {"preview_samples": 40})]
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "elsewhere"))
    machine.this_machine.cache_clear()
    execute(jobs, path)
    elsewhere = read_results(path)["machine"].iloc[0]
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "here"))
    machine.this_machine.cache_clear()
    try:
        assert execute(jobs, path) == (1, 0, 0)  # not resumed from elsewhere
        assert execute(jobs, path) == (0, 0, 1)  # resumed from here
        rows = read_results(path)
        # the newer measurement replaced the other machine's: one row per key
        assert list(rows["machine"]) == [machine.machine_id()] != [elsewhere]
    finally:
        machine.this_machine.cache_clear()


def test_a_dask_worker_killed_mid_run_loses_no_row(tmp_path):
    distributed = pytest.importorskip("distributed")
    from zmpbench.executors import DaskExecutor

    jobs = [
        Job("t", sc, "kajita-preview", {"preview_samples": n})
        for sc in ("straight-v1:ramped", "straight-v1:stepped")
        for n in (40, 80, 120, 160)
    ]
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        executor = DaskExecutor(cluster.scheduler_address, timeout_s=60)
        try:
            (worker_pid,) = executor.client.run(os.getpid).values()
            rows = []
            for row in executor.map_unordered(jobs):
                rows.append(row)
                if len(rows) == 1:  # the worker dies with jobs still queued on it
                    os.kill(worker_pid, signal.SIGKILL)
        finally:
            executor.close()
    assert sorted(r["run_key"] for r in rows) == sorted(j.key for j in jobs)
    for r in rows:  # retried on the restarted worker, or a failed row that says why
        assert r["status"] == "ok" or "worker" in r["error"].lower(), r
    assert sum(r["status"] == "ok" for r in rows) >= 1


#: what a process that runs benchmark jobs must not import: the report's plotting and
#: tables, the progress bar, the API's conveniences, and the packages of generators it
#: does not run (a fresh interpreter's peak memory is the run's, not theirs)
NOT_IN_A_WORKER = (
    "matplotlib",
    "pandas",
    "tqdm",
    "zmpbench.report",
    "zmpbench.api",
    "zmpbench.campaign",
    "casadi",
    "osqp",
    "qpsolvers",
    "pydrake",
    "placo",
    "pinocchio",
)


def test_the_worker_path_imports_neither_matplotlib_nor_pandas():
    """A fresh interpreter imports what a memory run imports (zmpbench.executors, the
    runner, every built-in generator module), runs a job of each built-in that needs no
    optional package, and has none of NOT_IN_A_WORKER in sys.modules."""
    code = f"""
import importlib, pickle, sys
import zmpbench.executors, zmpbench.bench, zmpbench.runner
from zmpbench.bench import Job, evaluate
from zmpbench.generators import BUILT_IN
from zmpbench.registry import make
ran = []
for gid, entry in BUILT_IN.items():
    cls = getattr(importlib.import_module(entry.split(":")[0]), entry.split(":")[1])
    if not cls.requires and gid != "mpc":  # mpc imports its QP back end in setup
        row = evaluate(Job("t", "straight-v1:ramped", gid))
        assert row["status"] == "ok", row
        ran.append(gid)
assert len(ran) >= 5, ran
loaded = {{m.split(".")[0] for m in sys.modules}} | set(sys.modules)
print(sorted(set({NOT_IN_A_WORKER!r}) & loaded))
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", f"a worker imported {out.stdout.strip()}"


def test_a_fresh_interpreter_counts_its_own_peak_memory_not_its_parents(tmp_path):
    """A parent holding far more than a run needs starts a fresh-interpreter job: the
    job's peak memory is its own (exec keeps the parent's peak in ru_maxrss)."""
    code = """
import pickle, sys
from zmpbench.bench import Job
from zmpbench.executors import FreshProcessExecutor
ballast = bytearray(600 * 2**20)
ballast[:: 4096] = b"x" * len(ballast[:: 4096])  # touched: 600 MB resident in the parent
job = Job("t", "straight-v1:ramped", "exact")
(row,) = FreshProcessExecutor(timeout_s=120).map_unordered([job])
print(row["status"], row["peak_rss_mb"], row["wall_ms"])
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert out.returncode == 0, out.stderr
    status, peak_mb, wall_ms = out.stdout.split()
    assert status == "ok"
    assert 0 < float(peak_mb) < 600  # the parent's 600 MB are not the run's
    assert float(wall_ms) > 0


@pytest.fixture
def logged_registered(register_generator):
    register_generator("test-logged", "tests.doubles:Logged")


def logged_jobs(log, experiment, n, hold_s, **fields):
    return [
        Job(
            experiment,
            "straight-v1:ramped",
            "test-logged",
            {"log": str(log), "hold_s": hold_s + 0.001 * i},
            **fields,
        )
        for i in range(n)
    ]


def solves(log):
    """(start, end, CPUs) of each solve the Logged double wrote to ``log``, by start."""
    lines = [line.split() for line in Path(log).read_text().splitlines()]
    return sorted((float(a), float(b), set(map(int, c.split(",")))) for a, b, c, _ in lines)


def processes(log):
    """The process of each solve the Logged double wrote to ``log``."""
    return [int(line.split()[3]) for line in Path(log).read_text().splitlines()]


def test_timed_jobs_run_one_at_a_time_on_a_core_of_their_own_beside_the_others(
    tmp_path, logged_registered
):
    split = core_split()
    if split is None:
        pytest.skip("needs two CPUs that are not threads of one core")
    before = os.sched_getaffinity(0)
    timed = logged_jobs(tmp_path / "timed.log", "timing", 3, 0.4, exclusive=True)
    shared = logged_jobs(tmp_path / "shared.log", "sweep", 8, 0.15)
    rows = list(LocalExecutor(2).map_unordered(shared + timed))
    assert os.sched_getaffinity(0) == before  # the parent's CPUs are given back
    by = pd.DataFrame(rows).groupby("experiment")
    assert by.get_group("timing")["own_core"].tolist() == [True] * 3
    assert by.get_group("sweep")["own_core"].isna().all()
    assert set(pd.DataFrame(rows)["slots"]) == {2}
    t, s = solves(tmp_path / "timed.log"), solves(tmp_path / "shared.log")
    assert len(t) == 3 and len(s) == 8
    assert all(a[1] <= b[0] for a, b in itertools.pairwise(t))  # never two at once
    assert all(cpus == split[0] for _, _, cpus in t)
    # the shared jobs that started while a timed one ran ran beside it, off its core
    beside = [cpus for start, _, cpus in s if any(a <= start <= b for a, b, _ in t)]
    assert beside and all(cpus <= split[1] for cpus in beside)


def test_without_two_separate_cores_timed_jobs_run_alone_after_the_others(
    tmp_path, logged_registered, monkeypatch
):
    monkeypatch.setattr(executors, "core_split", lambda: None)
    timed = logged_jobs(tmp_path / "timed.log", "timing", 2, 0.1, exclusive=True)
    shared = logged_jobs(tmp_path / "shared.log", "sweep", 4, 0.1)
    rows = pd.DataFrame(list(LocalExecutor(2).map_unordered(timed + shared)))
    t, s = solves(tmp_path / "timed.log"), solves(tmp_path / "shared.log")
    assert max(end for _, end, _ in s) <= min(start for start, _, _ in t)
    assert t[0][1] <= t[1][0]
    timing = rows[rows["experiment"] == "timing"]
    assert timing["slots"].tolist() == [1, 1] and timing["own_core"].isna().all()


@pytest.mark.parametrize(
    ("text", "expected"), [("0-1", {0, 1}), ("2,6", {2, 6}), ("0-1,8-9\n", {0, 1, 8, 9})]
)
def test_siblings_read_the_kernels_list_of_threads_of_one_core(text, expected, monkeypatch):
    monkeypatch.setattr(cpus, "open", lambda path: io.StringIO(text), raising=False)
    assert cpus.siblings(1) == expected


def test_no_core_of_its_own_where_the_other_cpus_are_its_threads(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(cpus, "siblings", lambda cpu: {0, 1})
    assert cpus.core_split() is None
    monkeypatch.setattr(cpus, "siblings", lambda cpu: {cpu})
    assert cpus.core_split() == ({1}, {0})
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {3})
    assert cpus.core_split() is None


def test_interference_pairs_each_timed_job_alone_and_beside_in_alternating_order():
    from zmpbench.interference import ratios

    calls = []
    jobs = [Job("t", "straight-v1:ramped", "kajita-preview", {"preview_samples": 40})]
    found = ratios(jobs, lambda: calls.append("pause"), lambda: calls.append("resume"), 2)
    # round 0 alone then beside, round 1 beside then alone; paused after each pair
    assert calls == ["pause", "resume", "pause", "resume", "pause", "pause"]
    for measure in ("compute_ms", "step_us_median"):
        assert len(found[measure]) == 2 and np.all(found[measure] > 0)


def children_of(pid: int) -> list[tuple[int, str]]:
    """(pid, state) of the processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append((int(stat.parent.name), fields[0]))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_children_that_sent_their_row_are_all_reaped_by_the_end(tmp_path, logged_registered):
    before = {pid for pid, _ in children_of(os.getpid())}
    jobs = logged_jobs(tmp_path / "log", "sweep", 6, 0.0)
    rows = list(LocalExecutor(2).map_unordered(jobs))
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows)
    left = [(pid, state) for pid, state in children_of(os.getpid()) if pid not in before]
    assert left == []  # neither running nor zombies
    assert executors._EXITING == []


def test_interference_measures_each_chosen_generator_apart():
    from zmpbench.interference import groups_of

    jobs = [Job("t", "straight-v1:ramped", g) for g in ("a", "b", "a", "c")]
    assert groups_of(jobs, None) == {"": jobs}
    groups = groups_of(jobs, ["a", "c"])
    assert list(groups) == ["a", "c"]
    assert groups["a"] == [jobs[0], jobs[2]] and groups["c"] == [jobs[3]]


@pytest.fixture
def small_batches(monkeypatch):
    """Batches of up to 4 jobs however few jobs there are."""
    monkeypatch.setattr(executors, "MAX_BATCH", 4)
    monkeypatch.setattr(executors, "BATCHES_PER_SLOT", 1)


def test_a_forked_child_runs_several_jobs_and_a_crash_or_time_out_loses_only_its_own(
    tmp_path, faulty_registered, logged_registered, small_batches
):
    """Jobs share children; a job that kills its child (SIGSEGV) or runs past its limit
    gets its failed row, and the jobs its child had not started run in other children."""
    logged = logged_jobs(tmp_path / "log", "sweep", 10, 0.0)
    faulty = [
        Job("sweep", "straight-v1:ramped", "test-faulty", {"mode": m}) for m in ("crash", "sleep")
    ]
    jobs = logged[:3] + faulty[:1] + logged[3:6] + faulty[1:] + logged[6:]
    rows = pd.DataFrame(list(LocalExecutor(2, timeout_s=3.0).map_unordered(jobs)))
    assert len(rows) == len(jobs) == 12
    by_generator = rows.groupby("generator")["status"].apply(list).to_dict()
    assert by_generator["test-logged"] == ["ok"] * 10
    errors = rows.set_index("params").loc[:, "error"]
    assert "worker process died (exit code -11)" in errors['{"mode": "crash"}']
    assert "timed out after 3 s" in errors['{"mode": "sleep"}']
    pids = processes(tmp_path / "log")
    assert len(pids) == 10 and len(set(pids)) < 10  # children ran several jobs each
    assert (rows.loc[rows["status"] == "ok", "wall_ms"] > 0).all()


def test_a_job_gives_the_same_row_alone_and_after_others_in_one_child(small_batches):
    """A child that ran other jobs before gives a job the row it gets alone (accuracy)."""
    jobs = [
        Job("t", "straight-v1:ramped", "kajita-preview", {"preview_samples": 80}),
        Job("t", "turn-v1:stepped", "exact"),
        Job("t", "straight-v1:ramped", "hong-pzcsa", {}, loop="stabilizer"),
        Job("t", "straight-v1:ramped", "dcm-vrp"),
    ]
    together = {r["generator"]: r for r in LocalExecutor(1).map_unordered(jobs)}
    for job in jobs:
        alone = next(LocalExecutor(1).map_unordered([job]))
        row = together[job.generator]
        assert row["status"] == alone["status"] == "ok"
        for metric in ("zmp_rms_m", "zmp_max_m", "com_error_max_m"):
            if metric in alone and alone[metric] == alone[metric]:  # defined (not NaN)
                scale = 1e-12 * max(1.0, abs(alone[metric]))
                assert abs(row[metric] - alone[metric]) <= scale, (job.generator, metric)
