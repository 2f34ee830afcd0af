"""Evaluate benchmark jobs: one job is one generator with one parameter set on one scenario.

A job builds its reference, runs the generator through :func:`zmpbench.runner.run`, takes
every metric against the exact solution of the same reference and returns one results
row. Nothing a generator does can make ``evaluate`` raise: it returns a failed row.
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from zmpbench import __version__
from zmpbench.errors import MissingDependency
from zmpbench.generators.base import make
from zmpbench.generators.exact import exact_com
from zmpbench.machine import machine_id
from zmpbench.metrics import trajectory_metrics
from zmpbench.model import CartTable
from zmpbench.results import append_rows, params_json, read_results, repair_results, run_key
from zmpbench.runner import run
from zmpbench.scenarios import Reference, get_scenario
from zmpbench.trajectory import Trajectory


@dataclass(frozen=True)
class Job:
    """One benchmark run: generator ``generator`` with ``params`` on ``scenario``."""

    experiment: str
    scenario: str
    generator: str
    params: dict[str, Any] = field(default_factory=dict)
    model: CartTable = field(default_factory=CartTable)
    trajectory_dir: str | None = None

    @property
    def key(self) -> str:
        return run_key(self.experiment, self.scenario, self.generator, self.params, __version__)

    def __hash__(self) -> int:
        return hash(self.key)


@functools.lru_cache(maxsize=64)
def reference_and_exact(scenario: str, model: CartTable) -> tuple[Reference, np.ndarray]:
    """The scenario's reference and the exact CoM states on it (cached per process)."""
    reference = get_scenario(scenario, model.dt_s)
    states, _ = exact_com(model, reference.zmp)
    return reference, states


def base_row(job: Job) -> dict[str, Any]:
    """The identity columns of a job's results row."""
    return {
        "experiment": job.experiment,
        "scenario": job.scenario,
        "generator": job.generator,
        "params": params_json(job.params),
        "dt_s": job.model.dt_s,
        "com_height_m": job.model.com_height_m,
        "zmpbench_version": __version__,
        "machine": machine_id(),
        "run_key": job.key,
    }


def failed_row(job: Job, message: str) -> dict[str, Any]:
    """The row of a job that could not complete."""
    return {**base_row(job), "status": "failed", "error": message}


def evaluate(job: Job) -> dict[str, Any]:
    """Run one job and return its results row (status 'failed' on any error, 'skipped'
    when an optional dependency is missing)."""
    row = base_row(job)
    try:
        reference, exact_states = reference_and_exact(job.scenario, job.model)
        generator = make(job.generator, **job.params)
    except MissingDependency as exc:
        row.update(status="skipped", error=str(exc))
        return row
    except Exception as exc:
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        return row
    traj = run(generator, reference, job.model)
    row["n_samples"] = reference.n
    row["preview_samples"] = traj.preview_samples
    row["preview_s"] = traj.preview_samples * job.model.dt_s
    row["status"] = traj.status
    row["error"] = traj.error
    row["extras"] = traj.extras
    if traj.ok:
        try:
            row.update(trajectory_metrics(traj, reference, job.model, exact_states))
        except Exception as exc:  # a metric failing on odd output is the generator's fault
            row.update(status="failed", error=f"metrics: {type(exc).__name__}: {exc}")
        if job.trajectory_dir is not None:
            row["trajectory_file"] = save_trajectory(traj, reference, job)
    return row


def save_trajectory(traj: Trajectory, reference: Reference, job: Job) -> str:
    """Save what trajectory figures need to an .npz named after the run key."""
    digest = hashlib.sha1(job.key.encode()).hexdigest()[:12]
    path = Path(job.trajectory_dir) / f"{job.generator}-{digest}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path,
        t=traj.t,
        zmp_ref=reference.zmp,
        com=traj.com,
        zmp_claimed=traj.zmp_claimed if traj.zmp_claimed is not None else np.zeros((0, 2)),
        meta=json.dumps(
            {
                "generator": job.generator,
                "params": job.params,
                "scenario": job.scenario,
                "extras": traj.extras,
            },
            default=str,
        ),
    )
    return path.name


def load_trajectory(path: str | Path) -> dict[str, Any]:
    with np.load(path) as data:
        out = {k: data[k] for k in data.files}
    out["meta"] = json.loads(str(out["meta"]))
    if out["zmp_claimed"].shape[0] == 0:
        out["zmp_claimed"] = None
    return out


ProgressFn = Callable[[int, int, int], None]


def default_progress(done: int, failed: int, total: int) -> None:
    """A progress bar on a terminal; a line per tenth of the runs otherwise."""
    text = f"{done}/{total} runs, {failed} failed, {total - done} remaining"
    if sys.stderr.isatty():
        width = 30
        filled = int(width * done / max(total, 1))
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {text}")
        if done == total:
            sys.stderr.write("\n")
    elif done == total or done % max(1, total // 10) == 0:
        sys.stderr.write(text + "\n")
    sys.stderr.flush()


def execute(
    jobs: Iterable[Job],
    results_path: str | Path,
    executor=None,
    rerun: bool = False,
    progress: ProgressFn | None = default_progress,
) -> tuple[int, int, int]:
    """Run jobs, appending each row to ``results_path`` as soon as it finishes.

    executor : a :mod:`zmpbench.executors` executor (default: one local process at a time).
    Rows whose run key is already in the file, measured on this machine, are skipped
    unless ``rerun`` (the newest row of a key is the one reports use). Returns
    (ran, failed, skipped).
    """
    from zmpbench.executors import LocalExecutor

    executor = executor or LocalExecutor(1)
    jobs = list(dict.fromkeys(jobs))
    repair_results(results_path)
    done_keys = set()
    if not rerun:
        done = read_results(results_path)
        done_keys = set(done.loc[done["machine"] == machine_id(), "run_key"].dropna())
    todo = [j for j in jobs if j.key not in done_keys]
    skipped = len(jobs) - len(todo)
    failed = 0
    if progress and todo:
        progress(0, 0, len(todo))
    for i, row in enumerate(executor.map_unordered(todo), 1):
        failed += row.get("status") == "failed"
        append_rows(results_path, [row])
        if progress:
            progress(i, failed, len(todo))
    return len(todo), failed, skipped
