"""Optional packages that are missing, or installed but broken, never crash a command.

A wheel whose shared library is missing or of another version (pin 3.9 with urdfdom 6:
``liburdfdom_sensor.so.4.0: cannot open shared object file``) raises ImportError or
OSError when imported. Fake packages on the path that raise exactly that stand in for it.
"""

import os
import sys
from pathlib import Path

import pytest

from tests.doubles import zmpbench_process
from zmpbench import OfflineGenerator, registry
from zmpbench.bench import Job, evaluate
from zmpbench.errors import MissingDependency
from zmpbench.optional import import_optional, install_hint, is_installed

ROOT = Path(__file__).resolve().parent.parent
URDFDOM = "liburdfdom_sensor.so.4.0: cannot open shared object file: No such file or directory"
TINYXML = "libtinyxml2.so.10: cannot open shared object file: No such file or directory"


def broken_package(folder: Path, name: str, error: str, message: str) -> None:
    """A package ``name`` in ``folder`` whose import raises ``error(message)``."""
    (folder / name).mkdir(parents=True)
    (folder / name / "__init__.py").write_text(f"raise {error}({message!r})\n")


@pytest.fixture
def broken_on_path(tmp_path, monkeypatch):
    """Make a broken package importable in this process: ``broken_on_path(name, error)``."""
    monkeypatch.syspath_prepend(str(tmp_path))

    def make(name: str, error: str = "OSError", message: str = TINYXML) -> str:
        broken_package(tmp_path, name, error, message)
        monkeypatch.delitem(sys.modules, name, raising=False)
        return name

    return make


class NeedsBroken(OfflineGenerator):
    """Requires a package that is installed but fails to import (set per test)."""

    requires = ("zmpbench_test_broken",)
    install_hint = install_hint("peers")

    def preview(self, model):
        return None

    def solve(self, zmp, x0):  # never reached: the import fails first
        raise AssertionError("ran without its package")


@pytest.mark.parametrize("error", ["OSError", "ImportError"])
def test_a_package_that_fails_to_import_says_why_and_how_to_install(broken_on_path, error):
    name = broken_on_path("zmpbench_test_broken", error)
    assert is_installed(name)  # found, so find_spec alone cannot tell it is broken
    with pytest.raises(MissingDependency) as caught:
        import_optional(name, install_hint("robots"))
    message = str(caught.value)
    assert message.startswith(f"{name} is installed but fails to import ({error}: {TINYXML})")
    assert message.endswith('(pip install ".[robots]" in the zmpbench checkout)')
    assert "\n" not in message


def test_a_package_that_is_not_installed_is_named_as_such():
    with pytest.raises(MissingDependency, match="^zmpbench_test_absent is not installed$"):
        import_optional("zmpbench_test_absent")
    assert not is_installed("zmpbench_test_absent.sub")


def test_a_broken_required_package_makes_the_generator_unavailable_and_its_rows_skipped(
    broken_on_path, register_generator, monkeypatch
):
    broken_on_path("zmpbench_test_broken", "OSError")
    register_generator("test-needs-broken", f"{__name__}:NeedsBroken")
    registry._import_failure.cache_clear()
    try:
        # planning a run does not import (each worker times its own first import) ...
        assert registry.unavailable_reason("test-needs-broken") is None
        # ... `list` and `generate` do, and give the reason
        reason = registry.unavailable_reason("test-needs-broken", imports=True)
        assert reason.startswith("zmpbench_test_broken is installed but fails to import")
        assert TINYXML in reason and install_hint("peers") in reason
        # the run itself meets it in import_dependencies: a skipped row with the reason
        row = evaluate(Job("t", "straight-v1:ramped", "test-needs-broken", {}))
        assert row["status"] == "skipped"
        assert TINYXML in row["error"] and install_hint("peers") in row["error"]
    finally:
        registry._import_failure.cache_clear()


@pytest.fixture(scope="module")
def broken_pinocchio_and_placo(tmp_path_factory):
    """An environment whose pinocchio and placo are installed but broken (subprocesses)."""
    folder = tmp_path_factory.mktemp("broken")
    broken_package(folder, "pinocchio", "ImportError", URDFDOM)
    broken_package(folder, "placo", "OSError", TINYXML)
    broken_package(folder, "distributed", "OSError", TINYXML)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(folder), str(ROOT)])
    return env


def cli(args, env, cwd):
    return zmpbench_process(*args, cwd=cwd, env=env, timeout=300)


def table_row(out: str, key: str) -> str:
    return next(line for line in out.splitlines() if line.startswith(f"| {key} "))


def test_list_shows_robots_and_generators_of_a_broken_package_unavailable(
    broken_pinocchio_and_placo, tmp_path
):
    proc = cli(["list"], broken_pinocchio_and_placo, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    for robot in ("talos", "g1"):
        row = table_row(proc.stdout, robot)
        assert "unavailable: pinocchio is installed but fails to import (ImportError: " in row
        assert "liburdfdom_sensor.so.4.0" in row and '".[robots]"' in row
    row = table_row(proc.stdout, "placo-lipm")
    assert "unavailable: placo is installed but fails to import (OSError: libtinyxml2" in row
    assert '".[peers]"' in row
    assert "unavailable: pinocchio is installed" in table_row(proc.stdout, "kajita-2stage")
    assert "| available" in table_row(proc.stdout, "exact")  # the others are unaffected


@pytest.mark.parametrize(
    "args, reason",
    [
        (["exact", "--scenario", "straight", "--robot", "talos"], "liburdfdom_sensor.so.4.0"),
        (["placo-lipm", "--scenario", "straight"], "libtinyxml2.so.10"),
        (["kajita-2stage", "--scenario", "straight"], "liburdfdom_sensor.so.4.0"),
    ],
)
def test_generate_with_a_broken_package_exits_2_with_one_line(
    broken_pinocchio_and_placo, tmp_path, args, reason
):
    out = tmp_path / "com.csv"
    proc = cli(["generate", *args, "--out", str(out)], broken_pinocchio_and_placo, tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("zmpbench: error: ") and reason in lines[0]
    assert "fails to import" in lines[0] and "in the zmpbench checkout" in lines[0]
    assert not out.exists()


def test_run_on_a_scheduler_with_a_broken_dask_exits_2_with_one_line(
    broken_pinocchio_and_placo, tmp_path
):
    (tmp_path / "tiny.toml").write_text(
        'title = "tiny"\nscenarios = ["straight:ramped"]\n[[runs]]\ngenerator = "exact"\n'
    )
    args = ["run", "tiny", "--experiments", str(tmp_path), "--out", str(tmp_path / "out")]
    proc = cli([*args, "--scheduler", "tcp://127.0.0.1:9"], broken_pinocchio_and_placo, tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "--scheduler needs Dask distributed: distributed is installed but fails" in lines[0]
    assert "libtinyxml2.so.10" in lines[0] and '".[dask]"' in lines[0]
