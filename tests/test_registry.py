from importlib import metadata

import pytest

import zmpbench
from zmpbench.errors import ParameterError, UnknownGenerator
from zmpbench.generators import base
from zmpbench.generators.base import make, registry

BUILT_IN = {"exact", "kajita-preview", "hong-pzcsa", "pzcsa-lpf", "pzcsa-dc"}


def test_built_ins_are_registered():
    assert BUILT_IN <= set(registry())


def test_make_builds_with_keyword_parameters():
    gen = zmpbench.make("kajita-preview", preview_samples=160)
    assert gen.get_params() == {"preview_samples": 160, "q_e": 1.0, "r": 1e-6}
    assert gen.preview_samples == 160


def test_unknown_generator_lists_the_known_ones():
    with pytest.raises(UnknownGenerator) as info:
        make("kajita-previwe")
    message = str(info.value)
    assert "did you mean 'kajita-preview'" in message
    assert all(g in message for g in BUILT_IN)


def test_unknown_parameter_lists_the_known_ones():
    with pytest.raises(ParameterError, match="preview_samples, q_e, r"):
        make("kajita-preview", horizon=3)


@pytest.mark.parametrize("value", [-1, 0, 2.5, float("nan"), "many", True])
def test_bad_parameter_values_are_rejected(value):
    with pytest.raises(ParameterError, match="preview_samples"):
        make("kajita-preview", preview_samples=value)


class FakeEntryPoint:
    def __init__(self, name, obj=None, exc=None):
        self.name, self.obj, self.exc = name, obj, exc

    def load(self):
        if self.exc:
            raise self.exc
        return self.obj


def test_entry_points_register_plugins_and_broken_ones_are_unavailable(monkeypatch):
    class Plugin(base.OfflineGenerator):
        """A plugin generator."""

        def solve(self, zmp, x0):
            raise NotImplementedError

    eps = [
        FakeEntryPoint("my-plugin", Plugin),
        FakeEntryPoint("broken-plugin", exc=ImportError("no module named thing")),
    ]
    monkeypatch.setattr(metadata, "entry_points", lambda group: eps)
    monkeypatch.setattr(base, "_entry_points_loaded", False)
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    monkeypatch.setattr(base, "_UNAVAILABLE", {})
    reg = registry()
    assert reg["my-plugin"] is Plugin
    assert "broken-plugin" in base.unavailable()
    with pytest.raises(UnknownGenerator, match="no module named thing"):
        make("broken-plugin")
    assert BUILT_IN <= set(reg)


def test_register_rejects_a_taken_id():
    with pytest.raises(ValueError, match="already taken"):

        @base.register("exact")
        class Other(base.OfflineGenerator):
            def solve(self, zmp, x0):
                return None
