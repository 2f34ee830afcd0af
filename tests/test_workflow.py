"""What ``run`` says before it starts: rows measured on another machine are measured again."""

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd

from zmpbench.results import ResultsStore

ROOT = Path(__file__).resolve().parent.parent
NOTICE = "measured on another machine"


def run_as(
    machine_home: Path, experiments: Path, out: Path, name: str = "all"
) -> subprocess.CompletedProcess:
    """``run NAME`` with the machine file under ``machine_home`` (a machine of its own)."""
    env = {**os.environ, "XDG_CONFIG_HOME": str(machine_home)}
    return subprocess.run(
        [sys.executable, "-m", "zmpbench", "run", name, "--experiments", str(experiments),
         "--out", str(out), "--jobs", "1"],
        cwd=ROOT, capture_output=True, text=True, env=env, stdin=subprocess.DEVNULL,
    )  # fmt: skip


def test_a_run_on_another_machine_says_first_that_it_replaces_the_rows(tmp_path):
    experiments = tmp_path / "experiments"
    experiments.mkdir()
    (experiments / "tiny.toml").write_text(
        'title = "tiny"\nscenarios = ["straight:ramped", "straight:stepped"]\n'
        '[[runs]]\ngenerator = "exact"\n'
    )
    out = tmp_path / "out"
    first = run_as(tmp_path / "machine-a", experiments, out)
    assert first.returncode == 0, first.stderr
    assert NOTICE not in first.stderr  # a fresh folder: nothing to replace
    (machine_a,) = set(ResultsStore(out / "results.csv").read()["machine"])

    second = run_as(tmp_path / "machine-b", experiments, out)  # a fresh machine file
    assert second.returncode == 0, second.stderr
    lines = second.stderr.splitlines()
    (at,) = [i for i, line in enumerate(lines) if NOTICE in line]
    notice = "\n".join(lines[at : at + 3])
    assert lines[at].startswith("2 of the 2 rows of ")
    assert f"(id {machine_a})" in lines[at]  # the machine that measured them
    assert str(out) in notice and "--out DIR" in notice and "zmpbench compare" in notice
    assert at < min(i for i, line in enumerate(lines) if "runs in 1 experiment" in line)
    (machine_b,) = set(ResultsStore(out / "results.csv").read()["machine"])
    assert machine_b != machine_a and f"(id {machine_b})" in notice  # replaced, as it said

    third = run_as(tmp_path / "machine-b", experiments, out)  # resumed here: nothing to say
    assert third.returncode == 0 and NOTICE not in third.stderr


def test_a_run_leaves_its_rows_in_the_order_its_experiments_define_them(tmp_path):
    """Rows finish in whatever order the scheduling gives (and the report draws them in
    file order): a run, even of one experiment, rewrites them in the order the folder's
    experiment files define the runs."""
    from zmpbench.experiments import load_experiment

    experiments = tmp_path / "experiments"
    experiments.mkdir()
    path = experiments / "tiny.toml"
    path.write_text(
        'title = "tiny"\nscenarios = ["straight:ramped", "straight:stepped", "turn:ramped"]\n'
        '[[runs]]\ngenerator = "exact"\n[[runs]]\ngenerator = "kajita-preview"\n'
    )
    (experiments / "other.toml").write_text(
        'title = "other"\nscenarios = ["straight:ramped"]\n[[runs]]\ngenerator = "exact"\n'
    )
    out = tmp_path / "out"
    assert run_as(tmp_path / "machine", experiments, out).returncode == 0
    store = ResultsStore(out / "results.csv")
    rows = store.read()
    tiny, other = rows[rows["experiment"] == "tiny"], rows[rows["experiment"] == "other"]
    shuffled = pd.concat([tiny.iloc[::-1][:3], other, tiny.iloc[::-1][3:]], ignore_index=True)
    store.write(shuffled)
    resumed = run_as(tmp_path / "machine", experiments, out, "tiny")  # nothing to measure
    assert resumed.returncode == 0, resumed.stderr
    after = store.read()
    keys = [job.key for job in load_experiment(path).jobs]
    assert after.loc[after["experiment"] == "tiny", "run_key"].tolist() == keys
    assert after["run_key"].tolist() == rows["run_key"].tolist()  # one run at a time: in order
