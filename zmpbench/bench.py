"""One benchmark job -> one results row.

A job is one generator with one parameter set on one scenario. ``evaluate`` builds its
reference, runs the generator through :func:`zmpbench.runner.run`, takes every metric
against the exact solution of the same reference and returns one row. Nothing a
generator does can make ``evaluate`` raise: it returns a failed row. Where jobs run is
:mod:`zmpbench.executors`; which jobs run, and where rows go, :mod:`zmpbench.campaign`.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from zmpbench import __version__
from zmpbench.disturbances import KINDS, Disturbances
from zmpbench.errors import MissingDependency, OutOfReach, ParameterError, ZmpBenchError
from zmpbench.generators.base import zero_kinds
from zmpbench.generators.exact import exact_com
from zmpbench.loop import run_loop
from zmpbench.loopmodes import DEFAULT_K_XI
from zmpbench.machine import this_machine
from zmpbench.metrics import (
    closed_loop_metrics,
    repeated_timing,
    ticks_of,
    timing_metrics,
    trajectory_metrics,
)
from zmpbench.model import CartTable
from zmpbench.planfiles import register_plan_file
from zmpbench.plant import Lipm
from zmpbench.push import Push, push_row
from zmpbench.reference import Reference
from zmpbench.registry import make
from zmpbench.results import params_json, run_key
from zmpbench.robots.swing import CLEARANCE_M
from zmpbench.runner import PARAMETER_ERROR, check_preview, run
from zmpbench.scenarios import get_scenario, parse_scenario, scenario_disturbances
from zmpbench.shared import shared
from zmpbench.trajectory import Trajectory, save_trajectory


@dataclass(frozen=True)
class Job:
    """One benchmark run: generator ``generator`` with ``params`` on ``scenario``."""

    experiment: str
    scenario: str
    generator: str
    params: dict[str, Any] = field(default_factory=dict)
    model: CartTable = field(default_factory=CartTable)
    trajectory_dir: str | None = None
    #: runs of the job whose times are combined (medians, IQR); not part of the key
    repeats: int = 1
    #: the file of a plan-file scenario ('file:STEM-HASH:...'), absolute, else None: a
    #: process that has not loaded it (fresh interpreter, Dask worker) reads it from there
    plan_file: str | None = None
    #: the robot the pattern is also executed on (:mod:`zmpbench.robots`: the multibody
    #: columns), or None
    robot: str | None = None
    #: the swing feet's clearance [m] of the whole-body evaluation on ``robot``
    #: (:mod:`zmpbench.robots.swing`); in the key where it is not the default
    swing_clearance_m: float = CLEARANCE_M
    #: the model the generator is set up with where it differs from ``model``, the model
    #: it is measured on (model-error experiments), else None
    design_model: CartTable | None = None
    #: the loop mode (:data:`zmpbench.loop.LOOP_MODES`): "open" is the runner's
    loop: str = "open"
    #: the DCM stabilizer's gain [1/s] (stabilizer mode)
    k_xi: float = DEFAULT_K_XI
    #: run in a fresh interpreter rather than a forked child (memory experiments: a
    #: fresh interpreter's peak memory is one run's, imports included); not in the key
    fresh_process: bool = False
    #: run one at a time on a core of its own (timing experiments; see
    #: :mod:`zmpbench.executors`); not in the key
    exclusive: bool = False
    #: the pattern is also executed on ``robot`` in MuJoCo in this mode ('open' or
    #: 'admittance', :mod:`zmpbench.robots.physics`: the physics columns), or None
    physics: str | None = None
    #: a push-recovery job's kick (:class:`zmpbench.push.Push`: its largest survived
    #: speed by bisection), or None
    push: Push | None = None

    @property
    def key(self) -> str:
        """The run key; a robot, a swing clearance other than the default, a design model, a
        closed loop, a stabilizer gain other than the default and a push enter its parameters
        slot as reserved '@' entries, so rows that differ only by them never share a key (an
        open-loop key is as before)."""
        params = dict(self.params)
        if self.robot is not None:
            params["@robot"] = self.robot
            if self.swing_clearance_m != CLEARANCE_M:
                params["@swing_clearance_m"] = self.swing_clearance_m
        if self.design_model is not None:
            params["@design_com_height_m"] = self.design_model.com_height_m
        if self.loop != "open":
            params["@loop"] = self.loop
            if self.loop == "stabilizer" and self.k_xi != DEFAULT_K_XI:
                params["@k_xi"] = self.k_xi
        if self.physics is not None:
            params["@physics"] = self.physics
        if self.push is not None:
            params["@push"] = self.push.text
        return run_key(self.experiment, self.scenario, self.generator, params, __version__)

    def __hash__(self) -> int:
        return hash(self.key)


@functools.lru_cache(maxsize=64)
def reference_and_exact(scenario: str, model: CartTable) -> tuple[Reference, np.ndarray]:
    """The scenario's reference and the exact CoM states on it (cached per process)."""
    reference = get_scenario(scenario, model.dt_s)
    states, _ = exact_com(model, reference.zmp)
    return reference, states


def base_row(job: Job) -> dict[str, Any]:
    """The identity columns of a job's results row."""
    machine = this_machine()
    return {
        "experiment": job.experiment,
        "scenario": job.scenario,
        "generator": job.generator,
        "params": params_json(job.params),
        "dt_s": job.model.dt_s,
        "com_height_m": job.model.com_height_m,
        "design_com_height_m": (job.design_model or job.model).com_height_m,
        "robot": job.robot,
        "swing_clearance_m": job.swing_clearance_m if job.robot is not None else None,
        "loop": job.loop,
        "zmpbench_version": __version__,
        "machine": machine.id,
        "machine_info": machine.describe(),
        "measured_at": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "run_key": job.key,
    }


def failed_row(job: Job, message: str) -> dict[str, Any]:
    """The row of a job that could not complete."""
    return {**base_row(job), "status": "failed", "error": message}


def repeat_runs(
    job: Job,
    reference: Reference,
    first: Trajectory,
    again: Callable[[], Trajectory] | None = None,
) -> dict[str, Any]:
    """Run ``job`` ``job.repeats - 1`` more times, a fresh generator on the same reference
    each time (``again``: a closed loop's run; default the open loop's), and return the
    time columns over all its runs (median of each run's value, IQRs:
    :func:`zmpbench.metrics.repeated_timing`) and the run's extras.

    Every repeat must reproduce the first run's trajectory bit for bit; one that does not,
    or fails, is a determinism failure, recorded in ``extras["determinism"]`` (the other
    metrics are the first run's).
    """
    duration_s = ticks_of(first) * job.model.dt_s
    if again is None:
        design = job.design_model or job.model
        again = lambda: run(make(job.generator, **job.params), reference, design)  # noqa: E731
    times = [timing_metrics(first, duration_s)]
    problems: list[str] = []
    for i in range(1, job.repeats):
        traj = again()
        if not traj.ok:
            problems.append(f"repeat {i}: {traj.status}: {traj.error}")
            continue
        times.append(timing_metrics(traj, duration_s))
        same_claim = (traj.zmp_claimed is None) == (first.zmp_claimed is None) and (
            traj.zmp_claimed is None or np.array_equal(traj.zmp_claimed, first.zmp_claimed)
        )
        if not (np.array_equal(traj.com, first.com) and same_claim):
            diff = float(np.abs(traj.com - first.com).max())
            problems.append(f"repeat {i}: trajectory differs from the first run by {diff:.3g}")
    out: dict[str, Any] = repeated_timing(times)
    if problems:
        out["extras"] = {**first.extras, "determinism": problems}
    return out


def evaluate(job: Job) -> dict[str, Any]:
    """Run one job and return its results row (status 'failed' on any error, 'skipped'
    when an optional dependency is missing)."""
    row = base_row(job)
    try:
        if job.plan_file is not None:  # a plan-file scenario: known here by its file
            register_plan_file(job.plan_file, expected=job.scenario)
        reference, exact_states = reference_and_exact(job.scenario, job.model)
        if job.robot is not None:  # a missing robots extra: a skipped row
            from zmpbench.robots import require_robot

            require_robot(job.robot)
            if job.physics is not None:  # no mujoco: skipped; a stride out of reach
                from zmpbench.robots.physics import check_physics

                check_physics(job.robot, reference.plan, job.physics)
        generator = make(job.generator, **job.params)
    except MissingDependency as exc:  # measured nothing: a later run here tries again
        row.update(status="skipped", error=str(exc))
        return row
    except OutOfReach as exc:  # a plan the robot cannot walk: so on every run
        row.update(status="unsupported", error=str(exc))
        return row
    except Exception as exc:
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        return row
    try:  # before set-up, where a long preview would cost (zmpbench.runner.check_preview)
        check_preview(generator, reference.n, job.design_model or job.model, job.scenario)
    except ParameterError as exc:
        row.update(status="failed", error=f"{PARAMETER_ERROR}{exc}")
        return row
    if job.push is not None and job.physics is not None:  # in physics, and on the cart-table
        from zmpbench.robots.kicks import physics_push_row

        return physics_push_row(job, row, generator, reference)
    if job.push is not None:  # the largest kick survived (zmpbench.push)
        return push_row(job, row, generator, reference, lambda: make(job.generator, **job.params))
    if job.loop != "open":
        return _evaluate_closed(job, row, generator, reference, exact_states)
    traj = run(generator, reference, job.design_model or job.model)
    row["n_samples"] = reference.n
    row["preview_samples"] = traj.preview_samples
    row["preview_s"] = traj.preview_samples * job.model.dt_s
    row["status"] = traj.status
    row["error"] = traj.error
    if traj.ok and generator.zero_by_construction:  # reports show these as such
        traj.extras["zero_by_construction"] = zero_kinds(generator.zero_by_construction)
    row["extras"] = traj.extras
    row["import_ms"] = traj.import_s * 1e3  # apart from setup_ms (zmpbench.runner)
    if traj.ok:
        try:
            row.update(trajectory_metrics(traj, reference, job.model, exact_states))
            if job.repeats > 1:
                row.update(repeat_runs(job, reference, traj))
        except Exception as exc:  # a metric failing on odd output is the generator's fault
            row.update(status="failed", error=f"metrics: {type(exc).__name__}: {exc}")
        series = {}
        if job.robot is not None and row["status"] == "ok" and job.physics is not None:
            from zmpbench.robots.execution import physics_row  # multibody and physics columns

            frames = job.trajectory_dir is not None  # a figure's run: a strip of frames too
            series = physics_row(
                traj, reference, job.model, job.robot, job.physics, row, frames=frames
            )
        elif job.robot is not None and row["status"] == "ok":  # the multibody columns
            from zmpbench.robots.evaluate import multibody_row

            series = multibody_row(
                traj, reference, job.model, job.robot, row, job.swing_clearance_m
            )
        if job.trajectory_dir is not None:
            row["trajectory_file"] = save_run_trajectory(traj, reference, job, series)
    return row


def _evaluate_closed(
    job: Job,
    row: dict[str, Any],
    generator: Any,
    reference: Reference,
    exact_states: np.ndarray,
) -> dict[str, Any]:
    """A closed-loop job's row (:mod:`zmpbench.loop`): the generator designed at the
    design model (default: the model), the plant at the model's height (or the scenario's
    ``height:H``); measured on the plant (:func:`zmpbench.metrics.closed_loop_metrics`)."""
    disturbances = scenario_disturbances(job.scenario)
    design = job.design_model or job.model
    if job.design_model is not None and disturbances.height_m is None:
        given = tuple(k for k in KINDS if k in (*disturbances.given, "height"))
        disturbances = replace(disturbances, height_m=job.model.com_height_m, given=given)
    traj = run_loop(generator, reference, design, job.loop, disturbances, job.k_xi)
    if job.loop == "feedback" and disturbances and traj.ok:
        traj.undisturbed_com = undisturbed_feedback(job, reference, design)
    row["n_samples"] = reference.n
    row["preview_samples"] = traj.preview_samples
    row["preview_s"] = traj.preview_samples * job.model.dt_s
    row["status"] = traj.status
    row["error"] = traj.error
    row["extras"] = traj.extras
    row["import_ms"] = traj.import_s * 1e3
    if traj.ok:
        try:
            omega = Lipm.of(design, disturbances.height_m).omega
            if job.repeats > 1:  # timed: feedback runs paired with open-loop ones
                paired_with_open_loop(job, traj, reference, design)
            row.update(closed_loop_metrics(traj, reference, design, omega, exact_states))
            if job.repeats > 1 and row["status"] == "ok":

                def again() -> Trajectory:
                    fresh = make(job.generator, **job.params)
                    out = run_loop(fresh, reference, design, job.loop, disturbances, job.k_xi)
                    return paired_with_open_loop(job, out, reference, design)

                row.update(repeat_runs(job, reference, traj, again))
        except Exception as exc:  # a metric failing on odd output is the generator's fault
            row.update(status="failed", error=f"metrics: {type(exc).__name__}: {exc}")
        if job.trajectory_dir is not None:
            series = {"plan_com_pos": traj.plan_com[:, 0], "zmp_cmd": traj.zmp_cmd}
            series["zmp_applied"] = traj.zmp_applied
            row["trajectory_file"] = save_run_trajectory(traj, reference, job, series)
    return row


def paired_with_open_loop(job: Job, traj: Any, reference: Reference, design: CartTable) -> Any:
    """A feedback-mode ``traj`` with ``added_s``: its driver's time less that of an
    open-loop run of the same generator made right after it (over as many ticks), so that
    what the loop adds is measured in one process at one time, not as the difference of
    two jobs' rows. Stabilizer mode measures it directly (its pattern is that run)."""
    if job.loop == "feedback" and traj.ok and traj.driver_s is not None:
        opened = run(make(job.generator, **job.params), reference, design)
        if opened.ok and opened.driver_s is not None:
            traj.added_s = traj.driver_s - opened.driver_s * traj.ticks / reference.n
    return traj


def undisturbed_feedback(job: Job, reference: Reference, design: CartTable) -> np.ndarray | None:
    """The CoM (n, 2) [m] of ``job``'s generator in feedback mode on its walk without any
    disturbance (on the design model's plant), or None where that run fails: the same for
    every disturbance of the walk, so computed once per local run (:mod:`zmpbench.shared`)."""
    try:
        calm = str(replace(parse_scenario(job.scenario), disturbances=Disturbances()))
    except ZmpBenchError:
        calm = None

    def compute() -> np.ndarray | None:
        fresh = make(job.generator, **job.params)
        base = run_loop(fresh, reference, design, "feedback", Disturbances(), job.k_xi)
        return base.com[:, 0].copy() if base.ok else None

    if calm is None:
        return compute()
    key = json.dumps(
        ["undisturbed feedback", job.generator, job.params, calm, repr(design)], sort_keys=True
    )
    return shared(key, compute)[0]


def save_run_trajectory(
    traj: Trajectory, reference: Reference, job: Job, series: dict | None = None
) -> str:
    """Save a run's trajectory under ``job.trajectory_dir``, named after its run key
    (``series``: further (n, 2) series of the run, :func:`zmpbench.trajectory.save_trajectory`)."""
    digest = hashlib.sha1(job.key.encode()).hexdigest()[:12]
    path = Path(job.trajectory_dir) / f"{job.generator}-{digest}.npz"
    meta = {
        "generator": job.generator,
        "params": job.params,
        "scenario": job.scenario,
        "extras": traj.extras,
    }
    save_trajectory(path, traj, reference.zmp, meta, series)
    return path.name
