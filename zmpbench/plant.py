"""The plant of the closed loop: the LIPM with the applied ZMP held inside the feet.

Per axis c'' = w^2 (c - p), w = sqrt(g / H) with the plant's own CoM height H (which may
differ from the height the generators are designed at, ``height:H``). The applied ZMP p is
held over each control tick T and the motion is integrated exactly (both axes at once):

    c+  = p + (c - p) cosh(wT) + (c'/w) sinh(wT)
    c'+ = (c - p) w sinh(wT) + c' cosh(wT)

p is the Euclidean projection of the commanded ZMP onto the support polygon of the tick
(the convex hull of the feet in contact, as the reference carries it): the centre of
pressure cannot leave the feet. :func:`close_loop` runs the plant in the loop, tick by
tick: the kick, the measurement (delay, noise), the command, the fall check, the
projection and the integration. See ``docs/methods.md#the-plant``.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zmpbench.disturbances import Disturbances
from zmpbench.errors import GeneratorFailure
from zmpbench.linearloop import track
from zmpbench.looprecord import (
    FALL_M,
    PLAN,
    ROW,
    STRIDE,
    TIMED_CHUNK,
    DcmLaw,
    Guide,
    LoopRecord,
    LoopState,
)  # fmt: skip
from zmpbench.model import CartTable
from zmpbench.projection import SupportProjector, halfplane_projection, projector_of
from zmpbench.reference import Reference
from zmpbench.runner import check_tick


@dataclass(frozen=True)
class Lipm:
    """The linear inverted pendulum with the ZMP held over each tick.

    com_height_m : the plant's CoM height H [m]; gravity [m/s^2]; dt_s : the tick T [s].
    """

    com_height_m: float
    gravity: float
    dt_s: float

    @classmethod
    def of(cls, model: CartTable, com_height_m: float | None = None) -> Lipm:
        """The plant of ``model`` (its gravity and period), at ``com_height_m`` if given."""
        height = model.com_height_m if com_height_m is None else com_height_m
        return cls(float(height), model.gravity, model.dt_s)

    @property
    def omega(self) -> float:
        """w = sqrt(g / H) [1/s]."""
        return math.sqrt(self.gravity / self.com_height_m)

    @property
    def omega2(self) -> float:
        """w^2 = g / H [1/s^2]."""
        return self.gravity / self.com_height_m

    def transition(self) -> tuple[float, float, float]:
        """(cosh(wT), sinh(wT), w) of one tick."""
        wT = self.omega * self.dt_s
        return math.cosh(wT), math.sinh(wT), self.omega

    def step(self, c: np.ndarray, v: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity (2,) after one tick from c, v (2,) [m, m/s] with p (2,)
        [m] held (the exact solution above)."""
        ch, sh, w = self.transition()
        d = c - p
        return p + d * ch + v * (sh / w), d * (w * sh) + v * ch

    def simulate(self, c0: np.ndarray, v0: np.ndarray, p: np.ndarray) -> np.ndarray:
        """States (n + 1, 2, 2) [[c, c'] per axis] from c0, v0 (2,) under p (n, 2) held
        over each of n ticks."""
        p = np.asarray(p, dtype=float)
        out = np.empty((p.shape[0] + 1, 2, 2))
        c, v = np.asarray(c0, dtype=float), np.asarray(v0, dtype=float)
        out[0] = c, v
        for k in range(p.shape[0]):
            c, v = self.step(c, v, p[k])
            out[k + 1] = c, v
        return out


# -- the plant in the loop ---------------------------------------------------------------


@dataclass(frozen=True)
class Feedback:
    """A generator closing the loop (feedback mode): at tick k the loop calls
    ``step(window(k), **inputs(k))`` with ``state=`` the measured state (3, 2) added to the
    inputs, and reads its answer (plan state (3, 2), ZMP command (2,)), which it converts
    and checks. ``inputs`` None: the generator receives the state alone, and the loop calls
    ``step(window(k), state=...)`` without building the inputs (:meth:`of`)."""

    step: Callable[..., tuple[object, object]]
    window: Callable[[int], np.ndarray]
    inputs: Callable[[int], dict] | None

    @classmethod
    def of(cls, generator, ticks) -> Feedback:
        """``generator``'s feedback on its :class:`zmpbench.runner.OnlineTicks`."""
        return cls(generator.step, ticks.window, None if ticks.state_alone else ticks.inputs)


#: the measured state (3, 2) [c, c', c''] handed to a generator, row-major
STATE = struct.Struct("6d")
#: the arrays a feedback tick's answer is used as without conversion
ndarray, F8 = np.ndarray, np.dtype(np.float64)


def close_loop(
    reference: Reference,
    plant: Lipm,
    x0: np.ndarray,
    control: Feedback | DcmLaw,
    disturbances: Disturbances,
    seed: int,
    start: LoopState | None = None,
    stop_at: int | None = None,
    guide: Guide | None = None,
    projector=None,
) -> tuple[LoopRecord, LoopState]:
    """Run the loop from tick 0 (``x0`` (3, 2) the plant's initial state) or from
    ``start``, up to the end or to ``stop_at``: per tick, the kick, the measurement (delay,
    noise), the command, the fall check, the projection and the exact integration.

    control : a :class:`Feedback` (feedback mode: the generator) or a :class:`DcmLaw`
    (stabilizer mode, computed here in scalars). Returns the record and the loop state
    where it stopped. Raises GeneratorFailure for a plan that is not a (3, 2) state or a
    command that is not a finite (2,).
    guide : the undisturbed loop to stop against (a push bisection's trials,
    :class:`Guide`): after the kick's tick the loop stops as a fall where the plant's CoM
    strays beyond ``guide.stray_m`` from it, and as recovered (``recovered_index``) where
    its CoM and velocity are back within ``guide.recovered`` of it; from the kick's tick
    on, also as a fall where the plant's DCM leaves ``guide.viable`` (it can no longer
    survive, whatever the commands). projector : where the applied ZMP is held
    (:func:`zmpbench.projection.projector_for`; default the reference's polygons).

    The loop's own time per tick (``record.loop_ns``, docs/methods.md#closed-loop): in
    stabilizer mode over chunks of :data:`TIMED_CHUNK` ticks, each tick getting its
    chunk's mean; in feedback mode per tick, from the generator's return to the reading of
    the next tick's inputs (the window and inputs and the call are not the loop's own
    time). Stabilizer mode without noise or delay runs its ticks on the path of
    :func:`zmpbench.linearloop.track` (its unsaturated runs solved at once, each run and
    span timed as a whole), the same loop to rounding.
    """
    n = reference.n
    ch, sh, wp = plant.transition()
    wp2, shw, wsh = wp * wp, sh / wp, wp * sh
    delay = disturbances.delay_ticks
    kick_at = kick_tick(reference, disturbances)
    kx, ky = disturbances.kick_m_s
    noise = None
    if disturbances.noisy:
        draws = np.random.default_rng(seed).standard_normal((n, 4))
        noise = (draws * np.repeat([disturbances.noise_m, disturbances.noise_m_s], 2)).tolist()
    law = control if isinstance(control, DcmLaw) else None
    projector = projector or projector_of(reference)
    if start is None:
        record = LoopRecord.empty(n, wp2)
        cx, cy = float(x0[0, 0]), float(x0[0, 1])
        vx, vy = float(x0[1, 0]), float(x0[1, 1])
        pxp, pyp = cx - float(x0[2, 0]) / wp2, cy - float(x0[2, 1]) / wp2  # x0's c''
        history: list = []
        k0 = 0
    else:
        record = start.record.copy()
        (cx, cy, vx, vy), (pxp, pyp) = start.state, start.p_prev
        history, k0 = list(start.history), start.k
        if delay and len(history) < k0:
            raise ValueError("a delayed loop resumes only from a state saved with a delay")
    last = n if stop_at is None else stop_at
    guided_from = n if guide is None else (kick_at or 0) + 1
    viable = None if guide is None else guide.viable
    viable_from = n if viable is None else kick_at or 0
    if law is not None and not delay and noise is None and isinstance(projector, SupportProjector):
        plain_to = max(k0, min(last, guided_from, viable_from))  # no guide nor bounds yet
        (cx, cy, vx, vy, pxp, pyp), k0 = track(
            record, k0, plain_to, (cx, cy, vx, vy, pxp, pyp), law, projector,
            (ch, shw, wsh), kick_at, (kx, ky),
        )  # fmt: skip
    if viable is not None:
        normals, viable = viable.normals, viable.bounds
    if guide is not None:
        stray2, back2 = guide.stray_m * guide.stray_m, guide.recovered * guide.recovered
    if law is not None:
        plan, w, gain = law.plan, law.w, law.gain
    else:
        measured_all, put_state = np.empty((n, 3, 2)), STATE.pack_into
        array, f8, put_plan, steps = ndarray, F8, PLAN.pack_into, record.step_ns
        after_row = ROW.size  # the plan's bytes follow the row's
        step, window_at, inputs_at = control.step, control.window, control.inputs
    boxes, edges = projector.boxes, projector.edges
    table, put, fall2 = record.table, ROW.pack_into, FALL_M * FALL_M
    clock = time.perf_counter_ns
    chunk, gaps = TIMED_CHUNK - 1, []  # gaps: feedback, from one call's return to the next
    end = last if record.fall_index is None else k0  # k0: the fall's tick
    plan_ticks = law.ticks if law is not None and k0 < end else ()
    t_start = mark = clock()
    k = k0
    for k in range(k0, end):
        if k == kick_at:
            vx += kx
            vy += ky
        if delay:  # the true states so far, what a delayed measurement reads
            history.append((cx, cy, vx, vy, wp2 * (cx - pxp), wp2 * (cy - pyp)))
        if k >= viable_from:  # (push trials only, as the guide)
            xx, xy = cx + vx / wp, cy + vy / wp
            for (nx, ny), h in zip(normals, viable[k], strict=True):
                if nx * xx + ny * xy > h:
                    break
            else:
                h = None
            if h is not None:
                record.fall_index = k
                break
        if k >= guided_from:
            gx, gy, gvx, gvy = guide.states[k]
            d2 = (cx - gx) ** 2 + (cy - gy) ** 2
            if d2 > stray2:
                record.fall_index = k
                break
            if d2 < back2 and (vx - gvx) ** 2 + (vy - gvy) ** 2 < back2:
                record.recovered_index = k
                break
        if delay:
            mx, my, mvx, mvy, max_, may = history[k - delay if k >= delay else 0]
        else:
            mx, my, mvx, mvy = cx, cy, vx, vy
        if noise is not None:
            nx, ny, nvx, nvy = noise[k]
            mx, my, mvx, mvy = mx + nx, my + ny, mvx + nvx, mvy + nvy
        if law is not None:
            if not k & chunk and k != k0:  # each tick of a chunk gets its mean
                t1 = clock()
                record.timed(k, t1 - t_start)
                t_start = t1
            qx, qy, xx, xy, fx_lo, fx_hi, fy_lo, fy_hi = plan_ticks[k]
            zx, zy = qx + gain * (mx + mvx / w - xx), qy + gain * (my + mvy / w - xy)
            if not (fx_lo < cx < fx_hi and fy_lo < cy < fy_hi):
                ox, oy = plan[k, 0].tolist()
                if (cx - ox) * (cx - ox) + (cy - oy) * (cy - oy) > fall2:
                    record.fall_index = k
                    break
        else:
            if not delay:
                max_, may = wp2 * (cx - pxp), wp2 * (cy - pyp)
            put_state(measured_all, 48 * k, mx, my, mvx, mvy, max_, may)
            measured = measured_all[k]
            t1 = clock()
            gaps.append(t1 - mark)
            window = window_at(k)  # the window and inputs: not the loop's own time
            if inputs_at is None:
                t0 = clock()
                plan, command = step(window, state=measured)
            else:
                inputs = inputs_at(k)
                inputs["state"] = measured
                t0 = clock()
                plan, command = step(window, **inputs)
            mark = clock()
            steps.append(mark - t0)
            if type(plan) is array and type(command) is array and plan.dtype is command.dtype is f8:
                plan_rows, zmp = plan.tolist(), command.tolist()
            else:
                plan_rows, zmp = _checked(k, command, plan)
            try:
                (ox, oy), (qvx, qvy), (qax, qay) = plan_rows
                zx, zy = zmp
            except (TypeError, ValueError):  # a float array of another shape
                _checked(k, command, plan)  # names it
                raise
            if not (zx - zx == 0.0 and zy - zy == 0.0):  # inf or NaN
                raise GeneratorFailure(f"tick {k}: the ZMP command {command!r} is not finite")
            if (cx - ox) * (cx - ox) + (cy - oy) * (cy - oy) > fall2:
                record.fall_index = k
                break
            put_plan(table, STRIDE * k + after_row, ox, oy, qvx, qvy, qax, qay)
        x_lo, x_hi, y_lo, y_hi = boxes[k]  # the projection: the command, if inside
        if x_lo <= zx <= x_hi and y_lo <= zy <= y_hi:
            px, py, moved = zx, zy, False
        else:
            px, py, moved = halfplane_projection(edges[k], zx, zy)
        put(table, STRIDE * k, cx, cy, vx, vy, zx, zy, px, py, moved)
        dx, dy = cx - px, cy - py
        cx, vx = px + dx * ch + vx * shw, dx * wsh + vx * ch
        cy, vy = py + dy * ch + vy * shw, dy * wsh + vy * ch
        pxp, pyp = px, py
    else:
        k = max(k0, end)  # every tick integrated (none: k0 >= end)
    record.ticks = k
    if law is not None:
        record.timed(k, clock() - t_start)
    else:  # gap j + 1 is tick j's end and tick j + 1's start; the first's start, the end
        gaps.append(clock() - mark)  # and what a fall left are added to the last tick
        per_tick = gaps[1 : k - k0 + 1]
        if per_tick:
            per_tick[-1] += gaps[0] + sum(gaps[k - k0 + 1 :])
        record.loop_ns.extend(per_tick)
    return record, LoopState(last, (cx, cy, vx, vy), (pxp, pyp), history, record)


def _checked(k: int, command: object, plan: object) -> tuple[list, list]:
    """A feedback tick's answer that is not a float array plan and an array command
    (:func:`close_loop` tests that first) as lists of floats (plan (3, 2), command (2,)),
    or GeneratorFailure naming what is wrong."""
    try:
        plan = np.asarray(plan, dtype=float)
    except (TypeError, ValueError):
        check_tick(k, plan)
        raise
    if plan.shape != (3, 2):
        check_tick(k, plan)
    if command is None:
        raise GeneratorFailure(
            f"tick {k}: in feedback mode step() must return the ZMP command, got None"
        )
    command = np.asarray(command, dtype=float)
    if command.shape != (2,):
        raise GeneratorFailure(f"tick {k}: the ZMP command has shape {command.shape}")
    return plan.tolist(), command.tolist()


def first_tick_at(t_s: float, dt_s: float) -> int:
    """The first tick with t >= ``t_s`` [s] on a grid of ``dt_s`` [s] (a kick's tick)."""
    return int(math.ceil(t_s / dt_s - 1e-9))


def kick_tick(reference: Reference, disturbances: Disturbances) -> int | None:
    """The first tick with t >= T of the scenario's kick, or None without one."""
    if disturbances.kick_t_s is None:
        return None
    return first_tick_at(disturbances.kick_t_s, reference.dt_s)
