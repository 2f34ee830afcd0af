"""Push recovery: the largest kick a generator survives in closed loop, by bisection
(docs/methods.md#push-recovery).

A push job is one generator in one loop mode on one walk, kicked in one direction at one
phase of one step: :class:`Push` says which, :func:`kick_time` and :func:`kick_direction`
compute the kick's time and unit direction from the walk's footstep plan (never
hard-coded), and :func:`push_row` bisects the kick's speed in [0, max_m_s] to
resolution_m_s (:func:`zmpbench.loop.bisect_largest`), each trial resuming from the
undisturbed loop's state at the kick's tick and stopping at a fall. Its row holds
``kick_max_m_s`` and ``kick_trials``. An experiment file's ``[push]`` table
(:func:`push_settings`) expands every run into one job per direction and phase.
"""

from __future__ import annotations

import copy
import functools
import json
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from zmpbench.disturbances import Disturbances, parse_disturbances
from zmpbench.errors import GeneratorFailure, ScenarioError, UsageError
from zmpbench.generators.base import Generator, OnlineGenerator, has_feedback
from zmpbench.loop import (
    RECOVERED_M,
    UNSUPPORTED,
    bisect_largest,
)
from zmpbench.looprecord import FALL_M, DcmLaw, Guide, LoopState
from zmpbench.plans import FootstepPlan
from zmpbench.plant import Feedback, Lipm, close_loop, kick_tick
from zmpbench.projection import projector_for
from zmpbench.reference import Reference
from zmpbench.runner import OnlineTicks, run
from zmpbench.shared import shared
from zmpbench.viability import ends_standing, viability_bounds

#: kick directions, relative to the stance foot: along its heading, against it, away from
#: the other foot across it, toward the other foot
DIRECTIONS = ("forward", "backward", "outward", "inward")
#: when in the step: the middle of its single support, or of the double support before it
PHASES = ("single", "double")
#: the defaults of an experiment's ``[push]`` table
DEFAULT_STEP = 4
DEFAULT_MAX_M_S = 2.0
DEFAULT_RESOLUTION_M_S = 0.01
_PUSH_KEYS = {"directions", "phases", "step", "max_m_s", "resolution_m_s"}


@dataclass(frozen=True)
class Push:
    """One push job's kick: ``direction`` (:data:`DIRECTIONS`) at the middle of ``phase``
    (:data:`PHASES`) of the ``step``-th step (1-based), its speed bisected in
    [0, max_m_s] [m/s] to resolution_m_s [m/s]."""

    direction: str
    phase: str
    step: int = DEFAULT_STEP
    max_m_s: float = DEFAULT_MAX_M_S
    resolution_m_s: float = DEFAULT_RESOLUTION_M_S

    @property
    def text(self) -> str:
        """The push as it enters the run key: 'forward@single:4', with the bracket and the
        resolution where they are not the defaults."""
        out = f"{self.direction}@{self.phase}:{self.step}"
        if (self.max_m_s, self.resolution_m_s) != (DEFAULT_MAX_M_S, DEFAULT_RESOLUTION_M_S):
            out += f"/{self.max_m_s:g},{self.resolution_m_s:g}"
        return out


def push_settings(table: dict) -> list[Push | None]:
    """An experiment file's ``[push]`` table as its pushes, direction-major (None: no
    ``[push]``, one job per run as before). Raises UsageError naming the key."""
    spec = table.get("push")
    if spec is None:
        return [None]
    if not isinstance(spec, dict):
        raise UsageError("push: must be a table")
    for key in spec:
        if key not in _PUSH_KEYS:
            raise UsageError(f"push.{key}: unknown key; allowed: {', '.join(sorted(_PUSH_KEYS))}")
    directions = _names(spec, "directions", DIRECTIONS)
    phases = _names(spec, "phases", PHASES)
    step = spec.get("step", DEFAULT_STEP)
    if isinstance(step, bool) or not isinstance(step, int) or step < 1:
        raise UsageError(f"push.step: must be a step number >= 1, got {step!r}")
    bounds = []
    for key, default in (("max_m_s", DEFAULT_MAX_M_S), ("resolution_m_s", DEFAULT_RESOLUTION_M_S)):
        value = spec.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < 1e3:
            raise UsageError(f"push.{key}: must be a positive number [m/s], got {value!r}")
        bounds.append(float(value))
    if bounds[1] >= bounds[0]:
        raise UsageError("push.resolution_m_s: must be below push.max_m_s")
    return [Push(d, p, step, *bounds) for d in directions for p in phases]


def _names(spec: dict, key: str, allowed: tuple[str, ...]) -> list[str]:
    values = spec.get(key, list(allowed))
    if not isinstance(values, list) or not values or any(v not in allowed for v in values):
        raise UsageError(
            f"push.{key}: must be a non-empty list of {', '.join(allowed)}, got {values!r}"
        )
    return list(dict.fromkeys(values))


def _phase_starts(plan: FootstepPlan) -> list[float]:
    """The start [s] of each step's double support (as :func:`zmpbench.plans.build_reference`
    lays the phases out: standing, then per step double support, single support and, for
    a pause, a transfer and the pause)."""
    t, out = plan.standing_start_s, []
    for j, step in enumerate(plan.steps):
        out.append(t)
        t += step.double_support_s + step.single_support_s
        if step.pause_s > 0 and j < len(plan.steps) - 1:
            t += step.double_support_s + step.pause_s
    return out


def kick_time(plan: FootstepPlan, push: Push) -> float:
    """The kick's time [s]: the middle of the single support of step ``push.step``, or of
    the double support before it. Raises ScenarioError where the plan has fewer steps, or
    that step no double support."""
    if push.step > len(plan.steps):
        raise ScenarioError(
            f"push.step: the walk has {len(plan.steps)} steps, fewer than step {push.step}"
        )
    j = push.step - 1
    step, t0 = plan.steps[j], _phase_starts(plan)[j]
    if push.phase == "double":
        if step.double_support_s <= 0:
            raise ScenarioError(f"push.phases: step {push.step} has no double support")
        return t0 + 0.5 * step.double_support_s
    return t0 + step.double_support_s + 0.5 * step.single_support_s


def kick_direction(plan: FootstepPlan, push: Push) -> tuple[float, float]:
    """The kick's unit direction in the world frame, relative to the stance foot of step
    ``push.step`` (the foot the ZMP rests on in its single support, the one it transfers
    onto in its double support): forward along the foot's heading, outward across it away
    from the other foot (the one the weight leaves), inward toward it."""
    j = push.step - 1
    feet = plan.support_feet
    stance = feet[j]
    if j > 0:
        other = feet[j - 1]
    else:
        other = plan.left if plan.first_swing == "left" else plan.right
    fx, fy = math.cos(stance.yaw), math.sin(stance.yaw)
    lx, ly = -fy, fx
    side = (stance.x - other.x) * lx + (stance.y - other.y) * ly
    out = 1.0 if side >= 0 else -1.0
    return {
        "forward": (fx, fy),
        "backward": (-fx, -fy),
        "outward": (out * lx, out * ly),
        "inward": (-out * lx, -out * ly),
    }[push.direction]


def check_push(reference: Reference, push: Push) -> None:
    """Refuse a push that cannot run on ``reference``, naming what to change: a walk
    without a footstep plan, with fewer steps, or a kick after its end."""
    if reference.plan is None or reference.polygon_index is None:
        raise ScenarioError(
            f"push: {reference.name!r} has no footstep plan; use a named or plan-file walk"
        )
    t = kick_time(reference.plan, push)
    if t > reference.t[-1]:
        raise ScenarioError(f"push: the kick at {t:g} s is after the end of {reference.name!r}")


def push_loop(scenario: str, mode: str | None, dt_s: float, push: Push) -> str:
    """The loop mode of a push job on ``scenario`` (default stabilizer), checked before any
    run starts: a closed loop, a walk without disturbances (the bisection's kick is the
    only one) and a kick inside it (:func:`check_push`). Raises UsageError or
    ScenarioError naming what to change."""
    from zmpbench.scenarios import parse_scenario

    mode = mode or "stabilizer"
    if mode == "open":
        raise UsageError("a push needs a closed loop: loop = 'stabilizer' or 'feedback'")
    if parse_scenario(scenario).disturbances:
        raise UsageError(f"{scenario!r}: a push experiment's walks take no disturbances")
    check_push(_reference(scenario, dt_s), push)
    return mode


@functools.lru_cache(maxsize=64)
def _reference(scenario: str, dt_s: float) -> Reference:
    """The scenario's reference, built once per process for the checks of its many push
    jobs (an experiment file is loaded with a job per generator, direction and phase)."""
    from zmpbench.scenarios import get_scenario

    return get_scenario(scenario, dt_s)


def kick_text(t_s: float, direction: tuple[float, float], speed_m_s: float) -> str:
    """The disturbance item of a kick of ``speed_m_s`` along ``direction`` at ``t_s``."""
    return f"kick@{t_s:.9g}:{speed_m_s * direction[0]:.9g},{speed_m_s * direction[1]:.9g}"


class Kicks:
    """Kicks at tick ``k`` of one loop, each trial resumed from the undisturbed loop's
    state at ``k`` and stopped against it (:class:`zmpbench.plant.Guide`): a fall where the
    CoM strays 1 m from the undisturbed loop's (or from the plan), a survival where it is
    back within 5 mm and 5 mm/s of it (:data:`zmpbench.loop.RECOVERED_M`; the undisturbed
    loop itself surviving: ``calm_ok``), otherwise at the end by the test of
    :func:`zmpbench.loop.survived`.

    The undisturbed loop is run once: up to ``k``, where its state is saved (``_save``),
    then on to the end for the guide. The subclasses are the two loop modes.
    """

    def __init__(self, reference: Reference, t_s: float, direction) -> None:
        self.reference, self.t_s, self.direction = reference, t_s, direction
        self.k = kick_tick(reference, parse_disturbances([kick_text(t_s, direction, 0.0)]))
        controller = self._fresh()
        _, start = self._loop(controller, Disturbances(), None, stop_at=self.k)
        self._save(controller, start)
        record, _ = self._loop(controller, Disturbances(), start)
        self.calm_ok = record.fall_index is None and ends_standing(record.rows, reference)
        # the bounds hold for the planned feet only: a generator that places its own
        # footsteps may survive beyond them, so its trials are not stopped by them
        viable = viability_bounds(reference, self.plant) if self._feet_fixed(controller) else None
        self.guide = Guide(record.rows[:, :4].tolist(), FALL_M, RECOVERED_M, viable)

    def survives(self, speed_m_s: float) -> bool:
        """Whether the loop kicked with ``speed_m_s`` along the direction survives."""
        kick = parse_disturbances([kick_text(self.t_s, self.direction, speed_m_s)])
        controller, start = self._restore()
        record, _ = self._loop(controller, kick, start, guide=self.guide)
        if record.recovered_index is not None:
            return self.calm_ok
        return record.fall_index is None and ends_standing(record.rows, self.reference)

    def _fresh(self):
        return None

    def _feet_fixed(self, controller) -> bool:
        """Whether the plant holds the ZMP in the planned feet (the viability bounds')."""
        return True

    def _save(self, controller, start: LoopState) -> None:
        self.saved = (controller, start)  # a resumed loop copies what it changes

    def _restore(self):
        return self.saved

    def _loop(self, controller, disturbances, start, stop_at=None, guide=None):
        raise NotImplementedError


class StabilizerKicks(Kicks):
    """Kicks in stabilizer mode: the DCM law on the ``pattern`` (computed once per job)."""

    def __init__(self, pattern, reference, model, k_xi, t_s, direction) -> None:
        self.law = DcmLaw(pattern.com, model.omega, model.omega2, 1.0 + k_xi / model.omega)
        self.x0, self.plant = pattern.com[0], Lipm.of(model)
        super().__init__(reference, t_s, direction)

    def _loop(self, controller, disturbances, start, stop_at=None, guide=None):
        return close_loop(
            self.reference, self.plant, self.x0, self.law, disturbances, 0, start, stop_at, guide
        )


class FeedbackKicks(Kicks):
    """Kicks in feedback mode: the generator that ``fresh()`` makes receives the measured
    state. The generator at the kick's tick is copied (``copy.deepcopy``) for every
    trial; what in it cannot be copied (a native solver object) is shared by the trials,
    its warm start carrying over from one to the next."""

    def __init__(self, fresh, reference, model, t_s, direction) -> None:
        self.fresh, self.model, self.plant = fresh, model, Lipm.of(model)
        super().__init__(reference, t_s, direction)

    def _fresh(self):
        generator = self.fresh()
        if not isinstance(generator, OnlineGenerator):
            raise GeneratorFailure(f"{type(generator).__name__} is not online (no feedback mode)")
        generator.setup(self.model)
        preview = int(generator.preview(self.model))
        ticks = OnlineTicks(generator, type(generator).__name__, self.reference, preview)
        generator.reset(self.reference.x0.copy(), self.reference.zmp[0].copy())
        return generator, ticks

    def _feet_fixed(self, controller) -> bool:
        return not getattr(controller[0], "places_footsteps", False)

    def _save(self, controller, start: LoopState) -> None:
        self.shared = {}
        for value in vars(controller[0]).values():
            try:
                copy.deepcopy(value)
            except Exception:
                self.shared[id(value)] = value
        # the loop state is copied by the resumed loop itself (its rows are tuples)
        self.saved = (copy.deepcopy(controller, dict(self.shared)), start)

    def _restore(self):
        return copy.deepcopy(self.saved[0], dict(self.shared)), self.saved[1]

    def _loop(self, controller, disturbances, start, stop_at=None, guide=None):
        generator, ticks = controller
        control = Feedback.of(generator, ticks)
        x0 = self.reference.x0
        projector = projector_for(self.reference, generator)  # a generator's own feet
        ref, plant = self.reference, self.plant
        return close_loop(
            ref, plant, x0, control, disturbances, 0, start, stop_at, guide, projector
        )


def push_identity(row: dict, reference: Reference, push: Push) -> tuple[float, tuple]:
    """Write a push row's identity (direction, phase, step, kick time, samples) into
    ``row``; the kick's time [s] and unit direction on ``reference``'s plan."""
    t_s = kick_time(reference.plan, push)
    row.update(
        push_direction=push.direction,
        push_phase=push.phase,
        push_step=push.step,
        kick_t_s=t_s,
        n_samples=reference.n,
    )
    return t_s, kick_direction(reference.plan, push)


def push_row(
    job: Any, row: dict[str, Any], generator: Generator, reference: Reference, make_fresh
) -> dict[str, Any]:
    """A push job's row (:func:`zmpbench.bench.evaluate`): ``kick_max_m_s`` and
    ``kick_trials`` beside the kick's direction, phase, step and time. A generator without
    feedback in feedback mode is an ``unsupported`` row; anything a generator raises a
    ``failed`` one."""
    push: Push = job.push
    t_s, direction = push_identity(row, reference, push)
    model = job.design_model or job.model
    t0 = time.perf_counter()
    pattern_ms = 0.0
    if job.loop == "feedback":
        if not has_feedback(generator):
            row.update(
                status=UNSUPPORTED,
                error=f"{job.generator} does not implement feedback (it does not receive "
                "the measured state)",
            )
            return row
        make_kicks = functools.partial(FeedbackKicks, make_fresh, reference, model)
    else:  # the pattern, shared by the jobs of every direction and phase (zmpbench.shared)
        key = json.dumps(
            ["pattern", job.generator, job.params, job.scenario, repr(model)], sort_keys=True
        )
        pattern, _ = shared(key, lambda: run(generator, reference, model))
        row.update(preview_samples=pattern.preview_samples, extras=pattern.extras)
        if not pattern.ok:
            row.update(status=pattern.status, error=pattern.error)
            return row
        steps = 0.0 if pattern.step_s is None else float(np.sum(pattern.step_s))
        pattern_ms = (pattern.setup_s + steps) * 1e3
        t0 = time.perf_counter()
        make_kicks = functools.partial(StabilizerKicks, pattern, reference, model, job.k_xi)
    try:
        kicks = make_kicks(t_s, direction)
        if not kicks.calm_ok:
            row.update(status="failed", error="the undisturbed loop does not survive the walk")
            return row
        kick_max, trials = bisect_largest(kicks.survives, push.max_m_s, push.resolution_m_s)
    except Exception as exc:  # a generator failing in a trial is its own row's failure
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        return row
    row.update(
        status="ok",
        kick_max_m_s=kick_max,
        kick_trials=trials,
        compute_ms=pattern_ms + (time.perf_counter() - t0) * 1e3,
    )
    return row


__all__ = [
    "DIRECTIONS",
    "PHASES",
    "FeedbackKicks",
    "Kicks",
    "Push",
    "StabilizerKicks",
    "check_push",
    "viability_bounds",
    "kick_direction",
    "kick_text",
    "kick_time",
    "push_identity",
    "push_loop",
    "push_row",
    "push_settings",
]
