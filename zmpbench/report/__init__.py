"""Reports built from the results file alone (and saved trajectories for trajectory plots).

``build_reports`` writes ``REPORT.md`` and a self-contained ``index.html`` (figures
embedded) with a header (version, commit, machine, packages, run time) and one section
per experiment, in the order the experiment files give. Each experiment names a builder
registered here with :func:`builder`; builders return blocks (:mod:`zmpbench.report.blocks`)
that both files render.
"""

from __future__ import annotations

import json
import platform
import subprocess
from collections.abc import Callable
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import pandas as pd

from zmpbench import __version__
from zmpbench.machine import cpu_name

BuilderFn = Callable[[pd.DataFrame, "SectionContext"], list]
BUILDERS: dict[str, BuilderFn] = {}


def builder(name: str) -> Callable[[BuilderFn], BuilderFn]:
    def decorator(func: BuilderFn) -> BuilderFn:
        BUILDERS[name] = func
        return func

    return decorator


class SectionContext:
    """Where a section writes its figures and how it links them from REPORT.md."""

    def __init__(self, name: str, title: str, description: str, reports_dir: Path) -> None:
        self.name = name
        self.title = title
        self.description = description
        self.reports_dir = reports_dir
        self.out_dir = reports_dir / name
        self.out_dir.mkdir(parents=True, exist_ok=True)

    def figure_path(self, filename: str) -> Path:
        return self.out_dir / filename

    def figure(self, filename: str, caption: str):
        from zmpbench.report.blocks import Figure

        return Figure(f"{self.name}/{filename}", caption)

    def trajectory_path(self, filename: str) -> Path:
        return self.out_dir / "trajectories" / filename


RUN_INFO = "run_info.json"
PACKAGES = ("numpy", "scipy", "pandas", "matplotlib", "casadi", "osqp", "qpsolvers")


def machine_header(reports_dir: Path) -> list[str]:
    """Version, commit, date, CPU, Python, package versions and the last run's wall time."""
    info = {}
    run_info_path = reports_dir / RUN_INFO
    if run_info_path.exists():
        info = json.loads(run_info_path.read_text())
    packages = info.get("packages") or package_versions()
    lines = [
        f"zmpbench {__version__}, commit `{info.get('commit') or git_commit()}`",
        f"results produced {info.get('date', 'at an unknown date')}; report built "
        f"{datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}",
        f"CPU: {info.get('cpu') or cpu_name()} ({info.get('cores', '?')} cores), "
        f"Python {info.get('python', platform.python_version())}",
        "packages: " + ", ".join(f"{k} {v}" for k, v in packages.items()),
    ]
    if "wall_s" in info:
        lines.append(
            f"last run: `{info.get('command', 'run')}`, total time {info['wall_s']:.1f} s, "
            f"{info.get('ran', '?')} runs ({info.get('failed', '?')} failed, "
            f"{info.get('skipped', 0)} resumed from earlier results)"
        )
    return lines


def run_info(command: str, wall_s: float, ran: int, failed: int, skipped: int) -> dict:
    import os

    return {
        "command": command,
        "wall_s": wall_s,
        "ran": ran,
        "failed": failed,
        "skipped": skipped,
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "commit": git_commit(),
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "packages": package_versions(),
    }


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def package_versions() -> dict[str, str]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def build_reports(
    results: pd.DataFrame, reports_dir: Path, experiments: list[tuple[str, str, str, int, str]]
) -> Path:
    """Write REPORT.md and index.html from a results table.

    experiments : (name, title, description, order, builder) of every known experiment;
    those without rows in ``results`` are left out.
    """
    from zmpbench.report import sections  # noqa: F401  (registers the builders)
    from zmpbench.report.blocks import Table, Text, to_html, to_markdown

    reports_dir.mkdir(parents=True, exist_ok=True)
    header = machine_header(reports_dir)
    failures = results[results["status"] == "failed"]
    skipped = results[results["status"] == "skipped"]
    notes = []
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
    sections_out: list[tuple[str, list]] = []
    for name, title, description, _, builder_name in sorted(experiments, key=lambda e: e[3]):
        rows = results[results["experiment"] == name]
        if rows.empty:
            continue
        ctx = SectionContext(name, title, description, reports_dir)
        blocks = [Text(" ".join(description.split()))]
        blocks += BUILDERS.get(builder_name, BUILDERS["default"])(rows, ctx)
        sections_out.append((title, blocks))
    if len(failures) or len(skipped):
        table = pd.concat([failures, skipped])[
            ["experiment", "scenario", "generator", "params", "status", "error"]
        ]
        sections_out.append(
            ("Failed and skipped runs", [Table("Runs that did not complete, with why.", table)])
        )

    md = ["# zmpbench report", "", *[f"- {line}" for line in header], "", to_markdown(notes)]
    for title, blocks in sections_out:
        md += [f"## {title}", "", to_markdown(blocks)]
    (reports_dir / "REPORT.md").write_text("\n".join(md).rstrip() + "\n")

    from zmpbench.report.blocks import inline_html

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
            f"<section id='s{i}'><h2>{inline_html(title)}</h2>",
            to_html(blocks, reports_dir),
            "</section>",
        ]
    (reports_dir / "index.html").write_text(HTML_PAGE.replace("{body}", "\n".join(body)))
    return reports_dir / "REPORT.md"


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
