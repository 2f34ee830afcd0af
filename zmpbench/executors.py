"""Where benchmark jobs run: local processes (default) or a Dask cluster.

Every job runs in a child process of its own, so that a job that exceeds its time limit
can be killed, and a generator that crashes the interpreter (a segfault in a native
solver) only loses its own row. The child is forked from the parent, which has built the
scenarios' references and exact solutions and imported the generators' packages before
(:func:`prewarm`), so no child repeats that work; a job marked ``fresh_process`` (memory
experiments) runs in a fresh interpreter instead, whose peak memory is that of the run
and what it imports. Both kinds share the ``n_jobs`` slots of :class:`LocalExecutor`.
A job marked ``exclusive`` (timing experiments) runs one at a time, pinned to a core of
its own while the other jobs run beside it on the other cores (:func:`core_split`; none
of them on an SMT sibling of its core), or, where the machine has no such pair of cores,
alone after the others. Executors yield rows as they finish, in completion order, each
with the job's wall time as the parent saw it (``wall_ms``: process start-up included),
how many jobs the executor ran at once (``slots``) and whether a timed job had a core of
its own beside others (``own_core``); the caller writes each one at once.

This module, and what it imports to run a job, imports neither matplotlib nor pandas.
"""

from __future__ import annotations

import os
import pickle
import signal
import time
from collections.abc import Generator, Iterable
from multiprocessing.connection import wait
from typing import Any

from zmpbench.bench import Job, evaluate, failed_row, reference_and_exact
from zmpbench.errors import MissingDependency
from zmpbench.optional import import_optional, install_hint
from zmpbench.results import params_json
from zmpbench.shared import shared_folder

#: default per-run time limit [s]; the longest built-in run takes a few seconds
DEFAULT_TIMEOUT_S = 600.0

#: the signals that interrupt a run (Ctrl-C, and SIGTERM: :mod:`zmpbench.campaign`)
INTERRUPTS = {signal.SIGINT, signal.SIGTERM}


class _ForkedRun:
    """One job in a child made with os.fork (allowed inside daemonic Dask workers, where
    multiprocessing refuses to start children); the row comes back pickled over a pipe."""

    def __init__(self, job: Job, cpus: set[int] | None = None) -> None:
        self.job, self.cpus = job, cpus
        self.start = time.monotonic()
        read_fd, write_fd = os.pipe()
        # Ctrl-C and SIGTERM wait until the fork is over: arriving inside os.fork, their
        # exception would be raised in an at-fork callback, whose exceptions Python ignores
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPTS)
        self.pid = os.fork()
        if self.pid == 0:  # the child: evaluate, send the row, leave without cleanup
            status = 0
            # an interrupt is the parent's to handle: it kills its children and keeps rows
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            try:
                os.close(read_fd)
                if cpus:
                    os.sched_setaffinity(0, cpus)
                try:
                    row = evaluate(job)
                except BaseException as exc:  # evaluate does not raise; guard the pipe
                    row = failed_row(job, f"worker error: {type(exc).__name__}: {exc}")
                data = pickle.dumps(row)
                view = memoryview(data)
                while view:
                    view = view[os.write(write_fd, view) :]
                os.close(write_fd)  # the row is back now, not once this address space is gone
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

    def fileno(self) -> int:
        return self.fd

    def collect(self) -> dict[str, Any]:
        """The row; a child that sent one is reaped later (:func:`_reap`): its exit tears
        down its copy of the parent's memory (10-20 ms here)."""
        chunks = []
        while chunk := os.read(self.fd, 1 << 16):
            chunks.append(chunk)
        os.close(self.fd)
        try:
            row = pickle.loads(b"".join(chunks))
        except Exception:
            _, status = os.waitpid(self.pid, 0)
            code = os.waitstatus_to_exitcode(status)
            row = failed_row(self.job, f"worker process died (exit code {code})")
        else:
            _EXITING.append(self.pid)
            _reap(block=False)
        return _timed(row, self.start)

    def kill(self) -> None:
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(self.pid, 0)
        os.close(self.fd)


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


class _FreshRun:
    """One job in a fresh interpreter (``python -m zmpbench.executors``): the pickled job
    on its stdin, the pickled row, with its peak memory, on its stdout."""

    def __init__(self, job: Job, cpus: set[int] | None = None) -> None:
        import subprocess
        import sys
        import tempfile

        self.job, self.cpus = job, cpus
        self.start = time.monotonic()
        self.stderr = tempfile.TemporaryFile()  # a pipe could fill up and block the child
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "zmpbench.executors"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            start_new_session=True,  # Ctrl-C is the parent's; it stops the child
        )
        try:
            self.proc.stdin.write(pickle.dumps(job))
            self.proc.stdin.close()
        except BrokenPipeError:  # died at start: collect() reports how
            pass
        self.fd = self.proc.stdout.fileno()
        if cpus:  # before its imports are over: start-up takes far longer than this
            try:
                os.sched_setaffinity(self.proc.pid, cpus)
            except OSError:  # died at start: collect() reports how
                pass

    def fileno(self) -> int:
        return self.fd

    def collect(self) -> dict[str, Any]:
        data = self.proc.stdout.read()
        self.proc.stdout.close()
        code = self.proc.wait()
        try:
            row = pickle.loads(data)
        except Exception:
            self.stderr.seek(0)
            tail = self.stderr.read().decode(errors="replace").strip().splitlines()[-1:]
            row = failed_row(
                self.job,
                f"interpreter exited with {code}: {tail[0] if tail else 'no output'}",
            )
        self.stderr.close()
        return _timed(row, self.start)

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait()
        self.proc.stdout.close()
        self.stderr.close()


def _timed(row: dict[str, Any], start: float) -> dict[str, Any]:
    """``row`` with the job's wall time [ms] from its process's start to its row back."""
    row["wall_ms"] = (time.monotonic() - start) * 1e3
    return row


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
        running: list[_ForkedRun | _FreshRun] = []
        parent_cpus = os.sched_getaffinity(0) if split else None
        try:
            if split:  # the parent too stays off the timed core while timed jobs remain
                os.sched_setaffinity(0, split[1])
            while timed or rest or running:
                timing = any(r.job.exclusive for r in running)
                if timed and not timing and (split or not (rest or running)):
                    running.append(self._start(timed.pop(), split[0] if split else None))
                    timing = True
                beside = split is not None and bool(timed or timing)
                if parent_cpus is not None and not beside:  # the timed jobs are over
                    os.sched_setaffinity(0, parent_cpus)
                    parent_cpus = None
                # beside a timed job, the other slots; without a split, none
                free = (
                    self.n_jobs - (1 if beside else 0) - sum(not r.job.exclusive for r in running)
                )
                while rest and free > 0 and not (timing and not split):
                    running.append(self._start(rest.pop(), split[1] if beside else None))
                    free -= 1
                deadline = min(r.start for r in running) + self.timeout_s
                for run in wait(running, timeout=max(0.0, deadline - time.monotonic())):
                    running.remove(run)
                    yield self._annotated(run, run.collect(), split)
                now = time.monotonic()
                for run in [r for r in running if now - r.start >= self.timeout_s]:
                    running.remove(run)
                    run.kill()
                    failed = failed_row(
                        run.job, f"timed out after {self.timeout_s:g} s (--timeout)"
                    )
                    yield self._annotated(run, failed, split)
        finally:  # interrupted: stop the children still running
            for run in running:
                run.kill()
            _reap(block=True)
            if parent_cpus is not None:
                os.sched_setaffinity(0, parent_cpus)

    def _start(self, job: Job, cpus: set[int] | None) -> _ForkedRun | _FreshRun:
        fresh = self.fresh_all or job.fresh_process
        return _FreshRun(job, cpus) if fresh else _ForkedRun(job, cpus)

    def _annotated(self, run, row: dict[str, Any], split) -> dict[str, Any]:
        """``row`` with its ``slots`` (1: a timed job alone) and ``own_core``."""
        own = run.job.exclusive and split is not None
        row["slots"] = self.n_jobs if own or not run.job.exclusive else 1
        row["own_core"] = True if own else None
        return row


def core_split() -> tuple[set[int], set[int]] | None:
    """A core for timed jobs and the CPUs other jobs may use beside it: this process's
    CPUs but the timed one and its SMT siblings (hyperthreads, which share its core's
    execution units); None where none is left (one CPU, or two threads of one core) or
    the platform cannot pin processes (not Linux): timed jobs then run alone."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        return None
    timed = cpus[-1]
    others = set(cpus) - siblings(timed) - {timed}
    return ({timed}, others) if others else None


def siblings(cpu: int) -> set[int]:
    """The CPUs sharing a physical core with ``cpu``, itself included (kernel topology)."""
    path = f"/sys/devices/system/cpu/cpu{cpu}/topology/thread_siblings_list"
    try:
        with open(path) as fh:
            text = fh.read().strip()
    except OSError:
        return {cpu}
    out: set[int] = set()
    for part in filter(None, text.split(",")):
        lo, _, hi = part.partition("-")
        out.update(range(int(lo), int(hi or lo) + 1))
    return out or {cpu}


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


def peak_rss_mb() -> float:
    """This process's peak resident memory [MB]. On Linux the high-water mark of its own
    address space (``VmHWM``): ``ru_maxrss`` would carry over the peak of the parent a
    fresh interpreter was started from (exec keeps it), not this run's."""
    import resource
    import sys

    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB; bytes on macOS
    return peak / (1024.0**2 if sys.platform == "darwin" else 1024.0)


def _fresh_main() -> None:
    """Entry of a fresh interpreter: a pickled Job on stdin, the pickled row on stdout."""
    import sys

    job = pickle.loads(sys.stdin.buffer.read())
    row = evaluate(job)
    row["peak_rss_mb"] = peak_rss_mb()
    sys.stdout.buffer.write(pickle.dumps(row))


if __name__ == "__main__":
    _fresh_main()
