"""Reports: rebuilt from the results alone, escaped, and shown by a real browser."""

import os
import re
import shutil
import subprocess

import pytest

from zmpbench.bench import Job, evaluate
from zmpbench.cli import main
from zmpbench.report import build_reports
from zmpbench.results import row_values, to_frame, write_results


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("reports")
    assert main(["run", "overview", "--quick", "--out", str(out), "--jobs", "2"]) == 0
    return out


def test_report_rebuilds_from_the_results_file_alone(quick_report, tmp_path):
    results = quick_report / "results-quick.csv"
    for name in ("REPORT.md", "index.html"):
        (quick_report / name).unlink()
    assert main(["report", "--results", str(results), "--out", str(quick_report)]) == 0
    report = (quick_report / "REPORT.md").read_text()
    assert report.index("## Overview") < report.index("![")  # section before its figures
    assert "commit `" in report and "CPU:" in report and "total time" in report
    html = (quick_report / "index.html").read_text()
    # self-contained: every image is embedded
    sources = re.findall(r"<img src='([^']*)'", html)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources)


def test_user_supplied_names_are_escaped(tmp_path):
    row = evaluate(Job("x", "straight-v1:ramped", "kajita-preview", {"preview_samples": 40}))
    row["generator"] = "<script>alert('gen')</script>"
    frame = to_frame([row_values(row)])
    write_results(tmp_path / "results.csv", frame)
    build_reports(
        frame,
        tmp_path,
        [("x", "Title <img src=x onerror=alert(1)>", "A <b>description</b>", 1, "default")],
    )
    html = (tmp_path / "index.html").read_text()
    assert "<script>alert" not in html and "&lt;script&gt;alert" in html
    assert "<img src=x" not in html and "&lt;img src=x" in html
    assert "<b>description</b>" not in html


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_html_report_loads_in_a_headless_browser(quick_report, tmp_path):
    browser = chromium()
    if browser is None:
        if os.environ.get("ZMPBENCH_REQUIRE_BROWSER"):
            pytest.fail("chromium is required here (ZMPBENCH_REQUIRE_BROWSER is set)")
        pytest.skip("chromium is not installed")
    page = (quick_report / "index.html").resolve().as_uri()
    proc = subprocess.run(
        [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=10000",
            "--dump-dom",
            page,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    body = re.search(r"<body[^>]*>", proc.stdout)
    assert body, proc.stderr[-2000:]
    figures = re.search(r'data-figures="(\d+)"', body.group(0))
    shown = re.search(r'data-figures-shown="(\d+)"', body.group(0))
    assert figures and shown, "the page's load handler did not run"
    assert int(figures.group(1)) > 0 and figures.group(1) == shown.group(1)
    console = [line for line in proc.stderr.splitlines() if "CONSOLE" in line]
    assert not [line for line in console if "Uncaught" in line or "Error" in line], console
    assert "Overview" in proc.stdout and "<table" in proc.stdout
