"""The ``run`` and ``report`` commands: where they write, what they refuse, in which order.

Where (:func:`output_folder`): ``--out`` if given; else ``reports`` for the project's own
experiments folder (``./experiments``, or the source checkout's) and ``DIR/reports`` for
any other ``--experiments DIR``, so that a folder of your own never writes into the
committed report; ``--quick`` writes into the ``quick/`` sub-folder of that (ignored by
git), never over the full results, report or figures. ``report --results FILE`` writes
next to FILE unless ``--out`` says otherwise.

What is refused (exit 2): an output folder that cannot be created or written
(:func:`zmpbench.outputs.check_output_folder`), before anything runs; and
(:func:`check_store_experiments`) running or reporting an
experiments folder other than the project's into a results file that holds rows of
experiments the folder does not define; its report, built from the whole results file,
would leave their sections out. (Rows of an experiment deleted from the project's own
folder are kept in the file and counted in a note of the report, not reported.)

What is said first (:func:`measured_elsewhere_notice`): a run resumes only rows measured
on this machine, so when rows of the runs it covers were measured on another one it says,
before it starts, how many, that it measures them again and replaces them with the report,
figures and extracts of OUT, and that ``--out DIR`` writes elsewhere (then ``zmpbench
compare`` puts the two side by side). A message on stderr, not a question: a run in CI
or a script has no one to answer.

In which order (:func:`run_experiments`): the campaign (:mod:`zmpbench.campaign`) appends
rows to ``OUT/results.csv`` and leaves of the rows of the folder's experiments only the
newest of each run the experiment files define now (rows of other experiments stay); the
extracts of the saved trajectories are cut (:mod:`zmpbench.report.extracts`); the report
is rebuilt from the whole results file, so a run of some experiments updates their
sections and keeps every other one. ``report`` reports the same rows, and runs nothing.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from zmpbench.errors import UsageError, ZmpBenchError
from zmpbench.outputs import check_output_folder

if TYPE_CHECKING:
    import pandas as pd

    from zmpbench.campaign import Summary
    from zmpbench.experiments import Experiment
    from zmpbench.results import ResultsStore

#: the results and reports folder of the project's own experiments
DEFAULT_OUT = Path("reports")
#: the sub-folder of the output folder that ``--quick`` writes into
QUICK_DIR = "quick"
#: the per-run time limit of ``run`` [s]
DEFAULT_TIMEOUT_S = 600.0


def is_project_folder(directory: Path) -> bool:
    """Whether ``directory`` is the experiments folder found without ``--experiments``."""
    from zmpbench.experiments import find_experiments_dir

    try:
        return directory.resolve() == find_experiments_dir(None).resolve()
    except ZmpBenchError:  # no default folder at all: every folder is someone else's
        return False


def output_folder(out: str | Path | None, experiments_dir: Path, quick: bool) -> Path:
    """Where a run (or report) of the experiments in ``experiments_dir`` writes: see the
    module docstring."""
    if out is not None:
        base = Path(out)
    elif is_project_folder(experiments_dir):
        base = DEFAULT_OUT
    else:
        base = experiments_dir / DEFAULT_OUT.name
    return base / QUICK_DIR if quick else base


def check_store_experiments(store: ResultsStore, names: list[str], directory: Path) -> None:
    """Refuse a results file holding rows of experiments that ``directory`` (a folder other
    than the project's) does not define: see the module docstring."""
    if is_project_folder(directory):
        return
    others = sorted(set(store.read()["experiment"].dropna()) - set(names))
    if others:
        raise UsageError(
            f"{store.path} holds rows of experiments that {directory} does not define "
            f"({', '.join(others)}); a report of {directory} would leave their sections "
            f"out: give another --out (by default, {directory / DEFAULT_OUT.name})"
        )


def load_folder(
    directory: Path, out: Path | None, quick: bool = False
) -> tuple[list[str], list[Experiment]]:
    """(names, loaded experiments) of an experiments folder; a run saves trajectories
    under ``out`` (None: no run, nothing saved)."""
    from zmpbench.experiments import experiment_names, load_experiment

    names = experiment_names(directory)
    if QUICK_DIR in names:
        raise UsageError(
            f"{directory / QUICK_DIR}.toml: an experiment may not be named {QUICK_DIR!r} "
            f"(OUT/{QUICK_DIR}/ holds the output of --quick); rename it"
        )
    loaded = [
        load_experiment(directory / f"{n}.toml", quick=quick, trajectory_root=out) for n in names
    ]
    return names, loaded


def defined_measurements(experiments: list[Experiment]) -> set[str]:
    """The measurements (:func:`zmpbench.report.measurement`) of the experiments' jobs."""
    from zmpbench.report import measurement

    return {measurement(job.key) for e in experiments for job in e.jobs}


def keep_defined(experiments: list[Experiment]) -> Callable[[pd.DataFrame], pd.DataFrame]:
    """What a run leaves in its results file: of the rows of ``experiments`` (the folder's),
    the newest of each run they define (:func:`zmpbench.report.rows_used`), in the order
    they define their runs, not the order the runs finished in (which the scheduling
    decides; the report draws rows in file order); every other row where it was."""
    from zmpbench.report import rows_used

    names = {e.name for e in experiments}
    defined = defined_measurements(experiments)
    rank = {job.key: i for i, job in enumerate(j for e in experiments for j in e.jobs)}

    def keep(rows: pd.DataFrame) -> pd.DataFrame:
        ours = rows["experiment"].isin(names)
        used = rows_used(rows[ours], defined)
        index = sorted({*used.index, *rows.index[~ours]})
        mine = [i for i in index if ours[i]]
        ordered = iter(sorted(mine, key=lambda i: rank.get(rows.at[i, "run_key"], len(rank))))
        return rows.loc[[next(ordered) if ours[i] else i for i in index]]

    return keep


def measured_elsewhere_notice(
    store: ResultsStore, experiments: list[Experiment], out: Path, machine: str
) -> str | None:
    """What a run says before it starts when rows of the runs it covers in ``store`` were
    measured on a machine other than ``machine`` (a machine id): a run resumes only this
    machine's rows, so it measures those again and replaces them, and rewrites the report,
    figures and extracts in ``out``. None when there are no such rows."""
    keys = {job.key for e in experiments for job in e.jobs}
    rows = store.latest()
    rows = rows[rows["run_key"].isin(keys)]
    elsewhere = rows[rows["machine"].fillna("") != machine]
    if elsewhere.empty:
        return None
    machines = sorted(set(elsewhere["machine_info"].dropna()) or set(elsewhere["machine"].dropna()))
    on = machines[0] if len(machines) == 1 else f"{len(machines)} other machines"
    return (
        f"{len(elsewhere)} of the {len(rows)} rows of {store.path} that this run covers were "
        f"measured on another machine ({on}).\n"
        f"This machine (id {machine}) measures them again: those rows, and the report, "
        f"figures and extracts in {out}, will be replaced.\n"
        f"To keep them, run with --out DIR instead; then `zmpbench compare {store.path} "
        "DIR/results.csv` compares the two."
    )


def run_command(args: argparse.Namespace) -> str:
    """The command a run records in its rows: the options that change what is measured
    (never --out)."""
    parts = ["zmpbench", "run", args.name]
    parts += ["--quick"] * bool(args.quick) + ["--rerun"] * bool(args.rerun)
    if args.jobs is not None:
        parts += ["--jobs", str(args.jobs)]
    if args.timeout != DEFAULT_TIMEOUT_S:
        parts += ["--timeout", f"{args.timeout:g}"]
    if args.scheduler:
        parts += ["--scheduler", args.scheduler]
    if args.experiments:
        parts += ["--experiments", args.experiments]
    return " ".join(parts)


def run_experiments(args: argparse.Namespace) -> Summary:
    """``zmpbench run``: the campaign, the extracts, the report (module docstring)."""
    from zmpbench.campaign import run_campaign
    from zmpbench.executors import DaskExecutor, LocalExecutor
    from zmpbench.experiments import find_experiments_dir
    from zmpbench.results import ResultsStore

    t0 = time.perf_counter()
    if args.timeout <= 0:
        raise UsageError(f"--timeout must be positive, got {args.timeout:g}")
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(
            f"--jobs must be at least 1 (default: {os.cpu_count()} cores), got {args.jobs}"
        )
    directory = find_experiments_dir(args.experiments)
    out = output_folder(args.out, directory, args.quick)
    check_output_folder(out, "--out" if args.out else "the output folder", args.out)
    names, experiments = load_folder(directory, out, quick=args.quick)
    if args.name != "all" and args.name not in names:
        raise UsageError(f"unknown experiment {args.name!r}; known: all, {', '.join(names)}")
    store = ResultsStore(out / "results.csv")
    check_store_experiments(store, names, directory)
    chosen = [e for e in experiments if args.name in ("all", e.name)]
    for e in chosen:
        for gid, reason in e.skipped:
            print(f"{e.name}: skipping {gid}: {reason}", file=sys.stderr)
    if args.scheduler:
        executor = DaskExecutor(args.scheduler, args.timeout)
        where = f"Dask scheduler {args.scheduler}"
    else:
        n_jobs = args.jobs or os.cpu_count() or 1
        executor = LocalExecutor(n_jobs, args.timeout)
        where = f"{n_jobs} local process(es)"
    from zmpbench.machine import machine_id

    notice = measured_elsewhere_notice(store, chosen, out, machine_id())
    if notice:
        print(notice, file=sys.stderr)
    n_jobs_total = len({job for e in chosen for job in e.jobs})
    print(f"{n_jobs_total} runs in {len(chosen)} experiment(s) on {where}", file=sys.stderr)
    try:
        summary = run_campaign(
            chosen,
            store,
            executor,
            timeout_s=args.timeout,
            distributed=bool(args.scheduler),
            rerun=args.rerun,
            command=run_command(args),
            keep=keep_defined(experiments),
        )
    finally:
        if hasattr(executor, "close"):
            executor.close()
    if summary.interrupted:
        print(f"interrupted: {summary.ran} rows kept; run again to resume", file=sys.stderr)
        return summary
    if summary.kept_measured:
        print(
            f"{summary.kept_measured} run(s) skipped here for a missing optional package "
            "kept the row measured earlier",
            file=sys.stderr,
        )
    from zmpbench.report.extracts import write_extracts  # imports matplotlib: not before

    cut = write_extracts(store.latest(), experiments, out)
    print(
        f"trajectory extracts: {cut.written} written, {cut.removed} removed, "
        f"{cut.bytes / 1e3:.0f} kB in {out}/*/extracts",
        file=sys.stderr,
    )
    build(store, out, experiments, out, defined_measurements(experiments))
    print(
        f"{summary.ran} runs done ({summary.failed} failed), {summary.resumed} already in "
        f"{store.path}; total time {time.perf_counter() - t0:.1f} s",
        file=sys.stderr,
    )
    return summary


def report_results(args: argparse.Namespace) -> Path:
    """``zmpbench report``: rebuild REPORT.md and index.html from a results file and the
    extracts next to it, running nothing; returns REPORT.md's path."""
    from zmpbench.experiments import find_experiments_dir
    from zmpbench.results import ResultsStore

    directory = find_experiments_dir(args.experiments)
    if args.results:  # the report goes next to its results unless --out says otherwise
        results_path = Path(args.results)
        out = Path(args.out) if args.out else results_path.parent
    else:
        out = output_folder(args.out, directory, quick=False)
        results_path = out / "results.csv"
    if not results_path.exists():
        raise UsageError(f"no results file at {results_path}; run `zmpbench run all` first")
    check_output_folder(out, "--out" if args.out else "the report folder", args.out)
    names, experiments = load_folder(directory, None)
    store = ResultsStore(results_path)
    if store.read().empty:
        raise UsageError(f"{results_path} has no rows; run `zmpbench run all` first")
    check_store_experiments(store, names, directory)
    _, quick = load_folder(directory, None, quick=True)  # a quick run's rows are defined too
    defined = defined_measurements(experiments) | defined_measurements(quick)
    return build(store, out, experiments, results_path.parent, defined)


def build(
    store: ResultsStore, out: Path, experiments: list, data_dir: Path, defined: set[str]
) -> Path:
    """Build the report of the whole results file ``store`` into ``out``, of the rows of
    the ``defined`` measurements."""
    from zmpbench.report import build_reports

    path = build_reports(store.latest(), out, experiments, data_dir, defined)
    print(f"report: {path}", file=sys.stderr)
    return path
