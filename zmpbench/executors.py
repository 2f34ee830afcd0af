"""Where benchmark jobs run: local processes (default) or a Dask cluster.

Jobs run in child processes, so that a job that exceeds its time limit can be killed, and
a generator that crashes the interpreter (a segfault in a native solver) only loses its
own row. A child is forked from the parent, which has built the scenarios' references
and exact solutions and imported the generators' packages before (:func:`prewarm`), so no
child repeats that work. A forked child runs several jobs one after another (up to
:data:`MAX_BATCH`, fewer as the jobs run out): a fork and its exit cost more than many
jobs. Its rows come back one by one as each job ends; a job that crashes the child or
exceeds its limit loses its own row only, and the jobs it had not started are started
anew in other children. A job marked ``fresh_process`` (memory experiments) runs alone in
a fresh interpreter instead (:mod:`zmpbench.freshrun`), whose peak memory is that of the
run and what it imports. All kinds share the ``n_jobs`` slots of :class:`LocalExecutor`.
A job marked ``exclusive`` (timing experiments) runs alone in its child, one at a time,
pinned to a core of its own while the other jobs run beside it on the other cores
(:func:`zmpbench.cpus.core_split`; none of them on an SMT sibling of its core), or, where
the machine has no such pair of cores, alone after the others. Executors yield rows as
they finish, in completion order, each with the job's wall time as the parent saw it
(``wall_ms``: from its child's start, or from the row of the job before it in the same
child, to its row back), how many jobs the executor ran at once (``slots``) and whether
a timed job had a core of its own beside others (``own_core``); the caller writes each
one at once.

This module, and what it imports to run a job, imports neither matplotlib nor pandas.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
import time
from collections.abc import Generator, Iterable
from multiprocessing.connection import wait
from typing import Any

from zmpbench.bench import Job, evaluate, failed_row, reference_and_exact
from zmpbench.cpus import core_split, pin
from zmpbench.errors import MissingDependency
from zmpbench.freshrun import FreshRun, timed_row
from zmpbench.optional import import_optional, install_hint
from zmpbench.results import params_json
from zmpbench.shared import shared_folder

#: default per-run time limit [s]; the longest built-in run takes a few seconds
DEFAULT_TIMEOUT_S = 600.0

#: the most jobs one forked child runs, one after another (a fork and its child's exit
#: cost 30-60 ms of CPU beside a parent holding every package: more than many jobs)
MAX_BATCH = 16
#: while jobs are many, each slot's share of them is cut into at least this many children
BATCHES_PER_SLOT = 8

#: the signals that interrupt a run (Ctrl-C, and SIGTERM: :mod:`zmpbench.campaign`)
INTERRUPTS = {signal.SIGINT, signal.SIGTERM}


class _ForkedRun:
    """Jobs in a child made with os.fork (allowed inside daemonic Dask workers, where
    multiprocessing refuses to start children), one after another; each row comes back
    pickled over a pipe as its job ends, framed by its length. ``job`` is the job running
    now; after a death (or a kill) ``left`` are the jobs it never started."""

    def __init__(self, jobs: list[Job], cpus: set[int] | None = None) -> None:
        self.jobs, self.cpus, self.left = list(jobs), cpus, []
        self.start = time.monotonic()
        read_fd, write_fd = os.pipe()
        # Ctrl-C and SIGTERM wait until the fork is over: arriving inside os.fork, their
        # exception would be raised in an at-fork callback, whose exceptions Python ignores
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPTS)
        self.pid = os.fork()
        if self.pid == 0:  # the child: evaluate, send the rows, leave without cleanup
            status = 0
            # an interrupt is the parent's to handle: it kills its children and keeps rows
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            try:
                os.close(read_fd)
                if cpus:
                    os.sched_setaffinity(0, cpus)
                for job in self.jobs:
                    try:
                        row = evaluate(job)
                    except BaseException as exc:  # evaluate does not raise; guard the pipe
                        row = failed_row(job, f"worker error: {type(exc).__name__}: {exc}")
                    data = pickle.dumps(row)
                    view = memoryview(FRAME.pack(len(data)) + data)
                    while view:
                        view = view[os.write(write_fd, view) :]
                os.close(write_fd)  # the rows are back now, not once this address space is gone
            except BaseException:
                status = 1
            finally:
                os._exit(status)
        os.close(write_fd)
        self.fd = read_fd
        try:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a pending interrupt: raised here
        except BaseException:  # the child is nobody's yet: stop it before passing it on
            self.kill()
            raise

    @property
    def job(self) -> Job:
        return self.jobs[0]

    @property
    def done(self) -> bool:
        """Every job's row collected (or the child gone)."""
        return not self.jobs

    def fileno(self) -> int:
        return self.fd

    def collect(self) -> tuple[Job, dict[str, Any]]:
        """The running job and its row, the next job's clock started; a child that sent
        its last row is reaped later (:func:`_reap`): its exit tears down its copy of the
        parent's memory (10-20 ms here). A child that died: the job's failed row."""
        job = self.jobs.pop(0)
        size = _read(self.fd, FRAME.size)
        data = _read(self.fd, FRAME.unpack(size)[0]) if len(size) == FRAME.size else b""
        try:
            row = pickle.loads(data)
        except Exception:
            os.close(self.fd)
            _, status = os.waitpid(self.pid, 0)
            code = os.waitstatus_to_exitcode(status)
            row = failed_row(job, f"worker process died (exit code {code})")
            self.left, self.jobs = self.jobs, []
        else:
            if not self.jobs:
                os.close(self.fd)
                _EXITING.append(self.pid)
                _reap(block=False)
        row = timed_row(row, self.start)
        self.start = time.monotonic()
        return job, row

    def kill(self) -> None:
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(self.pid, 0)
        os.close(self.fd)
        self.left, self.jobs = self.jobs[1:], []


#: the length prefix of a row on a forked child's pipe
FRAME = struct.Struct("<Q")


def _read(fd: int, size: int) -> bytes:
    """``size`` bytes from ``fd``, or fewer at its end."""
    chunks, left = [], size
    while left and (chunk := os.read(fd, min(left, 1 << 20))):
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


#: children that sent their row and are exiting, not reaped yet
_EXITING: list[int] = []


def _reap(block: bool) -> None:
    """Reap the children of :data:`_EXITING` that have exited (``block``: all of them)."""
    for pid in list(_EXITING):
        try:
            done, _ = os.waitpid(pid, 0 if block else os.WNOHANG)
        except ChildProcessError:  # reaped elsewhere
            done = pid
        if done:
            _EXITING.remove(pid)


class LocalExecutor:
    """Up to ``n_jobs`` child processes at a time (forked, or fresh interpreters for jobs
    marked ``fresh_process``), each killed after ``timeout_s``. Jobs start in the order
    given, those marked ``exclusive`` one at a time on a core of their own beside the
    others (see the module docstring); ``fresh_all`` runs every job in a fresh
    interpreter."""

    def __init__(
        self, n_jobs: int = 1, timeout_s: float = DEFAULT_TIMEOUT_S, fresh_all: bool = False
    ) -> None:
        self.n_jobs = max(1, int(n_jobs))
        self.timeout_s = float(timeout_s)
        self.fresh_all = fresh_all

    def map_unordered(self, jobs: Iterable[Job]) -> Generator[dict[str, Any], None, None]:
        with shared_folder():  # what one job computes for the others (zmpbench.shared)
            yield from self._map(list(jobs))

    def _map(self, pending: list[Job]) -> Generator[dict[str, Any], None, None]:
        prewarm([j for j in pending if not (self.fresh_all or j.fresh_process)])
        timed = [j for j in reversed(pending) if j.exclusive]
        rest = [j for j in reversed(pending) if not j.exclusive]
        split = core_split() if timed and rest and self.n_jobs > 1 else None
        running: list[_ForkedRun | FreshRun] = []
        parent_cpus = os.sched_getaffinity(0) if split else None
        try:
            if split:  # the parent too stays off the timed core while timed jobs remain
                os.sched_setaffinity(0, split[1])
            while timed or rest or running:
                timing = any(r.job.exclusive for r in running)
                if timed and not timing and (split or not (rest or running)):
                    running.append(self._start([timed.pop()], split[0] if split else None))
                    timing = True
                beside = split is not None and bool(timed or timing)
                if parent_cpus is not None and not beside:  # the timed jobs are over
                    os.sched_setaffinity(0, parent_cpus)
                    for run in running:  # children with jobs left: every CPU now
                        pin(run.pid, parent_cpus)
                    parent_cpus = None
                # beside a timed job, the other slots; without a split, none
                free = (
                    self.n_jobs - (1 if beside else 0) - sum(not r.job.exclusive for r in running)
                )
                while rest and free > 0 and not (timing and not split):
                    running.append(self._start(self._batch(rest), split[1] if beside else None))
                    free -= 1
                deadline = min(r.start for r in running) + self.timeout_s
                for run in wait(running, timeout=max(0.0, deadline - time.monotonic())):
                    job, row = run.collect()
                    if run.done:
                        running.remove(run)
                        rest.extend(reversed(run.left))  # a child's death: started anew
                    yield self._annotated(job, row, split)
                now = time.monotonic()
                for run in [r for r in running if now - r.start >= self.timeout_s]:
                    running.remove(run)
                    job = run.job
                    run.kill()
                    rest.extend(reversed(run.left))
                    failed = failed_row(job, f"timed out after {self.timeout_s:g} s (--timeout)")
                    yield self._annotated(job, failed, split)
        finally:  # interrupted: stop the children still running
            for run in running:
                run.kill()
            _reap(block=True)
            if parent_cpus is not None:
                os.sched_setaffinity(0, parent_cpus)

    def _batch(self, rest: list[Job]) -> list[Job]:
        """The next jobs of ``rest`` (a stack) for one forked child: up to
        :data:`MAX_BATCH` that share it, fewer as the jobs run out (the last ones one
        each, so that the slots end together), one where a job runs in a fresh
        interpreter."""
        size = max(1, min(MAX_BATCH, len(rest) // (BATCHES_PER_SLOT * self.n_jobs)))
        batch = [rest.pop()]
        while len(batch) < size and rest and not (self._fresh(batch[0]) or self._fresh(rest[-1])):
            batch.append(rest.pop())
        return batch

    def _fresh(self, job: Job) -> bool:
        return self.fresh_all or job.fresh_process

    def _start(self, jobs: list[Job], cpus: set[int] | None) -> _ForkedRun | FreshRun:
        return FreshRun(jobs[0], cpus) if self._fresh(jobs[0]) else _ForkedRun(jobs, cpus)

    def _annotated(self, job: Job, row: dict[str, Any], split) -> dict[str, Any]:
        """``row`` with its ``slots`` (1: a timed job alone) and ``own_core``."""
        own = job.exclusive and split is not None
        row["slots"] = self.n_jobs if own or not job.exclusive else 1
        row["own_core"] = True if own else None
        return row


def evaluate_with_timeout(job: Job, timeout_s: float = DEFAULT_TIMEOUT_S) -> dict[str, Any]:
    """Evaluate one job in a forked child, killed after ``timeout_s`` (a Dask task): the
    row says nothing of slots, which are the cluster's."""
    row = next(LocalExecutor(1, timeout_s).map_unordered([job]))
    row.pop("slots", None)
    row.pop("own_core", None)
    return row


class DaskExecutor:
    """Jobs as tasks on a Dask distributed cluster (``pip install ".[dask]"``)."""

    def __init__(self, address: str, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        try:
            distributed = import_optional("distributed", install_hint("dask"))
        except MissingDependency as exc:
            raise MissingDependency(f"--scheduler needs Dask distributed: {exc}") from None
        self.client = distributed.Client(address, timeout="10s")
        self.timeout_s = float(timeout_s)

    def map_unordered(self, jobs: Iterable[Job]) -> Generator[dict[str, Any], None, None]:
        from distributed import as_completed

        jobs = list(jobs)
        futures = {
            self.client.submit(evaluate_with_timeout, job, self.timeout_s, pure=False): job
            for job in jobs
        }
        for future in as_completed(futures):
            try:
                yield future.result()
            except Exception as exc:  # a worker lost: the job is a failed row
                yield failed_row(futures[future], f"dask: {type(exc).__name__}: {exc}")

    def close(self) -> None:
        self.client.close()


def prewarm(jobs: list[Job]) -> None:
    """Before forking: build each scenario's reference and exact solution once, import
    each generator's optional packages once (timed as its first import, ``import_ms``,
    which the children inherit), and load each robot of the jobs (with a physics mode, its
    MuJoCo model too), so that no child repeats any of it."""
    from zmpbench.registry import make
    from zmpbench.runner import timed_import

    for scenario, model in dict.fromkeys((j.scenario, j.model) for j in jobs):
        try:
            reference_and_exact(scenario, model)
        except Exception:  # the job itself will report it as a failed row
            pass
    # every parameter set: a parameter may choose what is imported (mpc's solver)
    for job in {(j.generator, params_json(j.params)): j for j in jobs}.values():
        try:
            timed_import(make(job.generator, **job.params))
        except Exception:  # the job reports it (skipped or failed)
            pass
    for robot, physics in dict.fromkeys((j.robot, j.physics is not None) for j in jobs):
        if robot is not None:  # the robot's models and the modules its rows run
            try:
                _prewarm_robot(robot, physics)
            except Exception:  # the job reports it (skipped or failed)
                pass


def _prewarm_robot(robot: str, physics: bool) -> None:
    """Load ``robot`` (its pinocchio model) and import the whole-body modules; with
    ``physics``, also compile its MuJoCo model and import the physics modules."""
    from zmpbench.robots import evaluate, get_robot  # noqa: F401 (evaluate: for the children)

    loaded = get_robot(robot)
    if physics:
        from zmpbench.robots import execution, kicks  # noqa: F401
        from zmpbench.robots.physics import build

        build(loaded)


class FreshProcessExecutor(LocalExecutor):
    """Each job in a fresh Python interpreter, recording its peak memory (``peak_rss_mb``),
    ``n_jobs`` at a time (default one).

    Used for experiments that measure memory: a forked child would count its parent's
    pages, a fresh interpreter counts what one run (imports included) needs. Generators
    must be importable (built-in or installed plugins).
    """

    def __init__(self, timeout_s: float = DEFAULT_TIMEOUT_S, n_jobs: int = 1) -> None:
        super().__init__(n_jobs, timeout_s, fresh_all=True)
