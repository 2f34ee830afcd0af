"""The closed-loop driver: the runner owns the plant (docs/methods.md#closed-loop).

Beside :mod:`zmpbench.runner` (the open loop, every generator on its own model), this
module closes the loop around :class:`zmpbench.plant.Lipm`: at each tick k the controller
sees the plant's measured state (with the scenario's noise and delay), commands a ZMP,
the command is projected onto the support polygon of the tick, and the plant integrates
exactly with the applied ZMP held over the tick. Two modes:

* ``stabilizer``: the generator's pattern, computed by the runner exactly as in open loop
  (any generator, online or offline, built-in or plugin), is tracked by the DCM law
  p_cmd = p_plan + (1 + k_xi / w)(xi - xi_plan) (Englsberger, Ott and Albu-Schaeffer,
  "Three-dimensional bipedal walking control based on divergent component of motion",
  IEEE T-RO 2015);
* ``feedback``: the generator itself receives the measured state each tick
  (``state=``, :mod:`zmpbench.generators.base`) and returns the ZMP command. A generator
  that does not receive ``"state"`` is not run in this mode: its result has the status
  :data:`UNSUPPORTED`, never ``failed``.

Failures are isolated as in the runner (:func:`zmpbench.runner.isolated`): nothing a
generator does makes :func:`run_loop` raise. Per-tick times count the generator's call
only (``step_s``); the loop's own cost per tick (plant, projection, stabilizer, the measured
state and the checks of the answer) is kept apart (``loop_s``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from zmpbench.disturbances import Disturbances, noise_seed, parse_disturbances
from zmpbench.errors import GeneratorFailure
from zmpbench.generators.base import Generator, OnlineGenerator, has_feedback
from zmpbench.loopmodes import DEFAULT_K_XI, LOOP_MODES, check_loop
from zmpbench.looprecord import DcmLaw, LoopRecord, LoopState
from zmpbench.model import CartTable
from zmpbench.plant import Feedback, Lipm, close_loop, kick_tick
from zmpbench.projection import projector_for
from zmpbench.reference import Reference
from zmpbench.runner import OnlineTicks, RunState, isolated, model_for, run
from zmpbench.trajectory import Trajectory
from zmpbench.viability import SURVIVE_POSITION_M, SURVIVE_VELOCITY_M_S

#: the status of a run in a mode the generator does not implement (feedback without
#: ``receives`` holding "state"): listed, with the reason, never a failure
UNSUPPORTED = "unsupported"
#: recovery: back within this distance [m] of the undisturbed loop's CoM
RECOVERED_M = 0.005


@dataclass
class ClosedLoopTrajectory(Trajectory):
    """A closed-loop run: ``com`` is the plant's state (n, 3, 2) [c, c', c''] with
    c'' = w_plant^2 (c - p_applied) over each tick, NaN from a fall on; the pattern and the
    ZMP series beside it.

    loop : "stabilizer" or "feedback"; plan_com : (n, 3, 2) the pattern (stabilizer: the
    open-loop run's states; feedback: each tick's returned plan); zmp_cmd, zmp_applied :
    (n, 2) the commanded and the applied (projected) ZMP [m], NaN from a fall on;
    saturated : (n,) whether the command was projected; fall_index : the tick of the fall
    or None; loop_s : (m,) the loop's own time per tick integrated [s];
    undisturbed_com : (n, 2) the CoM of the same loop without disturbances, or None (an
    undisturbed run); added_s : what the loop adds to the open-loop run over the ticks
    [s] (stabilizer mode: the loop's whole time, its pattern being that run; feedback
    mode: set by a caller that paired the run with an open-loop one), or None.
    """

    loop: str = "stabilizer"
    plan_com: np.ndarray | None = None
    zmp_cmd: np.ndarray | None = None
    zmp_applied: np.ndarray | None = None
    saturated: np.ndarray | None = None
    fall_index: int | None = None
    loop_s: np.ndarray | None = None
    undisturbed_com: np.ndarray | None = None
    disturbances: Disturbances = field(default_factory=Disturbances)
    added_s: float | None = None

    @property
    def ticks(self) -> int:
        """Ticks integrated (n without a fall)."""
        return len(self.t) if self.fall_index is None else self.fall_index


def run_loop(
    generator: Generator,
    reference: Reference,
    model: CartTable | None = None,
    loop: str = "stabilizer",
    disturbances: Disturbances | str | None = None,
    k_xi: float = DEFAULT_K_XI,
    seed: int | None = None,
    undisturbed: Generator | None = None,
) -> Trajectory:
    """Run ``generator`` on ``reference`` in closed loop; never raises for a failing one.

    model : the model every generator and the stabilizer are designed at (default as
    :func:`zmpbench.runner.run`); the plant is the same LIPM unless ``height:H``.
    disturbances : the run's (default: none), or their items as text
    ("kick@6.1:0.3,0+noise:0.001,0.01"); seed : of the measurement noise (default
    :func:`zmpbench.disturbances.noise_seed` of the reference's name).
    undisturbed : in feedback mode with disturbances, a fresh generator of the same
    parameters, run without them for ``undisturbed_com`` (stabilizer mode reuses the
    pattern); None: no comparison in feedback mode.
    Returns a :class:`ClosedLoopTrajectory`, or a Trajectory with status
    :data:`UNSUPPORTED` (feedback without it), ``failed`` or ``skipped``.
    """
    model = model_for(reference, model)
    if isinstance(disturbances, str):
        disturbances = parse_disturbances(disturbances.split("+"))
    disturbances = disturbances or Disturbances()
    check_loop(reference, loop, disturbances)
    if loop == "open":
        return run(generator, reference, model)
    seed = noise_seed(reference.name) if seed is None else seed
    if loop == "stabilizer":
        pattern = run(generator, reference, model)
        if not pattern.ok:
            return pattern
        return stabilize(pattern, reference, model, disturbances, k_xi, seed, compare=True)
    if not has_feedback(generator):
        name = getattr(generator, "id", None) or type(generator).__name__
        reason = f"{name} does not implement feedback (it does not receive the measured state)"
        return Trajectory(
            name, dict(generator.get_params()), reference.name, reference.t,
            np.full((reference.n, 3, 2), np.nan), None, reference.n - 1, float("nan"), None,
            UNSUPPORTED, reason,
        )  # fmt: skip
    out = _feedback(generator, reference, model, disturbances, seed)
    if disturbances and undisturbed is not None and out.ok:
        base = _feedback(undisturbed, reference, model, Disturbances(), seed)
        if base.ok:
            out.undisturbed_com = base.com[:, 0].copy()
    return out


def stabilize(
    pattern: Trajectory,
    reference: Reference,
    model: CartTable,
    disturbances: Disturbances,
    k_xi: float = DEFAULT_K_XI,
    seed: int = 0,
    compare: bool = True,
    start: LoopState | None = None,
) -> ClosedLoopTrajectory:
    """Track an open-loop ``pattern`` with the DCM stabilizer on the plant.

    p_plan = c_plan - c''_plan / w^2, xi = c + c'/w (w of the design ``model``) and
    p_cmd = p_plan + (1 + k_xi / w)(xi - xi_plan). The plant starts at the pattern's first
    state. compare : with disturbances, also track it undisturbed for ``undisturbed_com``
    (without any disturbance, ``height:H`` included, on the plant of the design model, as
    in feedback mode).
    start : a saved loop state to resume from (:func:`loop_state_at`), skipping the ticks
    before it (a bisection over kicks shares the undisturbed ticks before the kick).
    """
    t0 = time.perf_counter()
    law = DcmLaw(pattern.com, model.omega, model.omega2, 1.0 + k_xi / model.omega)
    plant = Lipm.of(model, disturbances.height_m)
    record, _ = close_loop(reference, plant, pattern.com[0], law, disturbances, seed, start)
    fields = {f: getattr(pattern, f) for f in Trajectory.__dataclass_fields__}
    fields.update(_series(record, reference.n, pattern.com), loop="stabilizer")
    # the loop over the pattern's driver: the law's set-up, the ticks and their series
    fields["added_s"] = time.perf_counter() - t0
    fields["driver_s"] = (pattern.driver_s or 0.0) + fields["added_s"]
    out = ClosedLoopTrajectory(**fields, disturbances=disturbances)
    if compare and disturbances:  # undisturbed: no disturbance, the design model's plant
        calm = Lipm.of(model)
        base, _ = close_loop(reference, calm, pattern.com[0], law, Disturbances(), seed)
        out.undisturbed_com = _series(base, reference.n, pattern.com)["com"][:, 0]
    return out


def _series(record: LoopRecord, n: int, plan: np.ndarray | None = None) -> dict:
    """A loop record as the arrays of a :class:`ClosedLoopTrajectory` (NaN from a fall):
    c'' = w_p^2 (c - p_applied) over each tick."""
    m = record.ticks
    rows = np.full((n, 9), np.nan)
    rows[:m] = record.rows
    c, p = rows[:, 0:2], rows[:, 6:8]
    com = np.stack([c, rows[:, 2:4], (c - p) * record.omega2], axis=1)
    if plan is None:
        plan = np.full((n, 3, 2), np.nan)
        plan[:m] = record.plans
    return {
        "com": com,
        "plan_com": plan,
        "zmp_cmd": rows[:, 4:6],
        "zmp_applied": p,
        "saturated": rows[:, 8] == 1.0,
        "fall_index": record.fall_index,
        "loop_s": np.array(record.loop_ns, dtype=float) * 1e-9,
    }


def _feedback(
    generator: Generator,
    reference: Reference,
    model: CartTable,
    disturbances: Disturbances,
    seed: int,
) -> Trajectory:
    """Feedback mode inside the runner's isolation."""

    def drive(state: RunState, t0: float) -> None:
        if not isinstance(generator, OnlineGenerator):
            raise GeneratorFailure(f"{state.name} is not online and has no feedback mode")
        state.setup_s = time.perf_counter() - t0
        state.preview = int(generator.preview(state.model))
        ticks = OnlineTicks(generator, state.name, reference, state.preview)
        generator.reset(reference.x0.copy(), reference.zmp[0].copy())
        start = time.perf_counter_ns()
        plant = Lipm.of(model, disturbances.height_m)
        projector = projector_for(reference, generator)  # a generator's own feet, if any
        control = Feedback.of(generator, ticks)
        record, _ = close_loop(
            reference, plant, reference.x0, control, disturbances, seed, projector=projector
        )
        step_ns = np.array(record.step_ns, dtype=float)
        series = _series(record, reference.n)
        driver_ns = time.perf_counter_ns() - start - step_ns.sum()  # the loop and the inputs
        state.com = series.pop("com")
        state.step_s = step_ns[: record.ticks] * 1e-9
        state.claimed = series["zmp_cmd"]
        state.fields = {"loop": "feedback", **series, "disturbances": disturbances}
        state.fields["driver_s"] = driver_ns * 1e-9

    return isolated(generator, reference, model, drive, ClosedLoopTrajectory)


def loop_state_at(
    pattern: Trajectory,
    reference: Reference,
    model: CartTable,
    k: int,
    k_xi: float = DEFAULT_K_XI,
    height_m: float | None = None,
) -> LoopState:
    """The undisturbed stabilizer loop on ``pattern`` at the start of tick ``k`` (before a
    kick there), to resume disturbed runs from (:func:`stabilize`'s ``start``): every kick
    at tick k shares the ticks before it."""
    law = DcmLaw(pattern.com, model.omega, model.omega2, 1.0 + k_xi / model.omega)
    base = Disturbances(height_m=height_m, given=("height",) if height_m else ())
    plant = Lipm.of(model, height_m)
    return close_loop(reference, plant, pattern.com[0], law, base, 0, stop_at=k)[1]


def largest_kick(
    pattern: Trajectory,
    reference: Reference,
    model: CartTable,
    t_s: float,
    direction: tuple[float, float],
    k_xi: float = DEFAULT_K_XI,
    max_m_s: float = 2.0,
    resolution_m_s: float = 0.01,
) -> tuple[float, int]:
    """The largest kick [m/s] along the unit ``direction`` at ``t_s`` that the stabilizer
    survives on ``pattern``, by bisection in [0, max_m_s] to ``resolution_m_s``, and the
    number of trials. The undisturbed loop up to the kick's tick is the same for every
    trial: it is run once (:func:`loop_state_at`) and each trial resumes from it, stopping
    at a fall. Returns max_m_s if that survives, 0 if no kick above the resolution does."""
    k = kick_tick(reference, parse_disturbances([f"kick@{t_s}:0,0"]))
    start = loop_state_at(pattern, reference, model, k, k_xi)

    def survives(speed: float) -> bool:
        kick = f"kick@{t_s}:{speed * direction[0]:.6g},{speed * direction[1]:.6g}"
        traj = stabilize(
            pattern, reference, model, parse_disturbances([kick]), k_xi, compare=False, start=start
        )
        return survived(traj, reference)

    return bisect_largest(survives, max_m_s, resolution_m_s)


def bisect_largest(
    survives: Callable[[float], bool], max_m_s: float, resolution_m_s: float
) -> tuple[float, int]:
    """The largest speed in [0, max_m_s] that ``survives`` (assumed monotone: a harder
    kick never survives where a softer one falls), to ``resolution_m_s``, and the number
    of trials: max_m_s if it survives, else the bracket [lo, hi] is halved until
    hi - lo <= resolution_m_s; lo survives (or is 0) and hi does not."""
    trials = 1
    if survives(max_m_s):
        return max_m_s, trials
    lo, hi = 0.0, max_m_s
    while hi - lo > resolution_m_s * (1 + 1e-9):
        mid = 0.5 * (lo + hi)
        trials += 1
        lo, hi = (mid, hi) if survives(mid) else (lo, mid)
    return lo, trials


def survived(traj: ClosedLoopTrajectory, reference: Reference) -> bool:
    """No fall, and at the end |c - p_final| <= 0.05 m and |c'| <= 0.05 m/s on both axes
    (p_final: the reference's last ZMP)."""
    if traj.fall_index is not None:
        return False
    c, v = traj.com[-1, 0], traj.com[-1, 1]
    return bool(
        np.all(np.abs(c - reference.zmp[-1]) <= SURVIVE_POSITION_M)
        and np.all(np.abs(v) <= SURVIVE_VELOCITY_M_S)
    )


__all__ = [
    "DEFAULT_K_XI",
    "LOOP_MODES",
    "UNSUPPORTED",
    "bisect_largest",
    "ClosedLoopTrajectory",
    "LoopState",
    "check_loop",
    "kick_tick",
    "largest_kick",
    "loop_state_at",
    "run_loop",
    "stabilize",
    "survived",
]
