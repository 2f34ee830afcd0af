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

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zmpbench.disturbances import Disturbances
from zmpbench.errors import GeneratorFailure
from zmpbench.model import CartTable
from zmpbench.projection import nearest_on_boundary, projector_of
from zmpbench.reference import Reference
from zmpbench.viability import Viability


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
#: stabilizer mode: ticks timed together (a power of 2), each getting their mean time
TIMED_CHUNK = 64

#: a fall: the plant's CoM further than this [m] from the pattern's (2-D norm)
FALL_M = 1.0

#: a controller: (tick k, measured state (3, 2)) -> (ZMP command (2,), plan state (3, 2))
Controller = Callable[[int, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class DcmLaw:
    """The DCM stabilizer's law over a pattern, applied in scalars on the per-tick path:
    p_cmd(k) = p_plan(k) + gain (xi - xi_plan(k)), xi = c + c'/w (docs/methods.md#closed-loop).

    plan : (n, 3, 2) the pattern; w : the design model's w [1/s]; gain = 1 + k_xi / w.
    """

    plan: np.ndarray
    w: float
    w2: float
    gain: float

    def arrays(self) -> tuple[list, list, list]:
        """(c_plan, p_plan, xi_plan), each n rows of (x, y) as Python floats (computed once
        per law: a bisection runs many loops on one)."""
        return self._lists

    @functools.cached_property
    def _lists(self) -> tuple[list, list, list]:
        c, v, a = self.plan[:, 0], self.plan[:, 1], self.plan[:, 2]
        return c.tolist(), (c - a / self.w2).tolist(), (c + v / self.w).tolist()


@dataclass
class LoopRecord:
    """What the loop recorded, one row per tick integrated: rows (m, 11) [c (2), c' (2),
    c'' (2), p_cmd (2), p_applied (2), saturated], plans (feedback: each tick's plan
    state (3, 2)), loop_ns (time of the plant per tick [ns]); fall_index or None."""

    rows: list
    plans: list
    loop_ns: list
    fall_index: int | None = None
    #: with a ``guide`` (:func:`close_loop`): the tick the loop was back on it, or None
    recovered_index: int | None = None

    def copy(self) -> LoopRecord:
        return LoopRecord(list(self.rows), list(self.plans), list(self.loop_ns), self.fall_index)


@dataclass(frozen=True)
class Guide:
    """The undisturbed loop a disturbed one is stopped against: ``states`` per tick
    (c_x, c_y, c'_x, c'_y) [m, m/s] of the undisturbed run (as many as it integrated);
    stray_m [m]: a CoM this far from it is a fall; recovered [m and m/s]: CoM and velocity
    this close are back on it (docs/methods.md#push-recovery)."""

    states: list
    stray_m: float = 1.0
    recovered: float = 1e-3
    #: half-planes per tick that the plant's DCM c + c'/w_p must satisfy for the run to be
    #: able to survive (:class:`Viability`), or None: from the kick's tick on, a DCM
    #: outside one stops the loop as a fall
    viable: Viability | None = None


@dataclass
class LoopState:
    """The loop at the start of tick ``k``, before that tick's kick: the plant's (c, c')
    per axis, the ZMP applied over the previous tick, the true states so far (what a delay
    reads) and the record so far: a loop resumed from it continues exactly."""

    k: int
    state: tuple[float, float, float, float]
    p_prev: tuple[float, float]
    history: list
    record: LoopRecord


def close_loop(
    reference: Reference,
    plant: Lipm,
    x0: np.ndarray,
    control: Controller | DcmLaw,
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

    control : a :data:`Controller` (feedback mode: the generator) or a :class:`DcmLaw`
    (stabilizer mode, computed here in scalars). Returns the record and the loop state
    where it stopped. Raises GeneratorFailure for a command that is not a finite (2,).
    guide : the undisturbed loop to stop against (a push bisection's trials,
    :class:`Guide`): after the kick's tick the loop stops as a fall where the plant's CoM
    strays beyond ``guide.stray_m`` from it, and as recovered (``recovered_index``) where
    its CoM and velocity are back within ``guide.recovered`` of it; from the kick's tick
    on, also as a fall where the plant's DCM leaves ``guide.viable`` (it can no longer
    survive, whatever the commands). projector : where the applied ZMP is held
    (:func:`zmpbench.projection.projector_for`; default the reference's polygons).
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
    if law is not None:
        c_plan, p_plan, xi_plan = law.arrays()
        w, gain = law.w, law.gain
    projector = projector or projector_of(reference)
    planes, segments = projector.planes, projector.segments
    if start is None:
        record = LoopRecord([], [], [])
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
    rows, loop_ns = record.rows, record.loop_ns
    clock = time.perf_counter_ns
    last = n if stop_at is None else stop_at
    guided_from = n if guide is None else (kick_at or 0) + 1
    viable = None if guide is None else guide.viable
    viable_from = n if viable is None else kick_at or 0
    if viable is not None:
        normals, viable = viable.normals, viable.bounds
    # stabilizer mode is timed over chunks of TIMED_CHUNK ticks (a clock per tick would
    # cost a tenth of what it measures; the median over chunks keeps a chunk in which the
    # process was preempted out); feedback mode per tick, less the generator's call
    t_start = clock()
    chunk = TIMED_CHUNK - 1
    k = k0
    for k in range(k0, last):
        if law is None:
            t0 = clock()
        if k == kick_at:
            vx += kx
            vy += ky
        if delay:  # the true states so far, what a delayed measurement reads
            history.append((cx, cy, vx, vy, wp2 * (cx - pxp), wp2 * (cy - pyp)))
        if k >= viable_from:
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
            if d2 > guide.stray_m * guide.stray_m:
                record.fall_index = k
                break
            if d2 < guide.recovered**2 and (vx - gvx) ** 2 + (vy - gvy) ** 2 < guide.recovered**2:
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
            qx, qy = p_plan[k]
            xx, xy = xi_plan[k]
            zx, zy = qx + gain * (mx + mvx / w - xx), qy + gain * (my + mvy / w - xy)
            ox, oy = c_plan[k]
        else:
            if not delay:
                max_, may = wp2 * (cx - pxp), wp2 * (cy - pyp)
            t1 = clock()
            measured = np.array([[mx, my], [mvx, mvy], [max_, may]])
            command, plan = control(k, measured)
            t2 = clock()
            if command.shape != (2,):
                raise GeneratorFailure(f"tick {k}: the ZMP command has shape {command.shape}")
            zx, zy = command.tolist()
            if not (math.isfinite(zx) and math.isfinite(zy)):
                raise GeneratorFailure(f"tick {k}: the ZMP command {command!r} is not finite")
            ox, oy = plan[0].tolist()
            record.plans.append(plan)
        if (cx - ox) * (cx - ox) + (cy - oy) * (cy - oy) > FALL_M * FALL_M:
            record.fall_index = k
            if law is None:
                record.plans.pop()
            break
        px, py, moved = zx, zy, False  # the projection: the command, if inside
        for nx, ny, h in planes[k]:
            if nx * zx + ny * zy > h:
                px, py = nearest_on_boundary(segments[k], zx, zy)
                moved = True
                break
        dx, dy = cx - px, cy - py
        rows.append((cx, cy, vx, vy, wp2 * dx, wp2 * dy, zx, zy, px, py, moved))
        cx, vx = px + dx * ch + vx * shw, dx * wsh + vx * ch
        cy, vy = py + dy * ch + vy * shw, dy * wsh + vy * ch
        pxp, pyp = px, py
        if law is None:
            loop_ns.append(clock() - t0 - (t2 - t1))
        elif k & chunk == chunk:  # each tick of the chunk gets its mean
            t0 = clock()
            ticks = len(rows) - len(loop_ns)
            loop_ns.extend([(t0 - t_start) / ticks] * ticks)
            t_start = t0
    if law is not None and len(rows) > len(loop_ns):  # the ticks after the last chunk
        ticks = len(rows) - len(loop_ns)
        loop_ns.extend([(clock() - t_start) / ticks] * ticks)
    return record, LoopState(last, (cx, cy, vx, vy), (pxp, pyp), history, record)


def kick_tick(reference: Reference, disturbances: Disturbances) -> int | None:
    """The first tick with t >= T of the scenario's kick, or None without one."""
    if disturbances.kick_t_s is None:
        return None
    return int(math.ceil(disturbances.kick_t_s / reference.dt_s - 1e-9))
