"""The project's own promises: CI runs the README's test command; run --quick works."""

import re
from pathlib import Path

import pandas as pd

from zmpbench.cli import main

ROOT = Path(__file__).resolve().parent.parent


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, re.S)
    test_command = next(b for b in blocks if "pytest" in b).strip()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_command in ci


def test_quick_run_writes_results_and_report(tmp_path):
    code = main(["run", "overview", "--quick", "--out", str(tmp_path), "--jobs", "1"])
    assert code == 0
    results = pd.read_csv(tmp_path / "results-quick.csv")
    assert (results["status"] == "ok").all()
    assert set(results["generator"]) >= {"exact", "kajita-preview", "hong-pzcsa"}
    report = (tmp_path / "REPORT.md").read_text()
    assert "Overview" in report and "![" in report
    # a second run resumes: nothing is recomputed
    assert main(["run", "overview", "--quick", "--out", str(tmp_path), "--jobs", "1"]) == 0
    assert len(pd.read_csv(tmp_path / "results-quick.csv")) == len(results)
