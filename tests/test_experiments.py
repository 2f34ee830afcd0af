"""Experiment files are data, checked whole before anything runs."""

import subprocess
import sys
from pathlib import Path

import pytest

from zmpbench.cli import main
from zmpbench.errors import ExperimentError
from zmpbench.experiments import experiment_names, load_experiment
from zmpbench.report.sections import SECTIONS
from zmpbench.report.spec import PeerPair, ReportSpec

ROOT = Path(__file__).resolve().parent.parent
GOOD = 'title = "t"\nscenarios = ["straight"]\n[[runs]]\ngenerator = "kajita-preview"\n'


@pytest.mark.parametrize(
    "text, key, problem",
    [
        (
            GOOD.replace("kajita-preview", "kajita-previwe"),
            "runs[0].generator",
            "unknown generator 'kajita-previwe'",
        ),
        (GOOD + "params = { horizon = 3 }\n", "runs[0].params.horizon", "has no such parameter"),
        (GOOD + 'params = { preview_samples = "long" }\n', "runs[0]", "preview_samples must be"),
        (GOOD.replace('["straight"]', '["moonwalk"]'), "scenarios", "unknown scenario"),
        (GOOD.replace('["straight"]', '"straight"'), "scenarios", "must be a list"),
        (
            GOOD + "grid = { preview_samples = 40 }\n",
            "runs[0].grid.preview_samples",
            "non-empty list",
        ),
        (GOOD + "colour = 3\n", "runs[0].colour", "unknown key"),
        ("title = 3\n" + GOOD.split("\n", 1)[1], "title", "must be a str"),
        (GOOD.replace("[[runs]]", "[[runs]\n"), "not valid TOML", ""),
        # the [report] table: checked when the file is loaded
        (GOOD + '[report]\nbuilder = "nosuch"\n', "report.builder", "unknown builder 'nosuch'"),
        (
            GOOD + '[report]\nbuilder = "overview"\nbaseline = "exact"\ncolour = 3\n',
            "report.colour",
            "unknown key for builder 'overview'",
        ),
        (GOOD + '[report]\nsubject = "exact"\n', "report.subject", "unknown key"),
        (GOOD + '[report]\nbuilder = "timing"\n', "report.baseline", "needs this key"),
        (
            GOOD + '[report]\nbuilder = "overview"\nbaseline = "exactt"\n',
            "report.baseline",
            "unknown generator 'exactt'",
        ),
        (
            GOOD + '[report]\nbuilder = "paper"\nsubject = "exact"\nzoom_s = "late"\n',
            "report.zoom_s",
            "must be a number",
        ),
        (
            GOOD + '[report]\nbuilder = "peers"\n[[report.pairs]]\nours = "exact"\n'
            'peer = "mpc"\ntime = "wall"\n',
            "report.pairs[0].time",
            "must be one of",
        ),
        ('report = "overview"\n' + GOOD, "report", "must be a table"),
        # the swing clearance of the whole-body evaluation: with a robot, at least 0
        (GOOD + "swing_clearance_m = 0.02\n", "runs[0].swing_clearance_m", "needs robot"),
        ("swing_clearance_m = 0.02\n" + GOOD, "swing_clearance_m", "needs robot"),
        (
            'robot = "talos"\n' + GOOD + "swing_clearance_m = -0.01\n",
            "runs[0].swing_clearance_m",
            "must be a finite number >= 0",
        ),
        (
            'robot = "talos"\n' + GOOD + 'swing_clearance_m = "high"\n',
            "runs[0].swing_clearance_m",
            "must be a number",
        ),
        (
            'robot = "talos"\nphysics = ["open"]\n' + GOOD + "swing_clearance_m = 0.02\n",
            "runs[0].swing_clearance_m",
            "not taken with physics",
        ),
        # a preview beyond the scenario's last sample: refused before any run
        (
            GOOD + "params = { preview_samples = 1000000000 }\n",
            "runs[0] (kajita-preview",
            "has 2521 samples (12.6 s): a window past its last sample only "
            "repeats that sample; give preview_samples=2520 or less",
        ),
    ],
)
def test_malformed_files_fail_with_file_key_and_problem(tmp_path, capsys, text, key, problem):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ExperimentError) as info:
        load_experiment(path)
    message = str(info.value)
    assert message.startswith("bad.toml: ") and key in message and problem in message
    # through the CLI: exit code 2, one line, and nothing ran
    out = tmp_path / "out"
    assert main(["run", "all", "--experiments", str(tmp_path), "--out", str(out)]) == 2
    assert "bad.toml" in capsys.readouterr().err
    assert not (out / "results.csv").exists()


@pytest.mark.parametrize("name", experiment_names(ROOT / "experiments"))
def test_every_shipped_experiment_loads_in_both_modes(name):
    full = load_experiment(ROOT / "experiments" / f"{name}.toml")
    quick = load_experiment(ROOT / "experiments" / f"{name}.toml", quick=True)
    assert full.jobs and quick.jobs and len(quick.jobs) <= len(full.jobs)


def test_grids_expand_as_cartesian_products(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text(
        'scenarios = ["straight", "turn:stepped"]\n[[runs]]\ngenerator = "mpc"\n'
        "grid = { horizon = [8, 16], constraints = [true, false] }\n"
    )
    exp = load_experiment(path)
    assert len(exp.jobs) == 8
    assert {j.scenario for j in exp.jobs} == {"straight-v1:ramped", "turn-v1:stepped"}
    assert {(j.params["horizon"], j.params["constraints"]) for j in exp.jobs} == {
        (8, True),
        (8, False),
        (16, True),
        (16, False),
    }


def test_report_table_becomes_the_experiments_report_spec(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(
        GOOD + '[report]\nbuilder = "peers"\nsolve_every_tick = ["mpc"]\n'
        '[[report.pairs]]\nours = "exact"\npeer = "kajita-preview"\n'
        'peer_params = { preview_samples = 40 }\ntime = "compute"\n'
    )
    spec = load_experiment(path).report
    assert spec == ReportSpec(
        builder="peers",
        solve_every_tick=("mpc",),
        pairs=(PeerPair("exact", "kajita-preview", "compute", {"preview_samples": 40}),),
    )
    # no [report] table: the default section
    (tmp_path / "d.toml").write_text(GOOD)
    assert load_experiment(tmp_path / "d.toml").report == ReportSpec()


def test_builders_are_known_without_importing_matplotlib():
    code = (
        "import sys; from zmpbench.experiments import load_experiment; "
        f"load_experiment({str(ROOT / 'experiments' / 'paper.toml')!r}); "
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_report_spec_docstring_lists_every_builder_and_its_keys():
    import zmpbench.report.spec

    doc = " ".join(zmpbench.report.spec.__doc__.split())
    for name, section in SECTIONS.items():
        keys = ", ".join([f"{k}*" for k in section.required] + list(section.optional)) or "(none)"
        assert f"{name} {keys}" in doc, name
        for key in section.keys:
            assert f"``{key}``" in doc or f"report.{key}]]``" in doc, key


def test_repeats_reach_every_job_and_quick_runs_once(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text("repeats = 5\n" + GOOD)
    assert {j.repeats for j in load_experiment(path).jobs} == {5}
    assert {j.repeats for j in load_experiment(path, quick=True).jobs} == {1}
    path.write_text("repeats = 0\n" + GOOD)
    with pytest.raises(ExperimentError, match="r.toml: repeats: must be at least 1"):
        load_experiment(path)
    timing = load_experiment(ROOT / "experiments" / "timing.toml")
    assert {j.repeats for j in timing.jobs} == {5}


def test_a_star_run_leaves_out_what_it_excludes_and_only_known_ids(tmp_path):
    path = tmp_path / "x.toml"
    path.write_text(
        'scenarios = ["straight"]\n[[runs]]\ngenerator = "*"\nexclude = ["kajita-preview"]\n'
    )
    generators = {j.generator for j in load_experiment(path).jobs}
    assert "kajita-preview" not in generators and {"exact", "hong-pzcsa"} <= generators
    path.write_text('scenarios = ["straight"]\n[[runs]]\ngenerator = "*"\nexclude = ["nope"]\n')
    with pytest.raises(ExperimentError, match="x.toml: runs\\[0\\].exclude: unknown generator"):
        load_experiment(path)
    path.write_text(
        'scenarios = ["straight"]\n[[runs]]\ngenerator = "exact"\nexclude = ["exact"]\n'
    )
    with pytest.raises(ExperimentError, match="only a generator = '\\*' run excludes"):
        load_experiment(path)


def test_a_period_that_does_not_fit_the_experiments_model_is_a_failed_row(tmp_path):
    """mpc's 0.1 s prediction period on a 3 ms control period: the file loads (the model
    is the file's own choice), the run is a failed row naming the parameter, and nothing
    raises."""
    from zmpbench.bench import evaluate

    path = tmp_path / "odd.toml"
    path.write_text(GOOD.replace("kajita-preview", "mpc") + "[model]\ndt_s = 0.003\n")
    (job,) = load_experiment(path).jobs
    row = evaluate(job)
    assert row["status"] == "failed"
    assert "mpc_dt_s=0.025 is not a whole number of control periods dt_s 0.003" in row["error"]


def test_the_format_page_documents_every_key_and_builder():
    """docs/experiments.md has a row for every key the loader accepts, and every builder
    with exactly the keys it reads (required ones starred)."""
    import dataclasses
    import re

    from zmpbench import experiments
    from zmpbench.model import CartTable

    page = (Path(__file__).resolve().parent.parent / "docs" / "experiments.md").read_text()
    documented = set(re.findall(r"^\| `\[*([\w.]+)\]*` \|", page, re.M))
    keys = (
        experiments._TOP_KEYS
        | experiments._RUN_KEYS
        | experiments._QUICK_KEYS
        | {f.name for f in dataclasses.fields(CartTable)}
        | {"com_height_scale", "builder", "report.pairs"}
        | {key for section in SECTIONS.values() for key in section.keys if key != "pairs"}
    )
    assert keys - documented == set()
    builders = page[page.index("## `[report]`") :]  # a builder may share a key's name
    for name, section in SECTIONS.items():
        row = re.search(rf"^\| `{re.escape(name)}` \| (.*) \|$", builders, re.M)
        assert row, f"builder {name} is not documented"
        listed = re.findall(r"`(\w+)`(\*?)", row.group(1))
        assert {k for k, _ in listed} == set(section.keys), name
        assert {k for k, star in listed if star} == set(section.required), name


def test_rows_at_two_swing_clearances_are_two_rows(tmp_path):
    from zmpbench.bench import base_row
    from zmpbench.robots.swing import CLEARANCE_M

    path = tmp_path / "clear.toml"
    runs = [
        "",
        f"swing_clearance_m = {CLEARANCE_M!r}\n",  # the default, written out
        "swing_clearance_m = 0.0\n",
        "swing_clearance_m = 0.1\n",
    ]
    path.write_text(
        'title = "t"\nscenarios = ["straight"]\nrobot = "talos"\n'
        + "".join(f'[[runs]]\ngenerator = "exact"\n{r}' for r in runs)
    )
    jobs = load_experiment(path).jobs
    expected = pytest.approx([CLEARANCE_M, CLEARANCE_M, 0.0, 0.1], abs=1e-15)
    assert [j.swing_clearance_m for j in jobs] == expected
    keys = [j.key for j in jobs]
    assert keys[0] == keys[1]  # the default written out is the default's row
    assert len(set(keys)) == 3
    rows = [base_row(j) for j in jobs]
    assert [r["run_key"] for r in rows] == keys
    assert [r["swing_clearance_m"] for r in rows] == expected
    # the default clearance keeps the key rows had before the setting existed
    assert "@swing_clearance_m" not in keys[0] and "@swing_clearance_m" in keys[2]
