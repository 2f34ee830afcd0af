"""A whole benchmark run: experiments -> jobs -> batches -> rows in the results store.

``run_campaign`` takes the experiments chosen on the command line, drops the jobs whose
rows this machine already measured (unless ``rerun``), runs the rest in batches (shared
jobs on the given executor; jobs of ``exclusive`` experiments, which measure time, one at
a time, on the local executor on a core of their own beside the shared jobs
(:mod:`zmpbench.executors`); jobs of ``fresh_process`` experiments, which measure memory,
each in a fresh interpreter), appends every row to the store the moment it finishes and shows one
progress bar for the whole run. Interrupted (Ctrl-C, SIGTERM) it stops its children and
keeps every finished row; at the end the store keeps only the newest row of each key.

A run that several experiments ask for (the same generator, parameters, scenario, model,
loop, robot and repeats: the 500 s walks of ``overview`` and ``memory``, say) runs once,
in the quietest place that has it (a fresh interpreter before one at a time before
shared), and its row is written for each of them; the copies name the experiment that
ran it (``measured_in``) and have no ``wall_ms``, so that no wall time is counted twice.

Every row it writes carries the command that measured it and the versions of the packages
it ran with (``command``, ``packages``), next to the machine and time ``evaluate`` stamps:
the report's provenance is read from the rows, so a resumed row keeps its own. A run
skipped here for a missing optional package never replaces a row that measured the same
key (on another machine, say): that row stays, and a later run here tries again.
"""

from __future__ import annotations

import dataclasses
import signal
import sys
import time
from collections.abc import Callable, Generator, Iterator, Sequence
from contextlib import closing, contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import pandas as pd
from tqdm import tqdm

from zmpbench.bench import Job
from zmpbench.executors import INTERRUPTS, FreshProcessExecutor, LocalExecutor
from zmpbench.machine import machine_id
from zmpbench.report.header import package_versions
from zmpbench.results import ResultsStore

if TYPE_CHECKING:
    from zmpbench.experiments import Experiment


class Executor(Protocol):
    def map_unordered(self, jobs: Sequence[Job]) -> Generator[dict[str, Any], None, None]: ...


@dataclass(frozen=True)
class Batch:
    """Jobs that run together on one executor."""

    name: str
    jobs: list[Job]
    executor: Executor
    #: of jobs that several batches hold, the one of the lowest rank runs (quietest first)
    rank: int = 2


@dataclass
class Summary:
    """What a campaign did: rows measured (``ran``, of which ``failed``), rows resumed
    from earlier results (``resumed``), runs skipped here whose earlier measured row was
    kept (``kept_measured``), and whether it was interrupted."""

    ran: int = 0
    failed: int = 0
    resumed: int = 0
    kept_measured: int = 0
    interrupted: bool = False
    wall_s: float = 0.0
    experiments: list[str] = field(default_factory=list)


def plan_batches(
    experiments: Sequence[Experiment],
    executor: Executor,
    timeout_s: float,
    distributed: bool = False,
) -> list[Batch]:
    """Split the experiments' jobs into the shared and one-at-a-time batches. On the local
    executor one batch holds them all: jobs of ``fresh_process`` experiments first (the
    longest), each in a fresh interpreter, and those of ``exclusive`` ones, which the
    executor runs one at a time on a core of their own beside the rest. With another
    executor the exclusive jobs run one at a time after the rest, and the fresh-interpreter
    ones after them. On a cluster (``distributed``) every job goes to ``executor``."""
    shared: list[Job] = []
    alone: list[Job] = []
    fresh: list[Job] = []
    for experiment in experiments:
        if distributed:
            target = shared
        elif experiment.fresh_process:
            target = fresh
        elif experiment.exclusive:
            target = alone
        else:
            target = shared
        target.extend(experiment.jobs)
    if isinstance(executor, LocalExecutor):
        shared, alone, fresh = fresh + alone + shared, [], []
    batches = [
        Batch("shared", _unique(shared), executor),
        Batch("one at a time", _unique(alone), LocalExecutor(1, timeout_s), rank=1),
        Batch("fresh interpreter", _unique(fresh), FreshProcessExecutor(timeout_s), rank=0),
    ]
    return [b for b in batches if b.jobs]


def _unique(jobs: list[Job]) -> list[Job]:
    return list(dict.fromkeys(jobs))


def _work(job: Job) -> Job:
    """What a job computes, whichever experiment asks for it (equal for equal work)."""
    return dataclasses.replace(
        job, experiment="", trajectory_dir=None, fresh_process=False, exclusive=False
    )


def share_work(batches: Sequence[Batch]) -> tuple[list[Batch], dict[str, list[Job]]]:
    """The batches with each job that other experiments also ask for kept once, and, per
    kept job's key, the jobs whose rows are copies of its row. The kept one is the job of
    the lowest rank: in a fresh interpreter first (it measures memory too), then an
    exclusive one, then by its batch's rank; a job
    that saves its trajectory is kept before one that does not, and one that saves it
    elsewhere than the kept one is not a copy (it runs itself)."""
    candidates: dict[Job, list[tuple[int, Job]]] = {}
    for batch in batches:
        for job in batch.jobs:
            rank = 0 if job.fresh_process else 1 if job.exclusive else batch.rank
            candidates.setdefault(_work(job), []).append((rank, job))
    copies: dict[str, list[Job]] = {}
    dropped: set[str] = set()
    for group in candidates.values():
        if len(group) < 2:
            continue
        group.sort(key=lambda item: (item[0], item[1].trajectory_dir is None))
        kept = group[0][1]
        for _, job in group[1:]:
            if job.key != kept.key and job.trajectory_dir in (None, kept.trajectory_dir):
                copies.setdefault(kept.key, []).append(job)
                dropped.add(job.key)
    kept_batches = [
        dataclasses.replace(b, jobs=[j for j in b.jobs if j.key not in dropped]) for b in batches
    ]
    return [b for b in kept_batches if b.jobs], copies


def copied_row(row: dict[str, Any], job: Job) -> dict[str, Any]:
    """``row``, measured for another experiment's job, as the row of ``job``."""
    return {
        **row,
        "experiment": job.experiment,
        "run_key": job.key,
        "trajectory_file": row.get("trajectory_file") if job.trajectory_dir else None,
        "wall_ms": None,
        "measured_in": row.get("experiment"),
    }


class Interrupted(Exception):
    """Raised in the main thread by SIGTERM, so that it ends a run like Ctrl-C."""


@contextmanager
def _sigterm_interrupts() -> Iterator[list[bool]]:
    """SIGTERM raises :class:`Interrupted` in the main thread. The signal is also recorded
    (the list yielded holds True once it came), because a signal that arrives while
    Python runs a callback whose exceptions it ignores (an at-fork handler, a finalizer)
    loses the exception: the loop that takes the rows checks the record after each."""
    received = [False]

    def handler(signum: int, frame: object) -> None:
        received[0] = True
        raise Interrupted()

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield received
        return
    try:
        yield received
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def _interrupts_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM held while the block runs and delivered after it, so that an
    interrupt never falls between a row written and the row counted."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPTS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class Progress:
    """One bar for the whole run (tqdm) on a terminal: elapsed, ETA, the current
    experiment, done and failed counts; on a log (not a terminal), a plain line every
    tenth of the runs or every 30 s."""

    def __init__(self, total: int, stream=None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.total, self.done, self.failed = total, 0, 0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = self.last_line = time.monotonic()
        self.bar = (
            tqdm(total=total, file=self.stream, unit="run", dynamic_ncols=True)
            if self.tty and total
            else None
        )

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += row.get("status") == "failed"
        experiment = row.get("experiment", "")
        if self.bar is not None:
            self.bar.set_postfix_str(f"{experiment}, {self.failed} failed", refresh=False)
            self.bar.update(1)
            return
        now = time.monotonic()
        step = max(1, self.total // 10)
        if self.done == self.total or self.done % step == 0 or now - self.last_line >= 30:
            self.last_line = now
            elapsed = now - self.start
            eta = elapsed / self.done * (self.total - self.done)
            print(
                f"{self.done}/{self.total} runs, {self.failed} failed, {experiment}; "
                f"elapsed {elapsed:.0f} s, ETA {eta:.0f} s",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_campaign(
    experiments: Sequence[Experiment],
    store: ResultsStore,
    executor: Executor | None = None,
    *,
    timeout_s: float = 600.0,
    distributed: bool = False,
    rerun: bool = False,
    progress: bool = True,
    command: str = "zmpbench.run_campaign",
    keep: Callable[[pd.DataFrame], pd.DataFrame] | None = None,
) -> Summary:
    """Run the experiments' jobs into ``store`` (see the module docstring); ``command``
    is recorded in every row measured; ``keep`` as for :func:`run_batches`."""
    executor = executor or LocalExecutor(1, timeout_s)
    batches = plan_batches(experiments, executor, timeout_s, distributed)
    summary = run_batches(
        batches, store, rerun=rerun, progress=progress, command=command, keep=keep
    )
    summary.experiments = [e.name for e in experiments]
    return summary


def run_batches(
    batches: Sequence[Batch],
    store: ResultsStore,
    *,
    rerun: bool = False,
    progress: bool = True,
    command: str = "zmpbench.run_batches",
    keep: Callable[[pd.DataFrame], pd.DataFrame] | None = None,
) -> Summary:
    """Run batches one after the other, each row appended to ``store`` as it finishes,
    stamped with ``command`` and the package versions; at the end of a run that was not
    interrupted, the store keeps only ``keep(rows)`` (e.g. the rows the report uses).

    Jobs whose key this machine already measured are resumed (not run) unless
    ``rerun``. The store is locked for the whole run (a second run on the same file stops
    with ResultsError). Never raises for a failing job; an interrupt ends the run early
    with ``Summary.interrupted`` set and every finished row kept.
    """
    t0 = time.perf_counter()
    summary = Summary()
    stamp = {"command": command, "packages": package_versions()}
    with store.lock():
        earlier = store.read()
        measured = set(earlier.loc[earlier["status"] != "skipped", "run_key"].dropna())
        done = set() if rerun else store.done_keys(machine_id())
        todo = []
        for batch in batches:
            jobs = [j for j in _unique(batch.jobs) if j.key not in done]
            summary.resumed += len(_unique(batch.jobs)) - len(jobs)
            if jobs:
                todo.append(dataclasses.replace(batch, jobs=jobs))
        todo, copies = share_work(todo)
        total = sum(len(b.jobs) for b in todo) + sum(map(len, copies.values()))
        bar = Progress(total) if progress else None
        try:
            with _sigterm_interrupts() as terminated:
                for batch in todo:
                    # how many runs ran at once beside this row's (its wall time's share),
                    # unless the executor says so for each row (zmpbench.executors)
                    slots = {"slots": getattr(batch.executor, "n_jobs", None)}
                    with closing(batch.executor.map_unordered(batch.jobs)) as rows:
                        for first in rows:
                            others = copies.get(first.get("run_key"), [])
                            for row in [first, *(copied_row(first, job) for job in others)]:
                                if row.get("status") == "skipped" and row["run_key"] in measured:
                                    summary.kept_measured += 1  # keep what was measured
                                else:
                                    with _interrupts_held():  # a row is kept and counted
                                        store.append([{**slots, **row, **stamp}])
                                        summary.ran += 1
                                summary.failed += row.get("status") == "failed"
                                if bar is not None:
                                    bar.update(row)
                            if terminated[0]:  # its exception lost in an ignored callback
                                raise Interrupted()
        except (KeyboardInterrupt, Interrupted):
            summary.interrupted = True
        finally:
            if bar is not None:
                bar.close()
            store.compact()
        if keep is not None and not summary.interrupted:
            rows = store.read()
            kept = keep(rows)
            if not kept.index.equals(rows.index):  # rows dropped, or put in order
                store.write(kept)
    summary.wall_s = time.perf_counter() - t0
    return summary
