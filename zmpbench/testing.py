"""A public conformance check for generators, in the spirit of scikit-learn's estimator checks.

A plugin author runs it in their own tests::

    from zmpbench.testing import check_generator

    def test_my_generator_conforms():
        check_generator("my-generator")          # or a Generator instance or class

Each check runs the generator through the benchmark's own runner and raises
``AssertionError`` with every failed check listed. ``generator_checks()`` yields the
checks one by one for ``pytest.mark.parametrize``.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from zmpbench.errors import ZmpBenchError
from zmpbench.generators.base import Generator, OfflineGenerator, has_feedback, receives_of
from zmpbench.model import CartTable
from zmpbench.reference import Reference
from zmpbench.registry import get_class
from zmpbench.runner import OnlineTicks, run
from zmpbench.scenarios import get_scenario


@dataclass
class Subject:
    """What the checks exercise: a factory for fresh instances, and the reference to use."""

    cls: type[Generator]
    params: dict[str, Any]
    reference: Reference
    model: CartTable

    def make(self, **overrides: Any) -> Generator:
        return self.cls(**{**self.params, **overrides})


def check_output_shapes_and_finiteness(s: Subject) -> None:
    traj = run(s.make(), s.reference, s.model)
    assert traj.ok, f"the run failed: {traj.error}"
    assert traj.com.shape == (s.reference.n, 3, 2), f"CoM states have shape {traj.com.shape}"
    assert np.all(np.isfinite(traj.com)), "CoM states are not all finite"
    if traj.zmp_claimed is not None:
        assert traj.zmp_claimed.shape == (s.reference.n, 2), "desired ZMP has the wrong shape"
        assert np.all(np.isfinite(traj.zmp_claimed)), "desired ZMP is not finite"


def check_determinism(s: Subject) -> None:
    a, b = run(s.make(), s.reference, s.model), run(s.make(), s.reference, s.model)
    assert np.array_equal(a.com, b.com), "two fresh instances give different trajectories"


def check_reset_between_runs(s: Subject) -> None:
    gen = s.make()
    first = run(gen, s.reference, s.model)
    second = run(gen, s.reference, s.model)
    assert np.array_equal(first.com, second.com), (
        "running the same instance twice gives different trajectories: reset() does not "
        "restore the initial state"
    )


def check_params_round_trip(s: Subject) -> None:
    gen = s.make()
    params = gen.get_params()
    assert set(params) == set(s.cls.param_names()), (
        f"get_params() returns {sorted(params)}, the constructor takes {s.cls.param_names()}"
    )
    again = s.cls(**params)
    assert again.get_params() == params, "get_params() does not round-trip through __init__"
    a, b = run(gen, s.reference, s.model), run(again, s.reference, s.model)
    assert np.array_equal(a.com, b.com), "a generator rebuilt from get_params() differs"


def check_preview_discipline(s: Subject) -> None:
    """The output before tick k must not depend on the reference beyond k + preview."""
    gen = s.make()
    if isinstance(gen, OfflineGenerator):
        return  # reads the whole reference by definition
    preview = gen.preview(s.model)  # declared from the parameters alone, before setup
    n = s.reference.n
    change = min(n - 1, s.reference.standing_samples + preview + 200)
    altered = s.reference.zmp.copy()
    altered[change:] += np.array([0.05, -0.03])
    other = replace(s.reference, zmp=altered, x0=s.reference.x0, name="altered")
    a, b = run(s.make(), s.reference, s.model), run(s.make(), other, s.model)
    unseen = change - preview  # ticks before this never saw the altered samples
    assert np.array_equal(a.com[:unseen], b.com[:unseen]), (
        f"the output before tick {unseen} changed when only samples from {change} on did: "
        f"the generator reads beyond its declared preview of {preview} samples"
    )


def check_rest_is_an_equilibrium(s: Subject) -> None:
    """Standing at an offset ZMP: a generator started at rest stays at rest. (Not for a
    generator that places its own footsteps: it needs a footstep plan, and a standing
    reference has none.)"""
    if getattr(s.cls, "places_footsteps", False):
        return
    n = 400
    zmp = np.tile([0.37, -0.21], (n, 1))
    square = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]) + zmp[0]
    ref = Reference(
        name="standing",
        dt_s=s.model.dt_s,
        zmp=zmp,
        polygons=[square],
        polygon_index=np.zeros(n, dtype=int),
    )
    traj = run(s.make(), ref, s.model)
    assert traj.ok, f"the run failed: {traj.error}"
    drift = np.abs(traj.com[:, 0] - zmp).max()
    assert drift < 1e-6, f"standing still at (0.37, -0.21) m, the CoM moves by {drift:.3g} m"


def check_bad_parameters_are_refused(s: Subject) -> None:
    """Every numeric parameter refuses NaN and a string with an error that names it."""
    sig = inspect.signature(s.cls.__init__)
    for name in s.cls.param_names():
        default = sig.parameters[name].default
        if isinstance(default, bool) or not isinstance(default, int | float):
            continue
        for bad in (math.nan, "not a number"):
            try:
                s.make(**{name: bad})
            except (ZmpBenchError, ValueError, TypeError) as exc:
                assert name in str(exc), (
                    f"{name}={bad!r} is refused, but the error ({exc}) does not name the parameter"
                )
            else:
                raise AssertionError(f"{name}={bad!r} is accepted")


def check_receives_is_declared(s: Subject) -> None:
    """``receives`` names only inputs this kind of generator can receive."""
    try:
        receives_of(s.make())
    except TypeError as exc:
        raise AssertionError(str(exc)) from None


#: how far [m] a feedback generator handed its own open-loop states may depart from its
#: open-loop output (a re-solved QP converges to its tolerance, not exactly)
FEEDBACK_TOL_M = 1e-4


def check_feedback_on_own_states(s: Subject) -> None:
    """Where the generator implements feedback (receives "state"): handed its own
    open-loop state at every tick, it gives its open-loop plan (within
    :data:`FEEDBACK_TOL_M`), and returns a finite ZMP command at every tick. (Which ZMP
    it commands for the tick is the method's choice: the start, the middle or the end of
    its jerk model's tick, or a compensated one; how well the choice tracks is measured by
    :func:`check_feedback_closes_the_loop` and the closed-loop experiments, not here.)"""
    if not has_feedback(s.cls):
        return
    reference = s.reference
    opened = run(s.make(), reference, s.model)
    assert opened.ok, f"the open-loop run failed: {opened.error}"
    generator = s.make()
    generator.setup(s.model)
    preview = int(generator.preview(s.model))
    ticks = OnlineTicks(generator, "subject", reference, preview)
    generator.reset(reference.x0.copy(), reference.zmp[0].copy())
    worst = 0.0
    for k in range(reference.n):
        inputs = ticks.inputs(k)
        inputs["state"] = opened.com[k].copy()
        state, zmp = generator.step(ticks.window(k), **inputs)
        assert zmp is not None, f"tick {k}: in feedback mode step() returned no ZMP command"
        zmp = np.asarray(zmp, dtype=float)
        assert zmp.shape == (2,) and np.all(np.isfinite(zmp)), f"tick {k}: command {zmp!r}"
        worst = max(worst, float(np.abs(np.asarray(state)[0] - opened.com[k, 0]).max()))
    assert worst <= FEEDBACK_TOL_M, (
        f"handed its own open-loop states, the plan departs from open loop by {worst:.3g} m"
    )


def check_feedback_closes_the_loop(s: Subject) -> None:
    """Where the generator implements feedback: a feedback run on the plant completes,
    every command finite, and it stays up on the undisturbed walk."""
    if not has_feedback(s.cls):
        return
    from zmpbench.loop import ClosedLoopTrajectory, run_loop, survived

    traj = run_loop(s.make(), s.reference, s.model, loop="feedback")
    assert traj.ok, f"the feedback run failed: {traj.error}"
    assert isinstance(traj, ClosedLoopTrajectory)
    assert np.all(np.isfinite(traj.zmp_cmd[: traj.ticks])), "a ZMP command is not finite"
    assert survived(traj, s.reference), "the undisturbed feedback run does not survive"


CHECKS: list[Callable[[Subject], None]] = [
    check_output_shapes_and_finiteness,
    check_determinism,
    check_reset_between_runs,
    check_params_round_trip,
    check_preview_discipline,
    check_rest_is_an_equilibrium,
    check_bad_parameters_are_refused,
    check_receives_is_declared,
    check_feedback_on_own_states,
    check_feedback_closes_the_loop,
]


def _subject(
    generator: str | type[Generator] | Generator, scenario: str, model: CartTable | None
) -> Subject:
    if isinstance(generator, str):
        cls, params = get_class(generator), {}
    elif isinstance(generator, Generator):
        cls, params = type(generator), generator.get_params()
    else:
        cls, params = generator, {}
    model = model or CartTable()
    return Subject(cls, params, get_scenario(scenario, model.dt_s), model)


def generator_checks(
    generator: str | type[Generator] | Generator,
    scenario: str = "straight:ramped",
    model: CartTable | None = None,
) -> Iterator[tuple[str, Callable[[], None]]]:
    """(name, check) pairs, each check a no-argument callable that raises on failure."""
    subject = _subject(generator, scenario, model)
    for check in CHECKS:
        yield check.__name__, (lambda c=check: c(subject))


def check_generator(
    generator: str | type[Generator] | Generator,
    scenario: str = "straight:ramped",
    model: CartTable | None = None,
) -> None:
    """Run every conformance check; raise AssertionError listing every one that failed.

    generator : a registered id, a Generator class (default parameters) or an instance
    (its parameters). scenario : the walk the run-based checks use.
    """
    failures = []
    for name, check in generator_checks(generator, scenario, model):
        try:
            check()
        except AssertionError as exc:
            failures.append(f"{name}: {exc}")
        except Exception as exc:  # a check that crashes is a failed check
            failures.append(f"{name}: {type(exc).__name__}: {exc}")
    if failures:
        raise AssertionError("generator does not conform:\n  " + "\n  ".join(failures))
