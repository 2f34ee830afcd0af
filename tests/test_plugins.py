"""Plugins for real: an installed package's generator, and broken ones that stay contained."""

import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parent.parent
TEMPLATE = ROOT / "examples" / "plugin-template"


def zmpbench(*args, env=None, cwd=ROOT):
    return subprocess.run(
        [sys.executable, "-m", "zmpbench", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture(scope="module")
def template_installed():
    try:
        importlib.metadata.version("zmpbench-dcm")
        installed_here = False
    except importlib.metadata.PackageNotFoundError:
        subprocess.run(
            [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", str(TEMPLATE)],
            check=True,
            timeout=600,
        )
        installed_here = True
    yield
    if installed_here:
        subprocess.run(
            [sys.executable, "-m", "pip", "uninstall", "--yes", "--quiet", "zmpbench-dcm"],
            check=False,
            timeout=300,
        )


def run_experiment(tmp_path: Path, name: str, text: str, *options: str, env=None):
    """Write experiments/NAME.toml under tmp_path and run it with the CLI."""
    experiments = tmp_path / "experiments"
    experiments.mkdir(exist_ok=True)
    (experiments / f"{name}.toml").write_text(text)
    return zmpbench(
        "run",
        name,
        "--experiments",
        str(experiments),
        "--out",
        str(tmp_path / "reports"),
        *options,
        env=env,
    )


def test_installed_template_is_listed_generated_and_run(template_installed, tmp_path):
    listing = zmpbench("list")
    assert listing.returncode == 0 and "dcm-preview" in listing.stdout
    out = tmp_path / "dcm.csv"
    generated = zmpbench(
        "generate",
        "dcm-preview",
        "--scenario",
        "straight",
        "--param",
        "preview_samples=200",
        "--out",
        str(out),
    )
    assert generated.returncode == 0, generated.stderr
    assert len(pd.read_csv(out)) == 2521
    ran = run_experiment(
        tmp_path,
        "plugin",
        'scenarios = ["straight", "turn:stepped"]\n[[runs]]\ngenerator = "dcm-preview"\n'
        "grid = { preview_samples = [80, 320] }\n",
        "--jobs",
        "2",
    )
    assert ran.returncode == 0, ran.stderr
    rows = pd.read_csv(tmp_path / "reports" / "results.csv")
    assert len(rows) == 4 and (rows["status"] == "ok").all()
    assert (rows["generator"] == "dcm-preview").all()
    tests = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(TEMPLATE / "tests")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert tests.returncode == 0, tests.stdout[-2000:]


def fake_plugins(directory: Path) -> dict:
    """A distribution whose entry points name a module that fails to import and a
    generator that raises in its third tick."""
    dist = directory / "zmpbench_fake-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: zmpbench-fake\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[zmpbench.generators]\nbroken-import = zmpbench_fake_broken:Gen\n"
        "raises-plugin = zmpbench_fake_raises:Raises\n"
    )
    (directory / "zmpbench_fake_broken.py").write_text(
        'raise ImportError("libfoo.so: cannot open shared object file")\n'
    )
    (directory / "zmpbench_fake_raises.py").write_text(
        "from zmpbench import OnlineGenerator\n\n\n"
        "class Raises(OnlineGenerator):\n"
        "    preview_samples = 5\n\n"
        "    def reset(self, x0, zmp0):\n        self.k, self.x = 0, x0\n\n"
        "    def step(self, window):\n        self.k += 1\n"
        "        if self.k == 3:\n            raise RuntimeError('plugin bug at tick 3')\n"
        "        return self.x, None\n"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(directory), str(ROOT)])
    return env


def test_broken_plugins_are_reported_not_fatal(tmp_path):
    env = fake_plugins(tmp_path / "site")
    listing = zmpbench("list", env=env)
    assert listing.returncode == 0
    assert "broken-import" in listing.stdout and "libfoo.so" in listing.stdout
    assert "kajita-preview" in listing.stdout
    ran = run_experiment(
        tmp_path,
        "mixed",
        'scenarios = ["straight"]\n[[runs]]\ngenerator = "raises-plugin"\n'
        '[[runs]]\ngenerator = "kajita-preview"\n',
        env=env,
    )
    assert ran.returncode == 1  # some runs failed, documented
    rows = pd.read_csv(tmp_path / "reports" / "results.csv").set_index("generator")
    assert rows.loc["raises-plugin", "status"] == "failed"
    assert "plugin bug at tick 3" in rows.loc["raises-plugin", "error"]
    assert rows.loc["kajita-preview", "status"] == "ok"
    # naming the broken one is a clear error, not a traceback
    gen = zmpbench(
        "generate",
        "broken-import",
        "--scenario",
        "straight",
        "--out",
        str(tmp_path / "x.csv"),
        env=env,
    )
    assert gen.returncode == 2 and "libfoo.so" in gen.stderr and "Traceback" not in gen.stderr
