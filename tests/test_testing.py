"""The conformance check, run over every registered generator, and shown to catch faults."""

import pytest

from zmpbench import OnlineGenerator, registry
from zmpbench.testing import check_generator, generator_checks


@pytest.mark.parametrize(
    "generator_id, check",
    [(g, name) for g in sorted(registry()) for name, _ in generator_checks(g)],
)
def test_registered_generator_conforms(generator_id, check):
    dict(generator_checks(generator_id))[check]()


class Peeker(OnlineGenerator):
    """Declares no preview but reads the future through a reference it kept (a cheat)."""

    def __init__(self, gain: float = 1.0) -> None:
        super().__init__()
        self.gain = gain

    @property
    def preview_samples(self) -> int:
        return 0

    def reset(self, x0, zmp0):
        self.k, self.x = 0, x0.copy()

    def step(self, window):
        self.k += 1
        self.x = self.x.copy()
        self.x[0] = window[0] * self.gain
        return self.x, None


class Leaky(Peeker):
    """Keeps state across runs: reset() forgets to restore it."""

    count = 0

    def reset(self, x0, zmp0):
        self.x = x0.copy()
        Leaky.count += 1
        self.x[0] += 1e-3 * Leaky.count


def test_the_check_catches_a_generator_that_does_not_reset():
    with pytest.raises(AssertionError, match="check_reset_between_runs"):
        check_generator(Leaky)


def test_the_check_catches_unchecked_parameters():
    with pytest.raises(AssertionError, match="gain=nan is accepted"):
        check_generator(Peeker)


class LastSample(Peeker):
    """Holds the CoM above the furthest sample it is shown (preview 10)."""

    @property
    def preview_samples(self) -> int:
        return 10

    def step(self, window):
        self.x = self.x.copy()
        self.x[0] = window[-1]
        return self.x, None


def test_the_check_catches_reading_beyond_the_preview(monkeypatch):
    from zmpbench.generators.base import check_positive

    def init(self, gain: float = 1.0):
        OnlineGenerator.__init__(self)
        check_positive("gain", gain)
        self.gain = gain

    monkeypatch.setattr(LastSample, "__init__", init)
    dict(generator_checks(LastSample))["check_preview_discipline"]()  # honest windows pass
    from zmpbench import scenarios

    honest = scenarios.WindowSource.zmp

    def leaky(self, k):  # a runner that leaked 300 extra future samples
        self.preview += 300
        try:
            return honest(self, k)
        finally:
            self.preview -= 300

    monkeypatch.setattr(scenarios.WindowSource, "zmp", leaky)
    with pytest.raises(AssertionError, match="reads beyond its declared preview"):
        dict(generator_checks(LastSample))["check_preview_discipline"]()
