"""The project's own exceptions: each message says what was wrong and how to fix it."""

from __future__ import annotations

import math


class ZmpBenchError(Exception):
    """Base class of every error zmpbench raises on bad input or configuration."""


class ModelError(ZmpBenchError, ValueError):
    """Invalid cart-table model parameters."""


class ScenarioError(ZmpBenchError, ValueError):
    """An invalid footstep plan, reference ZMP or unknown scenario."""


class UnknownGenerator(ZmpBenchError, KeyError):
    """A generator id that is not registered."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class ParameterError(ZmpBenchError, ValueError):
    """An unknown generator parameter or a parameter value out of range."""


class PeriodMismatch(ParameterError):
    """A period parameter that is not a whole number of control periods of the model.

    ``str()`` names the parameter, the model's period and values that would work;
    :meth:`advice` says the same with other names for the two settings (the command
    line's ``--param NAME=VALUE`` and ``--dt``).
    """

    def __init__(self, name: str, period_s: float, dt_s: float) -> None:
        self.name, self.period_s, self.dt_s = name, period_s, dt_s
        super().__init__(self.advice())

    def advice(self, setting: str = "{}", control: str = "dt_s") -> str:
        """The message, each parameter setting spelled by ``setting`` (a format string of
        one field, e.g. ``"--param {}"``) and the control period named ``control``."""
        ratio = self.period_s / self.dt_s
        ticks = sorted({max(1, math.floor(ratio)), max(2, math.ceil(ratio))})
        values = " or ".join(f"{k * self.dt_s:.6g}" for k in ticks)
        periods = _dividing_periods(self.period_s, self.dt_s)
        dt_text = f" (e.g. {' or '.join(f'{d:.6g}' for d in periods)})" if periods else ""
        return (
            f"{setting.format(f'{self.name}={self.period_s:g}')} is not a whole number of "
            f"control periods {control} {self.dt_s:g} ({ratio:.4g} of them): give "
            f"{setting.format(f'{self.name}={values}')}, or a {control} that divides "
            f"{self.period_s:g}{dt_text}"
        )


def _dividing_periods(period_s: float, dt_s: float) -> list[float]:
    """The control periods in whole 0.1 ms that divide ``period_s`` [s], the nearest below
    and above ``dt_s`` (those that exist)."""
    candidates = []
    for k in range(1, 100_000):
        dt = period_s / k
        if dt < 1e-4 - 1e-15:
            break
        if abs(dt * 1e4 - round(dt * 1e4)) < 1e-6:
            candidates.append(round(dt * 1e4) / 1e4)
    lower = [d for d in candidates if d < dt_s]
    upper = [d for d in candidates if d > dt_s]
    return ([max(lower)] if lower else []) + ([min(upper)] if upper else [])


class MissingDependency(ZmpBenchError, ImportError):
    """An optional package a generator (or one of its back ends) needs is not installed.

    A benchmark run that meets it is recorded as ``skipped``, not ``failed``.
    """


class GeneratorUnavailable(MissingDependency):
    """A declared generator that cannot run here, with the reason and the fix.

    Its module fails to import, its entry point is not a Generator class, or a package its
    class ``requires`` is not installed. A MissingDependency, so a benchmark run that meets
    it is ``skipped`` too: one path for "cannot run here".
    """


class OutOfReach(ZmpBenchError, ValueError):
    """A walk longer-strided than a robot's legs reach: its physics rows are ``unsupported``."""


class GeneratorFailure(ZmpBenchError, RuntimeError):
    """A generator returned something the runner cannot accept (shape, NaN)."""


class ExperimentError(ZmpBenchError, ValueError):
    """A malformed experiment file."""


class ResultsError(ZmpBenchError, ValueError):
    """A results file that is not a zmpbench results table, or is in use by another run."""


class UsageError(ZmpBenchError):
    """Bad command-line input."""


class ShortStandingWarning(UserWarning):
    """The reference changes before the generator's preview window has seen rest.

    Generators start from rest at the initial reference; when the first change of the
    reference lies inside the first preview window, the initial state is inconsistent with
    what the method would have produced and a transient follows.
    """


class ImplausiblePlanWarning(UserWarning):
    """A footstep plan file that builds a reference but that no humanoid walks (a yaw
    change above 1 rad, a stride above 1 m, crossed feet): most likely a typo.

    The message names the file, the step and the key; ``allow_implausible = true`` in
    the file says the plan is meant (:func:`zmpbench.plans.implausibilities`).
    """
