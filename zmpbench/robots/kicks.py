"""Kicks in physics: the largest CoM velocity kick a pattern executed in MuJoCo survives,
beside the largest the same pattern survives on the cart-table in stabilizer mode.

A kick of the closed loop (``kick@T:VX,VY``, :mod:`zmpbench.disturbances`) changes the CoM
velocity by dv; in MuJoCo it is the same change of momentum, a horizontal force
m dv / h on the base over one simulation step h (m the robot's total mass;
:class:`~zmpbench.robots.replay.Replay`). :func:`largest_kick_m_s` bisects its speed
(:func:`zmpbench.loop.bisect_largest`), each trial resuming the replay at the kick's tick
(the simulation before it is the same for every trial) and surviving when the robot does
not fall before the end of the walk. :func:`physics_push_row` is the results row of a
push job with a physics mode (``push`` and ``physics`` in an experiment file). See
``docs/methods.md#kicks-in-physics``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from zmpbench.errors import ScenarioError
from zmpbench.model import CartTable
from zmpbench.plant import first_tick_at
from zmpbench.reference import Reference
from zmpbench.robots.physics import build, check_physics
from zmpbench.robots.replay import PhysicsUnstable, Replay


class PhysicsKicks:
    """Kicks at tick ``tick`` of one pattern executed on ``robot`` in ``mode``: the
    whole-body motion is built once and the replay run once to the kick (:attr:`start`)
    and once undisturbed (:attr:`calm_ok`: it walks to the end without falling)."""

    def __init__(
        self,
        com_xy: np.ndarray,
        reference: Reference,
        model: CartTable,
        robot: str,
        tick: int,
        direction: tuple[float, float],
        mode: str = "admittance",
    ) -> None:
        from zmpbench.robots.evaluate import whole_body

        check_physics(robot, reference.plan, mode)
        if not 0 <= tick < reference.n:
            end = (reference.n - 1) * model.dt_s
            raise ScenarioError(
                f"a kick at {tick * model.dt_s:g} s is outside the walk (0 .. {end:g} s)"
            )
        unit = np.asarray(direction, dtype=float)
        if not (unit.shape == (2,) and np.isfinite(unit).all() and np.linalg.norm(unit) > 0):
            raise ScenarioError(f"a kick's direction must be a non-zero vector, got {direction}")
        self.unit = unit / np.linalg.norm(unit)
        self.tick = tick
        self.body = whole_body(com_xy, reference.plan, model, robot, share=True)
        self.replay = Replay(build(self.body.robot), self.body.motion.q, model.dt_s, mode,
                             com_xy, reference.zmp)  # fmt: skip
        _, self.start = self.replay.run(stop_at=tick)
        calm, _ = self.replay.run(self.start)
        self.calm_ok = not calm.fell
        self.unstable = 0  # trials whose simulation went unstable (counted as falls)

    def survives(self, speed_m_s: float) -> bool:
        """Whether the robot kicked with ``speed_m_s`` along the direction walks to the end
        without falling (a simulation that goes unstable counts as a fall)."""
        try:
            sim, _ = self.replay.run(self.start, kick=(self.tick, speed_m_s * self.unit))
        except PhysicsUnstable:
            self.unstable += 1
            return False
        return not sim.fell


def largest_kick_m_s(
    com_xy: np.ndarray,
    reference: Reference,
    model: CartTable,
    robot: str,
    t_s: float,
    direction: tuple[float, float],
    mode: str = "admittance",
    max_m_s: float = 1.0,
    resolution_m_s: float = 0.05,
) -> tuple[float, int]:
    """The largest CoM velocity kick [m/s] along the unit ``direction`` at ``t_s`` [s] (from
    the start of the walk; the first tick at or after it) that the robot survives in
    physics, by bisection in [0, max_m_s] to ``resolution_m_s``, and the number of trials.
    Returns max_m_s if that survives, 0 if no kick above the resolution does; raises
    ScenarioError for a kick outside the walk, a zero direction, or a walk that falls
    without a kick."""
    from zmpbench.loop import bisect_largest

    tick = first_tick_at(t_s, model.dt_s)
    kicks = PhysicsKicks(com_xy, reference, model, robot, tick, direction, mode)
    if not kicks.calm_ok:
        raise ScenarioError("the undisturbed walk falls in physics: no kick to bisect")
    return bisect_largest(kicks.survives, max_m_s, resolution_m_s)


def physics_push_row(
    job: Any, row: dict[str, Any], generator: Any, reference: Reference
) -> dict[str, Any]:
    """A push job with a physics mode (:func:`zmpbench.bench.evaluate`): the pattern, the
    largest kick it survives in physics (``kick_max_m_s``, ``kick_trials``) and, for the
    same pattern, kick and bisection, on the cart-table in stabilizer mode
    (``kick_max_cart_table_m_s``, ``kick_cart_table_trials``: :mod:`zmpbench.push`),
    beside the kick's direction, phase, step and time. Anything that fails is the row's
    failure, with the reason."""
    from zmpbench.loop import bisect_largest
    from zmpbench.push import StabilizerKicks, push_identity
    from zmpbench.robots.stabilizer import STABILIZER_ID, STABILIZER_VERSION
    from zmpbench.runner import run

    push = job.push
    t_s, direction = push_identity(row, reference, push)
    row["stabilizer"] = (
        "open" if job.physics == "open" else f"{STABILIZER_ID}-v{STABILIZER_VERSION}"
    )
    t0 = time.perf_counter()
    pattern = run(generator, reference, job.model)
    row.update(preview_samples=pattern.preview_samples, extras=pattern.extras)
    if not pattern.ok:
        row.update(status=pattern.status, error=pattern.error)
        return row
    try:
        cart = StabilizerKicks(pattern, reference, job.model, job.k_xi, t_s, direction)
        cart_max, cart_trials = math.nan, 0
        if cart.calm_ok:
            cart_max, cart_trials = bisect_largest(cart.survives, push.max_m_s, push.resolution_m_s)
        tick = first_tick_at(t_s, job.model.dt_s)
        com = pattern.com[:, 0, :]
        kicks = PhysicsKicks(com, reference, job.model, job.robot, tick, direction, job.physics)
        if not kicks.calm_ok:
            row.update(status="failed", error="physics: the undisturbed walk falls")
            return row
        kick_max, trials = bisect_largest(kicks.survives, push.max_m_s, push.resolution_m_s)
    except Exception as exc:
        row.update(status="failed", error=f"physics: {type(exc).__name__}: {exc}")
        return row
    row.update(
        status="ok",
        kick_max_m_s=kick_max,
        kick_trials=trials,
        kick_max_cart_table_m_s=cart_max,
        kick_cart_table_trials=cart_trials,
        compute_ms=(time.perf_counter() - t0) * 1e3,
        extras={
            **pattern.extras,
            "kick_bracket_m_s": [push.max_m_s, push.resolution_m_s],
            "unstable_trials": kicks.unstable,
            "wholebody_ms": kicks.body.seconds * 1e3,
        },
    )
    return row
