"""The metrics of docs/methods.md#metrics, per axis and as 2-D norms.

* model ZMP error: p_ref - (c - c''/w^2) from the emitted c and c'';
* realized ZMP error: p_ref - (c - D2c/(w^2 T^2)) with the central second difference of
  the emitted positions (what a robot tracking the CoM positions gets), interior samples;
* claimed ZMP error: p_ref - p_d for a generator that reports its own desired ZMP;
* consistency gap: |c'' - D2c/T^2| / w^2 [m of ZMP];
* CoM error: emitted c against the exact solution on the same reference;
* support violation: distance of the realized ZMP outside the active support polygon;
  for a generator that places its own footsteps (``mpc-stepping``) also against the
  polygons of the footsteps it chose (``support_violation_chosen_max_m``), with the
  largest distance of a chosen footstep from the planned one (``footstep_shift_max_m``);
* start offset: distance of the emitted initial CoM from the initial state the scenario
  gives (a generator that ignores a perturbed start shows it here);
* effort: RMS of the CoM jerk and max of the CoM acceleration (2-D norms), both taken
  from the emitted positions by finite differences, the motion the realized ZMP judges;
* time: per-tick and total compute of one run, and their medians and interquartile
  ranges over repeated runs (:func:`repeated_timing`).

Error columns are the 2-D norm over x and y per sample, then RMS or max over samples.

A closed-loop run (:mod:`zmpbench.loop`) is measured on the plant: its realized ZMP is the
ZMP the plant applied (the projected command, held over each tick) against the
reference, and :func:`closed_loop_metrics` adds survival, saturation, the DCM outside the
feet and the deviation from the same loop undisturbed (docs/methods.md#closed-loop).
"""

from __future__ import annotations

import numpy as np

from zmpbench.geometry import distance_outside
from zmpbench.model import CartTable
from zmpbench.reference import Reference
from zmpbench.trajectory import Trajectory

AXES = ("x", "y")


#: per-run time columns; with repeats each is the median over the runs
PER_RUN_TIMES = (
    "setup_ms",
    "compute_ms",
    "compute_ms_per_s",
    "step_us_median",
    "step_us_p99",
    "step_us_max",
    "driver_us_mean",
    "added_us_mean",
    "plant_us_median",
)
#: time columns whose spread over repeats is kept, as ``<name>_iqr``
SPREAD_TIMES = ("step_us_median", "compute_ms")


def position_acceleration(model: CartTable, c: np.ndarray) -> np.ndarray:
    """Acceleration (n - 2, 2) [m/s^2] of positions c (n, 2): D2c(k)/T^2 at k = 1 .. n - 2,
    D2c(k) = c(k+1) - 2 c(k) + c(k-1)."""
    return (c[2:] - 2.0 * c[1:-1] + c[:-2]) / model.dt_s**2


def position_jerk(model: CartTable, c: np.ndarray) -> np.ndarray:
    """Jerk (n - 3, 2) [m/s^3] of positions c (n, 2): D3c/T^3 between samples k and k + 1,
    D3c = c(k+2) - 3 c(k+1) + 3 c(k) - c(k-1), k = 1 .. n - 3.

    For a jerk-model trajectory (piecewise-constant jerk u) it is (u_{k-1} + 4 u_k +
    u_{k+1}) / 6 exactly (docs/methods.md#metrics, eq. (10.8)).
    """
    return (c[3:] - 3.0 * c[2:-1] + 3.0 * c[1:-2] - c[:-3]) / model.dt_s**3


def realized_zmp(model: CartTable, c: np.ndarray) -> np.ndarray:
    """ZMP (n - 2, 2) realized by positions c (n, 2) at samples 1 .. n - 2 [m]."""
    return c[1:-1] - position_acceleration(model, c) / model.omega2


def effort_metrics(model: CartTable, c: np.ndarray) -> dict[str, float]:
    """``jerk_rms_m_s3`` and ``acc_max_m_s2`` of positions c (n, 2), 2-D norms per sample."""
    jerk = np.linalg.norm(position_jerk(model, c), axis=1)
    acc = np.linalg.norm(position_acceleration(model, c), axis=1)
    return {"jerk_rms_m_s3": float(np.sqrt(np.mean(jerk**2))), "acc_max_m_s2": float(acc.max())}


def ticks_of(traj: Trajectory) -> int:
    """Ticks a run integrated: a closed loop's up to its fall, else every sample."""
    ticks = getattr(traj, "ticks", None)  # zmpbench.loop.ClosedLoopTrajectory
    return len(traj.t) if ticks is None else ticks


def timing_metrics(traj: Trajectory, duration_s: float) -> dict[str, float]:
    """The time columns of one run (:data:`PER_RUN_TIMES`; no per-tick ones offline):
    ``driver_us_mean`` is the driver's own time per tick (``Trajectory.driver_s``, the
    runner's or the closed loop's besides the generator's calls), the mean over the ticks,
    and ``added_us_mean`` what a closed loop adds per tick over the open-loop run
    (``ClosedLoopTrajectory.added_s``) where known.

    duration_s : simulated time [s] the run covers (n ticks of T), for compute_ms_per_s.
    """
    out = {"setup_ms": float(traj.setup_s * 1e3)}
    if traj.step_s is not None:
        us = traj.step_s * 1e6
        out["step_us_median"] = float(np.median(us))
        out["step_us_p99"] = float(np.percentile(us, 99))
        out["step_us_max"] = float(us.max())
        out["compute_ms"] = float((traj.setup_s + traj.step_s.sum()) * 1e3)
    else:
        out["compute_ms"] = float(traj.setup_s * 1e3)
    out["compute_ms_per_s"] = out["compute_ms"] / duration_s
    ticks = ticks_of(traj)
    if traj.driver_s is not None and ticks:  # the driver's own time, per tick integrated
        out["driver_us_mean"] = float(traj.driver_s / ticks * 1e6)
    added_s = getattr(traj, "added_s", None)
    if added_s is not None and ticks:  # what a closed loop adds over the open-loop run
        out["added_us_mean"] = float(added_s / ticks * 1e6)
    loop_s = getattr(traj, "loop_s", None)
    if loop_s is not None and len(loop_s):  # the closed loop's own time per tick
        out["plant_us_median"] = float(np.median(loop_s) * 1e6)
    return out


def repeated_timing(runs: list[dict[str, float]]) -> dict[str, float]:
    """Combine the :func:`timing_metrics` of repeated runs of one job.

    Each time column becomes the median over the runs of each run's value; ``repeats`` is
    the number of runs, and ``step_us_iqr`` and ``compute_ms_iqr`` the interquartile range
    (75th minus 25th percentile, linear interpolation) over the runs of each run's
    ``step_us_median`` and ``compute_ms``: NaN for a single run, which has no spread.
    """
    if not runs:
        raise ValueError("repeated_timing needs at least one run")
    out: dict[str, float] = {"repeats": len(runs)}
    for column in PER_RUN_TIMES:
        values = np.array([r[column] for r in runs if column in r])
        if values.size:
            out[column] = float(np.median(values))
    for column in SPREAD_TIMES:
        values = np.array([r[column] for r in runs if column in r])
        iqr = np.subtract(*np.percentile(values, [75, 25])) if values.size > 1 else np.nan
        if values.size:
            out[f"{column.removesuffix('_median')}_iqr"] = float(iqr)
    return out


def support_violation(reference: Reference, zmp: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Distance (m,) of zmp (m, 2) at sample indices ``index`` outside their support polygon."""
    out = np.zeros(zmp.shape[0])
    poly_of = reference.polygon_index[index]
    # the samples of each polygon, in sample order, found by one stable sort (a mask per
    # polygon would cost samples x polygons: a 500 s walk has 1,243 polygons)
    order = np.argsort(poly_of, kind="stable")
    ends = np.r_[np.flatnonzero(np.diff(poly_of[order])) + 1, order.size]
    start = 0
    for end in ends:
        sel = order[start:end]
        out[sel] = distance_outside(zmp[sel], reference.polygons[poly_of[sel[0]]])
        start = end
    return out


def chosen_reference(reference: Reference, footsteps: list) -> Reference | None:
    """The reference of ``reference``'s plan with its footsteps moved to ``footsteps``
    ((steps, 2) [m], where a generator that places its own footsteps put them, its
    extras' ``footsteps``), yaws and timing kept; None without a plan or for a count that
    differs from the plan's."""
    from dataclasses import replace

    from zmpbench.plans import Foot, build_reference

    plan = reference.plan
    if plan is None or len(footsteps) != len(plan.steps):
        return None
    steps = tuple(
        replace(s, foot=Foot(float(x), float(y), s.foot.yaw))
        for s, (x, y) in zip(plan.steps, footsteps, strict=True)
    )
    chosen = replace(plan, steps=steps)
    return build_reference(chosen, reference.dt_s, reference.convention or "ramped", "chosen")


def chosen_violation(traj: Trajectory, reference: Reference, zmp: np.ndarray, index) -> dict:
    """``support_violation_chosen_max_m``: the distance of ``zmp`` (at sample ``index``)
    outside the support polygons of the footsteps the generator chose (its extras'
    ``footsteps``), and ``footstep_shift_max_m``; {} for a generator that places none."""
    footsteps = traj.extras.get("footsteps")
    chosen = chosen_reference(reference, footsteps) if footsteps is not None else None
    if chosen is None or chosen.n != reference.n:
        return {}
    planned = np.array([s.foot.xy for s in reference.plan.steps])
    return {
        "support_violation_chosen_max_m": float(support_violation(chosen, zmp, index).max()),
        "footstep_shift_max_m": float(
            np.linalg.norm(np.asarray(footsteps, dtype=float) - planned, axis=1).max()
        ),
    }


def _stats(prefix: str, err: np.ndarray, out: dict) -> None:
    """RMS and max of an (m, 2) error per axis and of its 2-D norm."""
    norm = np.linalg.norm(err, axis=1)
    out[f"{prefix}_rms_m"] = float(np.sqrt(np.mean(norm**2)))
    out[f"{prefix}_max_m"] = float(norm.max())
    for i, axis in enumerate(AXES):
        out[f"{prefix}_rms_{axis}_m"] = float(np.sqrt(np.mean(err[:, i] ** 2)))
        out[f"{prefix}_max_{axis}_m"] = float(np.abs(err[:, i]).max())


def trajectory_metrics(
    traj: Trajectory, reference: Reference, model: CartTable, exact_com: np.ndarray | None
) -> dict[str, float]:
    """Every metric of a successful trajectory as a flat dict (see module docstring)."""
    out: dict[str, float] = {}
    zref = reference.zmp
    c = traj.com[:, 0, :]
    _stats("zmp", zref - model.zmp(traj.com), out)
    realized = realized_zmp(model, c)
    _stats("zmp_realized", zref[1:-1] - realized, out)
    if traj.zmp_claimed is not None:
        _stats("zmp_claimed", zref - traj.zmp_claimed, out)
    gap = np.abs(traj.com[1:-1, 2, :] - position_acceleration(model, c))
    out["consistency_max_m"] = float(np.linalg.norm(gap / model.omega2, axis=1).max())
    if exact_com is not None:
        _stats("com", c - exact_com[:, 0, :], out)
    out["start_offset_m"] = float(np.linalg.norm(traj.com[0, 0] - reference.x0[0]))
    if reference.polygon_index is not None:
        index = np.arange(1, reference.n - 1)
        viol = support_violation(reference, realized, index)
        out["support_violation_max_m"] = float(viol.max())
        out.update(chosen_violation(traj, reference, realized, index))
    out.update(effort_metrics(model, c))
    out.update(repeated_timing([timing_metrics(traj, reference.n * model.dt_s)]))
    return out


def closed_loop_metrics(
    traj, reference: Reference, model: CartTable, omega: float, exact_com: np.ndarray | None = None
) -> dict:
    """The closed-loop columns of a :class:`zmpbench.loop.ClosedLoopTrajectory`.

    omega : the plant's w [1/s] (its DCM is c + c'/w); exact_com : the exact solution's
    states (n, 3, 2) for the CoM error, or None. Over the ticks integrated (up to a
    fall): ``survived`` (:func:`zmpbench.loop.survived`), ``fall_time_s`` (NaN without a
    fall), ``zmp_saturated_frac`` (ticks whose command was projected),
    ``dcm_outside_max_m`` (the plant's DCM outside the tick's support polygon),
    ``zmp_realized_*`` (the applied ZMP against the reference, replacing the open-loop
    definition), ``support_violation_max_m`` of the applied ZMP (zero up to rounding),
    ``plant_us_median`` (the loop's own time per tick, docs/methods.md#closed-loop); with an
    undisturbed run, ``com_deviation_max_m`` (its CoM against this one's) and
    ``recovery_time_s`` (from the kick until the CoM stays within 5 mm of it; NaN without
    a kick or without recovery). Every other metric is the plant's where it did not fall
    (NaN after a fall).
    """
    from zmpbench.loop import RECOVERED_M, kick_tick, survived

    m = traj.ticks
    t = reference.t
    out: dict = {}
    if m == reference.n:
        out.update(trajectory_metrics(traj, reference, model, exact_com))
    else:
        out.update(repeated_timing([timing_metrics(traj, m * model.dt_s)]))
    out["loop"] = traj.loop
    out["survived"] = survived(traj, reference)
    out["fall_time_s"] = float(t[traj.fall_index]) if traj.fall_index is not None else np.nan
    out["zmp_saturated_frac"] = float(np.mean(traj.saturated[:m])) if m else np.nan
    if m:
        applied = traj.zmp_applied[:m]
        _stats("zmp_realized", reference.zmp[:m] - applied, out)
        index = np.arange(m)
        out["support_violation_max_m"] = float(support_violation(reference, applied, index).max())
        out.update(chosen_violation(traj, reference, applied, index))
        dcm = traj.com[:m, 0] + traj.com[:m, 1] / omega
        out["dcm_outside_max_m"] = float(support_violation(reference, dcm, index).max())
    if traj.undisturbed_com is not None and m:
        dev = np.linalg.norm(traj.com[:m, 0] - traj.undisturbed_com[:m], axis=1)
        out["com_deviation_max_m"] = float(dev.max())
        k = kick_tick(reference, traj.disturbances)
        out["recovery_time_s"] = np.nan
        if k is not None and m == reference.n and dev[-1] <= RECOVERED_M:
            away = np.flatnonzero(dev[k:] > RECOVERED_M)
            out["recovery_time_s"] = float((away[-1] + 1) * model.dt_s) if away.size else 0.0
    return out
