"""Reports built from the results file and the trajectory extracts next to it, nothing else.

``build_reports`` writes ``REPORT.md`` and a self-contained ``index.html`` (figures
embedded) with a header and one section per experiment, in the order the experiment files
give. Each experiment's ``[report]`` table (:class:`zmpbench.report.spec.ReportSpec`)
names its builder, one module of :mod:`zmpbench.report.sections`, and what it compares;
builders compute their tables with :mod:`zmpbench.report.tables`, draw with
:mod:`zmpbench.report.plots` and return blocks (:mod:`zmpbench.report.blocks`) that both
files render. The header and each section's provenance line (machine, command, zmpbench
version, time span) are read from the rows (:mod:`zmpbench.report.header`), and saved
trajectories from their committed extracts (:mod:`zmpbench.report.extracts`): the same
results folder gives the same report, byte for byte, wherever and whenever it is built.

Importing this package does not import matplotlib; building a report does.
"""

from __future__ import annotations

import json
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from zmpbench.report.header import header_lines, provenance
from zmpbench.report.spec import ReportedExperiment

if TYPE_CHECKING:
    from zmpbench.report.blocks import Block

__all__ = ["ReportedExperiment", "build_reports", "measurement", "rows_used"]


def measurement(run_key: object) -> str | None:
    """What a run key measures apart from the zmpbench version that measured it: its
    experiment, scenario, generator and parameters (a robot and a design model included,
    as :attr:`zmpbench.bench.Job.key` writes them). None for a key that is not one."""
    try:
        return json.dumps(json.loads(str(run_key))[:-1])
    except (json.JSONDecodeError, TypeError):
        return None


def rows_used(results: pd.DataFrame, defined: Collection[str] | None = None) -> pd.DataFrame:
    """The rows a report uses: of each measurement (:func:`measurement`), the newest row
    by ``measured_at``, whatever zmpbench version made it; with ``defined`` (measurements
    of the jobs the experiment files define now), only those."""
    if results.empty:
        return results
    order = results["measured_at"].fillna("").astype(str).argsort(kind="stable")
    ordered = results.iloc[order]
    what = ordered["run_key"].map(measurement)
    newest = ordered[~what.duplicated(keep="last")]
    if defined is not None:
        newest = newest[what[newest.index].isin(set(defined))]
    return results.loc[sorted(newest.index)]


def build_reports(
    results: pd.DataFrame,
    reports_dir: Path,
    experiments: Sequence[ReportedExperiment],
    data_dir: Path | None = None,
    defined: Collection[str] | None = None,
) -> Path:
    """Write REPORT.md and index.html from a results table; return REPORT.md's path.

    results : the results rows (:func:`rows_used` picks those the report uses).
    experiments : every known experiment, in any order (sections follow ``order``);
        those without rows in ``results`` are left out.
    data_dir : the folder of the results file, where the trajectory extracts are
        (default ``reports_dir``).
    defined : the measurements (:func:`measurement`) of the jobs the experiment files
        define; rows of other measurements, like rows of experiments not in
        ``experiments``, are counted in a note and not reported (default: every row of
        a known experiment is).
    """
    from zmpbench.report.blocks import Table, Text, anchor, inline_html, to_html, to_markdown
    from zmpbench.report.context import SectionContext
    from zmpbench.report.sections.findings import findings_section

    reports_dir.mkdir(parents=True, exist_ok=True)
    newest = rows_used(results)
    used = newest[newest["experiment"].isin({e.name for e in experiments})]
    used = rows_used(used, defined) if defined is not None else used
    unknown = newest.drop(index=used.index)
    results = used
    header = header_lines(results)
    failures = results[results["status"] == "failed"]
    skipped = results[results["status"] == "skipped"]
    notes: list[Block] = []
    if len(failures):
        notes.append(
            Text(f"**{len(failures)} run(s) failed**; their errors are in the last section.")
        )
    if len(skipped):
        notes.append(
            Text(
                f"{len(skipped)} run(s) were skipped for a missing optional package; "
                "they are listed in the last section."
            )
        )
    if len(unknown):
        names = ", ".join(f"`{n}`" for n in sorted(set(unknown["experiment"])))
        notes.append(
            Text(
                f"{len(unknown)} row(s) of the results file are not reported: the experiment "
                f"files no longer define their runs (experiments {names})."
            )
        )
    findings = findings_section(results, experiments)
    sections_out: list[tuple[str, list[Block]]] = [("Findings", findings)] if findings else []
    tasks = []
    for experiment in sorted(experiments, key=lambda e: e.order):
        rows = results[results["experiment"] == experiment.name]
        if rows.empty:
            continue
        ctx = SectionContext(
            experiment.name,
            experiment.title,
            experiment.description,
            reports_dir,
            data_dir,
            results,
        )
        tasks.append((experiment, rows, ctx))
    for (experiment, rows, _), built in zip(tasks, build_sections(tasks), strict=True):
        blocks: list[Block] = [
            Text(" ".join(experiment.description.split())),
            Text(provenance(rows)),
        ]
        sections_out.append((experiment.title, blocks + built))
    if len(failures) or len(skipped):
        table = pd.concat([failures, skipped])[
            ["experiment", "scenario", "generator", "params", "status", "error"]
        ]
        sections_out.append(
            ("Failed and skipped runs", [Table("Runs that did not complete, with why.", table)])
        )

    sections_out = [(title, with_legends(blocks)) for title, blocks in sections_out]
    md = ["# zmpbench report", "", *[f"- {line}" for line in header], "", to_markdown(notes)]
    for title, blocks in sections_out:
        md += [f"## {title}", "", to_markdown(blocks)]
    (reports_dir / "REPORT.md").write_text("\n".join(md).rstrip() + "\n")

    body = [
        "<h1>zmpbench report</h1>",
        "<ul class='header'>",
        *[f"<li>{inline_html(line)}</li>" for line in header],
        "</ul>",
        to_html(notes, reports_dir),
    ]
    toc = "".join(
        f"<li><a href='#s{i}'>{inline_html(t)}</a></li>" for i, (t, _) in enumerate(sections_out)
    )
    body.append(f"<nav><ol>{toc}</ol></nav>")
    for i, (title, blocks) in enumerate(sections_out):
        body += [
            f"<section id='s{i}'><h2 id='{anchor(title)}'>{inline_html(title)}</h2>",
            to_html(blocks, reports_dir),
            "</section>",
        ]
    (reports_dir / "index.html").write_text(HTML_PAGE.replace("{body}", "\n".join(body)))
    return reports_dir / "REPORT.md"


#: the sections being built by :func:`build_sections`, read by its forked workers
_TASKS: list = []


def _build_section(index: int) -> list[Block]:
    from zmpbench.report.sections import load_builder

    experiment, rows, ctx = _TASKS[index]
    return load_builder(experiment.report.builder)(rows, ctx, experiment.report)


def build_sections(tasks: list) -> list[list[Block]]:
    """Each (experiment, rows, context)'s section blocks, built by its builder; most of
    the time is drawing figures, so the sections are built by forked workers, one per
    core the process may use (at most 4), where the platform forks; in order either way.
    A builder's exception is raised here as it would be in-process."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    workers = min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)
    _TASKS[:] = tasks  # forked workers inherit them: nothing large is pickled
    try:
        if workers < 2 or len(tasks) < 2 or "fork" not in multiprocessing.get_all_start_methods():
            return [_build_section(i) for i in range(len(tasks))]
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            return list(pool.map(_build_section, range(len(tasks))))
    finally:
        _TASKS.clear()


def with_legends(blocks: Sequence[Block]) -> list[Block]:
    """``blocks`` with the title of every table that shows a zero by construction ended by
    the sentence saying what its labels mean
    (:func:`zmpbench.report.construction.legend`)."""
    from dataclasses import replace

    from zmpbench.report.blocks import Table
    from zmpbench.report.construction import legend

    out: list[Block] = []
    for block in blocks:
        if isinstance(block, Table):
            note = legend(block.frame.to_numpy().ravel())
            if note:
                block = replace(block, title=f"{block.title} {note}")
        out.append(block)
    return out


HTML_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>zmpbench report</title>
<style>
body { font-family: system-ui, sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.45; }
h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 2em; }
table.results { border-collapse: collapse; font-size: 0.85em; margin: .5em 0 1.5em; }
table.results th, table.results td { border: 1px solid #ddd; padding: .25em .5em;
                                     text-align: right; }
table.results th { background: #f4f4f4; }
table.results td:first-child { text-align: left; }
.table-title { font-weight: 600; margin-bottom: .2em; }
figure { margin: 1em 0; } figure img { max-width: 100%; }
figcaption { font-style: italic; color: #555; }
code { background: #f4f4f4; padding: 0 .2em; }
</style>
</head>
<body>
{body}
<script>
// marks on the page whether every embedded figure decoded (read by the project's test)
window.addEventListener("load", function () {
  var images = Array.prototype.slice.call(document.images);
  var shown = images.filter(function (im) { return im.complete && im.naturalWidth > 0; });
  document.body.setAttribute("data-figures", String(images.length));
  document.body.setAttribute("data-figures-shown", String(shown.length));
});
</script>
</body>
</html>
"""
