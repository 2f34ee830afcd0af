"""The CPUs of this machine that timed jobs and the others use (:mod:`zmpbench.executors`):
a core of its own for the timed ones, none of the others on an SMT sibling of it."""

from __future__ import annotations

import os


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


def pin(pid: int, cpus: set[int]) -> None:
    """Let process ``pid`` run on ``cpus`` only; a process already gone is left alone (its
    end is reported where it is collected)."""
    try:
        os.sched_setaffinity(pid, cpus)
    except OSError:
        pass
