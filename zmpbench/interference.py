"""How much the runs beside a timed job slow it: the check behind running the jobs of
``exclusive`` experiments on a core of their own while other runs use the other cores
(:mod:`zmpbench.executors`, docs/experiments.md#timed-runs).

``python -m zmpbench.interference`` runs a sample of timed jobs (default: jobs of the
``timing`` and ``mpc`` experiments) in this process, pinned to the core timed jobs get,
while a neighbour process pinned to the other cores evaluates shared jobs in a loop
(default: ``push-recovery`` and ``replanning``). The neighbour is paused (SIGSTOP) and
resumed (SIGCONT) so that each timed job runs once alone and once beside it, in turn, the
order alternating from round to round: a machine whose speed drifts over minutes slows
both alike. Printed per measure (``compute_ms``, ``step_us_median``): the median ratio
beside / alone over every job and round, and its interquartile range; with
``--generators``, the timed jobs of those generators only, each generator apart.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np

from zmpbench.bench import Job, evaluate
from zmpbench.cpus import core_split
from zmpbench.executors import prewarm
from zmpbench.experiments import find_experiments_dir, load_experiment

#: the measures compared, beside over alone
MEASURES = ("compute_ms", "step_us_median")


def sample_jobs(names: list[str], per_experiment: int, directory=None) -> list[Job]:
    """The first ``per_experiment`` jobs of each experiment named (in the project's
    experiments folder, or ``directory``)."""
    folder = find_experiments_dir(directory)
    return [j for n in names for j in load_experiment(folder / f"{n}.toml").jobs[:per_experiment]]


def ratios(timed: list[Job], pause, resume, rounds: int) -> dict[str, np.ndarray]:
    """Per measure, the ratios beside / alone of every timed job in each round: ``resume``
    and ``pause`` start and stop what runs beside (alone first in even rounds)."""
    out: dict[str, list[float]] = {m: [] for m in MEASURES}
    for r in range(rounds):
        for job in timed:
            rows = {}
            for beside in (False, True) if r % 2 == 0 else (True, False):
                (resume if beside else pause)()
                rows[beside] = evaluate(job)
            pause()
            for m in MEASURES:
                a, b = rows[False].get(m), rows[True].get(m)
                if a is not None and b is not None and np.isfinite(a) and np.isfinite(b) and a > 0:
                    out[m].append(b / a)
    return {m: np.asarray(v) for m, v in out.items()}


def groups_of(jobs: list[Job], generators: list[str] | None) -> dict[str, list[Job]]:
    """The jobs of each of ``generators``, each measured apart, or all of them as one
    group named "" without a choice."""
    if not generators:
        return {"": jobs}
    return {g: [j for j in jobs if j.generator == g] for g in generators}


def _neighbour(names: list[str], per_experiment: int) -> None:
    """The neighbour's loop: evaluate the shared jobs over and over until killed."""
    jobs = sample_jobs(names, per_experiment)
    prewarm(jobs)
    k = 0
    while True:
        evaluate(jobs[k % len(jobs)])
        k += 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m zmpbench.interference", description=__doc__)
    p.add_argument("--timed", nargs="+", default=["timing", "mpc"], metavar="EXPERIMENT")
    p.add_argument("--beside", nargs="+", default=["push-recovery", "replanning"])
    p.add_argument("--jobs", type=int, default=10, help="jobs of each experiment (10)")
    p.add_argument("--rounds", type=int, default=3, help="alone/beside pairs per job (3)")
    p.add_argument("--generators", nargs="+", help="time only these generators' jobs")
    p.add_argument("--neighbour", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.neighbour:
        _neighbour(args.beside, args.jobs)
        return 0
    split = core_split()
    if split is None:
        print("no two separate cores here: timed jobs run alone, nothing to measure")
        return 0
    os.sched_setaffinity(0, split[0])
    timed = sample_jobs(args.timed, args.jobs)
    if args.generators:  # one generator's jobs at a time, each of them once
        timed = [replace(j, repeats=1) for j in timed if j.generator in args.generators]
    prewarm(timed)
    command = [sys.executable, "-m", "zmpbench.interference", "--neighbour", "--jobs"]
    neighbour = subprocess.Popen([*command, str(args.jobs), "--beside", *args.beside])
    try:
        os.sched_setaffinity(neighbour.pid, split[1])
        time.sleep(10)  # its imports and prewarm, before it is paused and resumed

        def signal_it(signum: int):
            return lambda: (os.kill(neighbour.pid, signum), time.sleep(0.05))

        pause, resume = signal_it(signal.SIGSTOP), signal_it(signal.SIGCONT)
        groups = groups_of(timed, args.generators)
        found = {g: ratios(jobs, pause, resume, args.rounds) for g, jobs in groups.items()}
    finally:
        neighbour.kill()
        neighbour.wait()
    print(f"timed core {sorted(split[0])}, beside on {sorted(split[1])}; {len(timed)} jobs")
    for group, measures in found.items():
        for m, values in measures.items():
            if len(values):
                q1, med, q3 = np.percentile(values, [25, 50, 75])
                name = f"{group} {m}" if group else m
                print(
                    f"{name}: beside / alone median {med:.3f} (IQR {q1:.3f}-{q3:.3f}, "
                    f"n={len(values)})"
                )
    return 0


if __name__ == "__main__":
    from zmpbench.__main__ import THREAD_VARIABLES

    if any(v not in os.environ for v in THREAD_VARIABLES):  # numpy is loaded: start again
        one = {v: os.environ.get(v, "1") for v in THREAD_VARIABLES}  # with one BLAS thread
        argv = [sys.executable, "-m", "zmpbench.interference", *sys.argv[1:]]
        os.execve(sys.executable, argv, {**os.environ, **one})
    sys.exit(main())
