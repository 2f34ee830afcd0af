"""What the closed loop (:func:`zmpbench.plant.close_loop`) works from and keeps: the DCM
stabilizer's law over a pattern in per-tick Python floats, the record of a run, the guide a
push trial is stopped against, and a saved loop state to resume from
(docs/methods.md#closed-loop).
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass, field

import numpy as np

from zmpbench.viability import Viability

#: a fall: the plant's CoM further than this [m] from the pattern's (2-D norm)
FALL_M = 1.0
#: the columns of a :class:`LoopRecord`'s table
WIDTH = 15
#: one tick's row of a :class:`LoopRecord`: c, c', p_cmd, p_applied (x, y each), saturated
ROW = struct.Struct("9d")
#: a feedback tick's plan state in its row, after :data:`ROW`
PLAN = struct.Struct("6d")
#: the bytes of a record's row
STRIDE = 8 * WIDTH
#: ticks timed together (a power of 2), each getting their mean time
TIMED_CHUNK = 64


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

    @functools.cached_property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p_plan (n, 2), xi_plan (n, 2) and the square c_plan -/+ FALL_M / 2 (n, 4)
        (x_lo, x_hi, y_lo, y_hi), inside which the CoM cannot have fallen (no 2-D norm to
        take)."""
        c, v, a = self.plan[:, 0], self.plan[:, 1], self.plan[:, 2]
        half = 0.5 * FALL_M
        square = np.column_stack([c[:, 0] - half, c[:, 0] + half, c[:, 1] - half, c[:, 1] + half])
        return c - a / self.w2, c + v / self.w, square

    def tick_rows(self, start: int = 0, stop: int | None = None) -> list:
        """Per tick from ``start`` to ``stop``, a tuple of Python floats: p_plan (x, y),
        xi_plan (x, y) and the square (:attr:`arrays`). Zipped from the columns' lists: no
        array built and converted."""
        p, xi, square = (a[start:stop] for a in self.arrays)
        columns = (p[:, 0], p[:, 1], xi[:, 0], xi[:, 1], *square.T)
        return list(zip(*(column.tolist() for column in columns), strict=True))

    @functools.cached_property
    def ticks(self) -> list:
        """:meth:`tick_rows` of every tick (computed once per law: a bisection runs many
        loops on one)."""
        return self.tick_rows()


@dataclass
class LoopRecord:
    """What the loop recorded: ``table`` (n, 15) of which ``ticks`` rows are filled, one per
    tick integrated [c (2), c' (2), p_cmd (2), p_applied (2), saturated (1.0 or 0.0), and
    in feedback mode the tick's plan state (6: c, c', c'' per axis, row-major)]; loop_ns
    (the loop's own time per tick [ns]); step_ns (feedback: each call of the generator
    [ns]); fall_index or None; omega2 : the plant's w^2, for c'' = w^2 (c - p_applied)."""

    table: np.ndarray
    omega2: float
    ticks: int = 0
    loop_ns: list = field(default_factory=list)
    step_ns: list = field(default_factory=list)
    fall_index: int | None = None
    #: with a ``guide`` (:func:`close_loop`): the tick the loop was back on it, or None
    recovered_index: int | None = None

    @classmethod
    def empty(cls, n: int, omega2: float) -> LoopRecord:
        """A record of ``n`` ticks, none filled."""
        return cls(np.empty((n, WIDTH)), omega2)

    @property
    def rows(self) -> np.ndarray:
        """(ticks, 9) the rows filled, without the plans."""
        return self.table[: self.ticks, :9]

    @property
    def plans(self) -> np.ndarray:
        """(ticks, 3, 2) the plan states of the rows filled (feedback mode)."""
        return self.table[: self.ticks, 9:].reshape(-1, 3, 2)

    def copy(self) -> LoopRecord:
        return LoopRecord(
            self.table.copy(), self.omega2, self.ticks, list(self.loop_ns), list(self.step_ns),
            self.fall_index,
        )  # fmt: skip

    def timed(self, ticks: int, elapsed_ns: float) -> None:
        """The ticks up to ``ticks`` not yet timed each get the mean of ``elapsed_ns``."""
        untimed = ticks - len(self.loop_ns)
        if untimed > 0:
            self.loop_ns.extend([elapsed_ns / untimed] * untimed)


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
