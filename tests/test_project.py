"""The project's own promises: CI runs the README's test command; run --quick works; no
documented command damages a fresh clone."""

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from tests.doubles import zmpbench_process
from zmpbench.cli import main
from zmpbench.report.header import package_versions

ROOT = Path(__file__).resolve().parent.parent
#: the repository the fresh-clone test clones (default: this checkout's committed HEAD)
CLONE_SOURCE = Path(os.environ.get("ZMPBENCH_CLONE_SOURCE", ROOT))


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, re.S)
    test_command = next(b for b in blocks if "pytest" in b).strip()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_command in ci


def test_ci_installs_every_extra_alone_before_the_test_command():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = extras["optional-dependencies"]
    script = (ROOT / ".ci" / "extras").read_text()
    default = re.search(r"\|\| extras=\(([^)]*)\)", script)
    assert default, "no default list of extras in .ci/extras"
    checked = set(default.group(1).split())
    for extra in set(extras) - {"test"}:
        assert extra in checked, f".ci/extras does not check the extra {extra!r}"
        assert re.search(rf"^smoke_{extra}\(\) {{", script, re.M), f"no smoke_{extra}"
    # `test` brings every other extra, so the test suite runs with all of them
    (inner,) = re.findall(r"^zmpbench\[(.*)\]$", "\n".join(extras["test"]), re.M)
    assert set(inner.split(",")) == set(extras) - {"test"}
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, re.S)
    test_command = next(b for b in blocks if "pytest" in b).strip()
    # the extras first, so that pytest's summary is the last one printed
    assert any(line.startswith(".ci/extras") for line in ci[: ci.index(test_command)])


def test_quick_run_writes_results_and_report_of_its_own(tmp_path):
    code = main(["run", "overview", "--quick", "--out", str(tmp_path), "--jobs", "1"])
    assert code == 0
    quick = tmp_path / "quick"
    results = pd.read_csv(quick / "results.csv")
    assert (results["status"] == "ok").all()
    assert set(results["generator"]) >= {"exact", "kajita-preview", "hong-pzcsa"}
    report = (quick / "REPORT.md").read_text()
    assert "Overview" in report and "![" in report
    assert sorted(p.name for p in tmp_path.iterdir()) == ["quick"]  # nothing else
    # a second run resumes: nothing is recomputed
    assert main(["run", "overview", "--quick", "--out", str(tmp_path), "--jobs", "1"]) == 0
    assert len(pd.read_csv(quick / "results.csv")) == len(results)


def outline(report: str) -> list[str]:
    """The section titles and figure links of a REPORT.md, in order."""
    return re.findall(r"^## .*$|!\[[^\]]*\]\([^)]*\)", report, re.M)


@pytest.mark.benchmark  # `run all --quick` in a clone: minutes; .ci/run runs it
def test_no_documented_command_damages_a_fresh_clone(tmp_path):
    """`run all --quick`, `report`, a run of an experiments folder of your own (and one
    refused) leave every tracked file as committed and add no file git does not ignore."""
    if shutil.which("git") is None or not (CLONE_SOURCE / ".git").exists():
        pytest.skip(f"{CLONE_SOURCE} is not a git checkout")
    clone = tmp_path / "clone"
    subprocess.run(
        ["git", "clone", "--quiet", str(CLONE_SOURCE), str(clone)], check=True, capture_output=True
    )
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path / "config")}  # a machine of its own
    code = subprocess.run(  # the clone's code runs, not the installed checkout's
        [sys.executable, "-c", "import zmpbench; print(zmpbench.__file__)"],
        cwd=clone, env=env, capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert Path(code.strip()).resolve().is_relative_to(clone.resolve())
    before = outline((clone / "reports" / "REPORT.md").read_text())
    assert before, "the committed REPORT.md has no sections"

    def in_clone(*args: str) -> subprocess.CompletedProcess:
        return zmpbench_process(*args, cwd=clone, env=env)

    quick = in_clone("run", "all", "--quick", "--jobs", "2")
    assert quick.returncode == 0, quick.stderr[-3000:]
    assert (clone / "reports" / "quick" / "REPORT.md").exists()
    report = in_clone("report")
    assert report.returncode == 0, report.stderr[-3000:]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "mine.toml").write_text(
        'title = "Mine"\nscenarios = ["straight:ramped"]\n[[runs]]\ngenerator = "exact"\n'
    )
    own = in_clone("run", "all", "--experiments", str(mine), "--jobs", "1")
    assert own.returncode == 0, own.stderr[-3000:]
    assert "## Mine" in (mine / "reports" / "REPORT.md").read_text()
    refused = in_clone("run", "all", "--experiments", str(mine), "--out", "reports")
    assert refused.returncode == 2 and "holds rows of experiments" in refused.stderr

    status = subprocess.run(
        ["git", "status", "--porcelain"], cwd=clone, capture_output=True, text=True, check=True
    ).stdout
    assert outline((clone / "reports" / "REPORT.md").read_text()) == before
    rows = pd.read_csv(clone / "reports" / "results.csv", low_memory=False)
    if set(rows.get("packages", pd.Series(dtype=str)).dropna()) == {package_versions()}:
        assert status == "", status  # the same packages: the same bytes
    else:  # other package versions may draw figures (and tables) otherwise, never lose them
        changed = [line[3:] for line in status.splitlines()]
        assert all(line.startswith(" M ") for line in status.splitlines()), status
        assert all(p.endswith((".png", ".md", ".html")) for p in changed), status


def _imports(path: Path, package_root: Path) -> set[str]:
    """zmpbench modules a module imports at run time (anywhere in it, functions included;
    ``if TYPE_CHECKING:`` blocks are not run and do not count)."""
    import ast

    tree = ast.parse(path.read_text())
    skip = {
        id(node)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
    }
    module = ".".join(path.relative_to(package_root.parent).with_suffix("").parts)
    module = module.removesuffix(".__init__")
    out: set[str] = set()

    def visit(node, skipped: bool) -> None:
        skipped = skipped or id(node) in skip
        if not skipped and isinstance(node, ast.ImportFrom) and node.module:
            base = node.module
            if node.level:  # relative import
                parts = module.split(".")[: -node.level or None]
                base = ".".join([*parts, node.module])
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)
        elif not skipped and isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child, skipped)

    visit(tree, False)
    return {m for m in out if m.startswith("zmpbench")}


def test_no_import_cycle_and_no_oversized_module_in_the_package():
    package = ROOT / "zmpbench"
    files = {
        ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): p
        for p in package.rglob("*.py")
    }
    graph = {
        name: {m for m in _imports(path, package) if m in files and m != name}
        for name, path in files.items()
    }
    # a package's __init__ re-exporting its submodules is not a cycle of the pipeline
    for name in graph:
        graph[name] = {m for m in graph[name] if not name.startswith(m + ".")}
    state: dict[str, int] = {}

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for dep in sorted(graph[name]):
            assert state.get(dep) != 1, "import cycle: " + " -> ".join([*path, name, dep])
            if dep not in state:
                visit(dep, [*path, name])
        state[name] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [])
    sizes = {name: len(p.read_text().splitlines()) for name, p in files.items()}
    assert max(sizes.values()) <= 420, sorted(sizes.items(), key=lambda kv: -kv[1])[:3]
