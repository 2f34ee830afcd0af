"""Reports built from the results file alone (and saved trajectories for trajectory plots).

``build_reports`` writes ``REPORT.md`` with a header (version, commit, machine, packages)
and one section per experiment, in the order the experiment files give. Each experiment
names a builder registered here with :func:`builder`.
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

BuilderFn = Callable[[pd.DataFrame, "SectionContext"], str]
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

    def link(self, filename: str, caption: str) -> str:
        return f"![{caption}]({self.name}/{filename})\n\n*{caption}*\n"

    def trajectory_path(self, filename: str) -> Path:
        return self.out_dir / "trajectories" / filename


RUN_INFO = "run_info.json"
PACKAGES = ("numpy", "scipy", "pandas", "matplotlib", "casadi", "osqp", "qpsolvers")


def machine_header(reports_dir: Path) -> str:
    """Version, commit, date, CPU, Python, package versions and the last run's wall time."""
    info = {}
    run_info = reports_dir / RUN_INFO
    if run_info.exists():
        info = json.loads(run_info.read_text())
    lines = [
        f"- zmpbench {__version__}, commit `{info.get('commit') or git_commit()}`",
        f"- results produced {info.get('date', 'unknown date')}; report built "
        f"{datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}",
        f"- CPU: {info.get('cpu') or cpu_name()} ({info.get('cores', '?')} cores), "
        f"Python {info.get('python', platform.python_version())}",
        "- packages: "
        + ", ".join(f"{k} {v}" for k, v in (info.get("packages") or package_versions()).items()),
    ]
    if "wall_s" in info:
        lines.append(
            f"- last run: `{info.get('command', 'run')}`, {info['wall_s']:.1f} s wall time, "
            f"{info.get('ran', '?')} runs ({info.get('failed', '?')} failed, "
            f"{info.get('skipped', 0)} resumed from earlier results)"
        )
    return "\n".join(lines)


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


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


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
    """Write REPORT.md from a results table.

    experiments : (name, title, description, order, builder) of every known experiment;
    those without rows in ``results`` are left out.
    """
    from zmpbench.report import sections  # noqa: F401  (registers the builders)

    reports_dir.mkdir(parents=True, exist_ok=True)
    parts = ["# zmpbench report", "", machine_header(reports_dir), ""]
    failures = results[results["status"] != "ok"]
    if len(failures):
        parts += [f"**{len(failures)} run(s) failed**; their errors are in the last section.", ""]
    for name, title, description, _, builder_name in sorted(experiments, key=lambda e: e[3]):
        rows = results[results["experiment"] == name]
        if rows.empty:
            continue
        ctx = SectionContext(name, title, description, reports_dir)
        func = BUILDERS.get(builder_name, BUILDERS["default"])
        parts += [f"## {title}", "", description.strip(), "", func(rows, ctx).strip(), ""]
    if len(failures):
        table = failures[["experiment", "scenario", "generator", "params", "error"]]
        parts += [
            "## Failed runs",
            "",
            "Runs that failed, with their errors.",
            "",
            table.to_markdown(index=False),
            "",
        ]
    path = reports_dir / "REPORT.md"
    path.write_text("\n".join(parts))
    return path
