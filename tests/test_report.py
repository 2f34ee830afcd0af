"""Reports: rebuilt from the committed results and extracts alone, byte for byte; where
each command writes; escaped; shown by a real browser."""

import ast
import json
import os
import re
import shutil
import subprocess
import tomllib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

import zmpbench.report
from zmpbench.bench import Job, evaluate
from zmpbench.cli import main
from zmpbench.experiments import experiment_names, load_experiment
from zmpbench.report import build_reports
from zmpbench.report.sections import SECTIONS, load_builder
from zmpbench.report.sections.paper import identity_table, zoom_centre_s
from zmpbench.report.sections.peers import peer_label, time_name
from zmpbench.report.spec import PeerPair, ReportSpec
from zmpbench.results import ResultsStore, row_values, to_frame

ROOT = Path(__file__).resolve().parent.parent
REPORT_DIR = Path(zmpbench.report.__file__).parent


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    """OUT/quick/ of `run overview --quick --out OUT`."""
    out = tmp_path_factory.mktemp("reports")
    assert main(["run", "overview", "--quick", "--out", str(out), "--jobs", "2"]) == 0
    assert not (out / "REPORT.md").exists() and not (out / "results.csv").exists()
    return out / "quick"


def files_of(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` but whole saved trajectories and locks, by relative path."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and "trajectories" not in p.parts and p.suffix != ".lock"
    }


def committed_copy(folder: Path, dest: Path) -> Path:
    """What a fresh clone holds of an output folder: no whole trajectories, no lock."""
    for name, data in files_of(folder).items():
        (dest / name).parent.mkdir(parents=True, exist_ok=True)
        (dest / name).write_bytes(data)
    return dest


def test_report_rebuilds_the_run_s_report_byte_for_byte_from_committed_files(
    quick_report, tmp_path
):
    clone = committed_copy(quick_report, tmp_path / "clone")
    for name in ("REPORT.md", "index.html"):
        (clone / name).unlink()
    for figure in clone.rglob("*.png"):
        figure.unlink()
    assert main(["report", "--results", str(clone / "results.csv")]) == 0
    assert files_of(clone) == files_of(quick_report)  # every file, figures included
    report = (clone / "REPORT.md").read_text()
    assert report.index("## Overview") < report.index("![")  # section before its figures
    assert "results produced " in report and "machines: " in report
    assert "Provenance: " in report and "by `zmpbench run overview --quick --jobs 2`" in report
    html = (clone / "index.html").read_text()
    # self-contained: every image is embedded
    sources = re.findall(r"<img src='([^']*)'", html)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources)


def test_a_resumed_run_restamps_nothing_and_another_experiment_keeps_every_section(
    quick_report, tmp_path
):
    out = tmp_path / "out"
    committed_copy(quick_report, out / "quick")
    before = files_of(out / "quick")
    assert main(["run", "overview", "--quick", "--out", str(out), "--jobs", "1"]) == 0
    assert files_of(out / "quick") == before  # every row resumed: not a byte changes
    assert main(["run", "robustness", "--quick", "--out", str(out), "--jobs", "1"]) == 0
    after = files_of(out / "quick")
    report = after.pop("REPORT.md").decode()
    assert "## Overview" in report and "## Robustness" in report
    figures = {n: b for n, b in before.items() if n.endswith(".png")}
    assert figures and all(after[n] == b for n, b in figures.items())


def write_own_experiment(directory: Path) -> Path:
    directory.mkdir(parents=True)
    (directory / "mine.toml").write_text(
        'title = "Mine"\nscenarios = ["straight:ramped"]\n[[runs]]\ngenerator = "exact"\n'
    )
    return directory


def test_an_experiments_folder_of_your_own_never_writes_into_another_report(
    quick_report, tmp_path, capsys
):
    mine = write_own_experiment(tmp_path / "mine")
    assert main(["run", "mine", "--experiments", str(mine), "--jobs", "1"]) == 0
    report = (mine / "reports" / "REPORT.md").read_text()
    assert "## Mine" in report and "## Overview" not in report
    # into a results file that holds other experiments' rows: refused, nothing written
    before = files_of(quick_report)
    capsys.readouterr()
    for command in ("run", "report"):
        args = [command, *(["mine"] if command == "run" else [])]
        args += ["--experiments", str(mine), "--out", str(quick_report)]
        assert main(args) == 2
        err = capsys.readouterr().err
        assert "holds rows of experiments" in err and "overview" in err
        assert len(err.strip().splitlines()) == 1
    assert files_of(quick_report) == before


def test_user_supplied_names_are_escaped(tmp_path):
    row = evaluate(Job("x", "straight-v1:ramped", "kajita-preview", {"preview_samples": 40}))
    row["generator"] = "<script>alert('gen')</script>"
    frame = to_frame([row_values(row)])
    experiment = SimpleNamespace(
        name="x",
        title="Title <img src=x onerror=alert(1)>",
        description="A <b>description</b>",
        order=1,
        report=ReportSpec(),
    )
    build_reports(frame, tmp_path, [experiment])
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


@pytest.mark.parametrize("name", list(SECTIONS))
def test_every_listed_builder_has_a_build_function(name):
    assert callable(load_builder(name))


def generator_ids_in_experiment_files() -> set[str]:
    ids = set()
    for name in experiment_names(ROOT / "experiments"):
        path = ROOT / "experiments" / f"{name}.toml"
        ids |= {run["generator"] for run in tomllib.loads(path.read_text())["runs"]}
        ids |= {gid for _, gid in load_experiment(path).report.generator_ids()}
    return ids - {"*"}


def test_no_generator_id_appears_in_report_code():
    """Which generators a section compares is the experiment file's to say."""
    ids = generator_ids_in_experiment_files()
    assert {"exact", "hong-pzcsa", "drake-zmp"} <= ids
    for path in REPORT_DIR.rglob("*.py"):
        tree = ast.parse(path.read_text())
        strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)}
        named = {s for s in strings if isinstance(s, str)} & ids
        if path == REPORT_DIR / "sections" / "__init__.py":
            named -= set(SECTIONS) | {s.module for s in SECTIONS.values()}  # section names
        assert not named, f"{path.name} names generators {sorted(named)}"


def test_the_zoom_is_centred_where_the_walk_holds_it():
    assert zoom_centre_s(500.0, 350.0) == 350.0
    assert zoom_centre_s(12.9, 350.0) == 9  # the walk is shorter: 70 % of it
    assert zoom_centre_s(12.9, None) == 9


def test_the_identity_table_measures_the_pzcsa_error_against_its_prediction():
    m, z_u, k = 4, 1.5, 3
    zref = np.column_stack([np.linspace(0.0, 1.0, 12), np.linspace(0.0, -0.5, 12)])
    claimed = zref - z_u**-m * (zref[np.minimum(np.arange(12) + m, 11)] - zref[0])
    pz = {
        "zmp_ref": zref,
        "zmp_claimed": claimed,
        "meta": {"params": {"m": m}, "extras": {"z_u": z_u}},
    }
    table = identity_table(pz, k)
    assert table["axis"].tolist() == ["x", "y"]
    assert np.abs(table["difference [m]"]).max() < 1e-15
    assert table["p_r - p_d measured [m]"].to_numpy() == pytest.approx(z_u**-m * zref[k + m])


def test_peer_labels_and_time_names_are_computed_from_the_rows():
    window = pd.DataFrame({"preview_s": [1.6], "preview_samples": [320], "n_samples": [2521]})
    pair = PeerPair("ours", "peer", "compute", {"r": 1e-6, "preview_samples": 320})
    assert peer_label(pair, window) == "peer (r = 1e-6, 1.6 s window)"
    assert peer_label(PeerPair("ours", "peer", "solve"), window) == "peer"
    ours = window.assign(generator="ours")
    whole = ours.assign(preview_samples=2520)
    assert time_name(pair, whole, window) == "whole-plan compute"
    assert time_name(pair, ours, window) == "whole-walk compute"
    solve = PeerPair("ours", "peer", "solve")
    assert time_name(solve, ours, window) == "time per QP solve (equal horizon)"
    assert time_name(solve, ours.assign(preview_s=0.8), window) == (
        "time per QP solve (horizons 0.8, 1.6 s)"
    )


def test_rows_no_experiment_file_defines_are_not_reported_and_a_run_drops_them(
    quick_report, tmp_path
):
    out = tmp_path / "out"
    committed_copy(quick_report, out / "quick")
    store = ResultsStore(out / "quick" / "results.csv")
    rows = store.read()
    stale = rows.iloc[[0]].assign(
        params='{"preview_samples": 7}',
        run_key=json.dumps(["overview", "straight-v1:ramped", "x", "{}", "0.0.1"]),
        measured_at="2000-01-01 00:00:00 UTC",
    )
    store.write(pd.concat([rows, stale], ignore_index=True))
    assert main(["report", "--results", str(store.path)]) == 0
    report = (out / "quick" / "REPORT.md").read_text()
    assert "1 row(s) of the results file are not reported" in report
    assert "2000-01-01" not in report and f"- {len(rows)} runs (" in report
    assert main(["run", "overview", "--quick", "--out", str(out), "--jobs", "1"]) == 0
    assert len(store.read()) == len(rows)  # every row resumed, the stale one dropped
    assert "not reported" not in (out / "quick" / "REPORT.md").read_text()


def test_a_log_figure_does_not_depend_on_the_last_bits_of_its_values(tmp_path):
    """The same results draw the same bytes on any CPU: log10, whose last bits depend on
    the CPU (numpy's AVX-512 kernel or the C library's), is rounded before Agg draws.
    The committed preview sweep is the case seen: a near-straight line on a log axis
    (an error that falls geometrically), where Agg's joins turn a last-bit change of
    one value into other pixels."""
    from zmpbench.report import plots
    from zmpbench.report.construction import measured_only
    from zmpbench.report.sections.preview_sweep import PANELS

    rows = pd.read_csv(ROOT / "reports" / "results.csv", low_memory=False)
    sweep = rows[(rows["experiment"] == "preview-sweep") & (rows["status"] == "ok")]
    sweep = sweep[sweep["scenario"] == sweep["scenario"].iloc[0]]
    frame, _ = measured_only(sweep, [column for column, _ in PANELS])
    frame = frame[["generator", "preview_s", *(c for c, _ in PANELS)]].reset_index(drop=True)

    def drawn(values: pd.DataFrame, name: str) -> bytes:
        plots.error_against(values, "preview_s", PANELS, tmp_path / name, "t", "preview [s]")
        return (tmp_path / name).read_bytes()

    moved = frame.copy()
    for column, _ in PANELS:  # two ulps, what two CPUs' log10 may differ by
        moved[column] *= 1.0 + 2.0 * np.finfo(float).eps
    assert not moved.equals(frame)
    assert drawn(moved, "moved.png") == drawn(frame, "committed.png")


def test_sections_built_by_forked_workers_are_those_built_in_process(
    quick_report, tmp_path, monkeypatch
):
    """build_sections forks one worker per core; on one core it builds in process: the
    same blocks and the same figure bytes either way."""
    from zmpbench.report import build_sections
    from zmpbench.report.context import SectionContext

    experiment = load_experiment(ROOT / "experiments" / "overview.toml", quick=True)
    rows = ResultsStore(quick_report / "results.csv").latest()

    def tasks(folder: Path) -> list:
        contexts = [
            SectionContext("overview", experiment.title, "", folder / part, quick_report, rows)
            for part in ("a", "b")
        ]
        return [(experiment, rows, ctx) for ctx in contexts]

    built = {}
    for cores in ({0}, {0, 1}):
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid, cores=cores: cores, raising=False)
        built[len(cores)] = build_sections(tasks(tmp_path / str(len(cores))))
    assert [[type(b) for b in s] for s in built[1]] == [[type(b) for b in s] for s in built[2]]
    assert files_of(tmp_path / "1") == files_of(tmp_path / "2") != {}
