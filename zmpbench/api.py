"""The Python API for one's own walk: what ``zmpbench`` exports besides the interface.

A walk of one's own goes plan -> reference -> generator -> trajectory -> metrics, figure::

    plan = zmpbench.load_footsteps("my-walk.toml")
    reference = zmpbench.build_reference(plan, dt_s=0.005, convention="ramped")
    trajectory = zmpbench.run(zmpbench.make("kajita-preview"), reference)
    metrics = zmpbench.evaluate(trajectory, reference)     # pandas Series
    zmpbench.plot(trajectory, reference, "my-walk.png")

:func:`evaluate` measures what a benchmark run measures (:mod:`zmpbench.metrics`, against
:mod:`zmpbench.generators.exact` on the same reference), so a row of one's own compares
with the results table's. :func:`describe` lists a generator's parameters. Nothing here
imports matplotlib until :func:`plot` draws.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from zmpbench.describe import describe_class, preview_text, support_text
from zmpbench.errors import ScenarioError, ZmpBenchError
from zmpbench.generators.base import Generator
from zmpbench.metrics import trajectory_metrics
from zmpbench.model import CartTable
from zmpbench.planfiles import load_footsteps, plan_name, save_footsteps
from zmpbench.plans import FootstepPlan
from zmpbench.plans import build_reference as _sample_plan
from zmpbench.reference import Reference, reference_from_array
from zmpbench.registry import get_class
from zmpbench.runner import model_for
from zmpbench.trajectory import Trajectory

if TYPE_CHECKING:  # pandas, the exact solution and matplotlib load when first used
    import pandas as pd

__all__ = [
    "build_reference",
    "describe",
    "evaluate",
    "load_footsteps",
    "plot",
    "read_zmp_csv",
    "save_footsteps",
    "summary",
    "trajectory_frame",
]


def build_reference(
    plan: FootstepPlan,
    dt_s: float = 0.005,
    convention: str = "ramped",
    name: str | None = None,
) -> Reference:
    """The reference ZMP (n, 2) [m] and support polygons of a plan, sampled every ``dt_s``
    [s] in ``convention`` (``"ramped"`` or ``"stepped"``; :func:`zmpbench.plans.build_reference`,
    the code the named scenarios go through).

    Its name, the ``scenario`` of the rows :func:`evaluate` makes, is ``NAME:CONVENTION``:
    NAME is ``name`` where given, else ``file:STEM-HASH`` for a plan read from a file (the
    name the CLI and experiment files give it), else ``plan-HASH`` (HASH: of the plan's
    content, as for files), so different plans make rows with different names.
    """
    return _sample_plan(plan, dt_s, convention, f"{name or plan_name(plan)}:{convention}")


def evaluate(
    trajectory: Trajectory, reference: Reference, model: CartTable | None = None
) -> pd.Series:
    """The metrics of a run as one results row (a Series named after the generator).

    The columns are the results table's (``zmp_realized_max_m``, ``com_max_m`` against the
    exact solution of ``reference``, ``support_violation_max_m`` where the reference has
    polygons, ``step_us_median`` for an online generator, ...; see
    ``docs/methods.md#metrics``) with the run's identity (generator, params as JSON,
    scenario, preview, status, error). A failed run has its status and error and no
    metrics. model : the one the run used (default: the reference's dt, default height
    and gravity, as :func:`zmpbench.run` assumes).
    """
    import pandas as pd

    from zmpbench.generators.exact import exact_com

    model = model_for(reference, model)
    row: dict[str, object] = {
        "generator": trajectory.generator,
        "params": json.dumps(trajectory.params, sort_keys=True, default=str),
        "scenario": reference.name,
        "n_samples": reference.n,
        "preview_samples": trajectory.preview_samples,
        "preview_s": trajectory.preview_samples * model.dt_s,
        "status": trajectory.status,
        "error": trajectory.error,
    }
    from zmpbench.loop import ClosedLoopTrajectory

    if trajectory.ok:
        exact_states, _ = exact_com(model, reference.zmp)
        if isinstance(trajectory, ClosedLoopTrajectory):  # measured on the plant
            from zmpbench.metrics import closed_loop_metrics
            from zmpbench.plant import Lipm

            omega = Lipm.of(model, trajectory.disturbances.height_m).omega
            row.update(closed_loop_metrics(trajectory, reference, model, omega, exact_states))
        else:
            row.update(trajectory_metrics(trajectory, reference, model, exact_states))
    return pd.Series(row, name=trajectory.generator)


def summary(metrics: pd.Series) -> str:
    """One line of a run's headline metrics from :func:`evaluate`: realized ZMP max, CoM
    against exact max, support violation and per-tick median."""
    if metrics["status"] != "ok":
        return f"{metrics['generator']}: {metrics['status']}: {metrics['error']}"

    def finite(column: str) -> float | None:
        value = metrics.get(column)
        return float(value) if value is not None and math.isfinite(value) else None

    def mm(column: str) -> str:
        value = finite(column)
        return "n/a" if value is None else f"{value * 1e3:.3g} mm"

    support = mm("support_violation_max_m")
    if support == "n/a":
        support = "n/a (no support polygons)"
    if finite("support_violation_chosen_max_m") is not None:  # it placed its own feet
        support += (
            f" of the planned feet, {mm('support_violation_chosen_max_m')} of the feet it "
            f"chose (moved up to {mm('footstep_shift_max_m')})"
        )
    tick = finite("step_us_median")
    per_tick = (
        f"{tick:.3g} us" if tick is not None else f"n/a (offline, {metrics['compute_ms']:.3g} ms)"
    )
    text = (
        f"{metrics['generator']} on {metrics['scenario']}: realized ZMP max "
        f"{mm('zmp_realized_max_m')}, CoM vs exact max {mm('com_max_m')}, support violation "
        f"max {support}, per-tick median {per_tick}"
    )
    if "survived" in metrics and metrics.get("loop") not in (None, "open"):
        fall = finite("fall_time_s")
        text += (
            f"; {metrics['loop']} loop: "
            f"{'survived' if metrics['survived'] else 'did not survive'}"
            f"{f' (fell at {fall:.3g} s)' if fall is not None else ''}, ZMP saturated "
            f"{100 * metrics['zmp_saturated_frac']:.3g} % of ticks"
        )
        deviation = finite("com_deviation_max_m")
        if deviation is not None:
            text += f", CoM deviation max {mm('com_deviation_max_m')}"
    return text


def plot(
    trajectory: Trajectory,
    reference: Reference,
    path: str | Path,
    model: CartTable | None = None,
    title: str | None = None,
    others: Sequence[Trajectory] = (),
) -> Path:
    """Draw a run (ZMP and CoM against time, x and y, its realized ZMP error against time,
    and the top view with the plan's footprints) into ``path`` (.png, .svg or .pdf) with
    the report's figure functions (:func:`zmpbench.report.plots.run_figure`); returns the
    path.

    model : the one the run used (its model ZMP is drawn where the generator claims none).
    others : runs of other generators on the same reference, overlaid.
    """
    from zmpbench.report import plots  # matplotlib, only when drawing

    model = model_for(reference, model)
    runs = [
        (
            run.generator,
            {"t": run.t, "zmp_ref": reference.zmp, "com": run.com, "zmp_claimed": run.zmp_claimed}
            | ({"footsteps": run.extras["footsteps"]} if "footsteps" in run.extras else {}),
        )
        for run in (trajectory, *others)
    ]
    path = Path(path)
    names = ", ".join(name for name, _ in runs)
    plots.run_figure(reference, runs, path, title or f"{names} on {reference.name}", model)
    return path


def read_zmp_csv(path: str | Path) -> Reference:
    """A reference (no support polygons) from a CSV with columns t [s], zmp_x, zmp_y [m]
    and a uniform time step; ScenarioError naming the file, row and column of a problem."""
    import numpy as np
    import pandas as pd

    try:
        frame = pd.read_csv(path)
    except FileNotFoundError:
        raise ScenarioError(f"no such file: {path}") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: not a readable CSV ({exc})") from None
    missing = [c for c in ("t", "zmp_x", "zmp_y") if c not in frame.columns]
    if missing:
        raise ScenarioError(
            f"{path}: missing column(s) {', '.join(missing)}; expected t,zmp_x,zmp_y "
            f"(found {', '.join(map(str, frame.columns)) or 'none'})"
        )
    values = frame[["t", "zmp_x", "zmp_y"]].apply(pd.to_numeric, errors="coerce").to_numpy(float)
    bad = np.argwhere(~np.isfinite(values))
    if len(bad):
        r, c = bad[0]
        raise ScenarioError(
            f"{path}: data row {r + 1}, column {('t', 'zmp_x', 'zmp_y')[c]} is "
            "missing, not a number or not finite (NaN/inf)"
        )
    t = values[:, 0]
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        r = int(np.argmax(np.diff(t) <= 0))
        raise ScenarioError(
            f"{path}: column t is not increasing: data row {r + 1} has t = {t[r]:.9g} s and "
            f"data row {r + 2} has t = {t[r + 1]:.9g} s (data rows count from 1 after the "
            "header)"
        )
    try:
        return reference_from_array(t, values[:, 1:], name=Path(path).name)
    except ZmpBenchError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def trajectory_frame(trajectory: Trajectory, model: CartTable | None = None) -> pd.DataFrame:
    """A run as the table ``zmpbench generate`` writes: t [s], com_x, com_y [m], com_vx,
    com_vy [m/s], com_ax, com_ay [m/s^2], zmp_x, zmp_y [m] (the generator's desired ZMP,
    or the model ZMP of its CoM states where it has none). A closed-loop run's com_* are
    the plant's (NaN after a fall), followed by the pattern's plan_com_x, plan_com_y [m],
    the commanded zmp_cmd_x, zmp_cmd_y and the applied zmp_applied_x, zmp_applied_y [m]."""
    import pandas as pd

    model = model or CartTable(dt_s=float(trajectory.t[1] - trajectory.t[0]))
    com = trajectory.com
    zmp = trajectory.zmp_claimed if trajectory.zmp_claimed is not None else model.zmp(com)
    columns = {"t": trajectory.t}
    for i, quantity in enumerate(("com_", "com_v", "com_a")):
        columns.update({f"{quantity}{axis}": com[:, i, j] for j, axis in enumerate("xy")})
    columns.update({"zmp_x": zmp[:, 0], "zmp_y": zmp[:, 1]})
    from zmpbench.loop import ClosedLoopTrajectory

    if isinstance(trajectory, ClosedLoopTrajectory):
        for name, series in (
            ("plan_com", trajectory.plan_com[:, 0]),
            ("zmp_cmd", trajectory.zmp_cmd),
            ("zmp_applied", trajectory.zmp_applied),
        ):
            columns.update({f"{name}_{axis}": series[:, j] for j, axis in enumerate("xy")})
    return pd.DataFrame(columns)


def describe(generator_id: str, model: CartTable | None = None) -> pd.DataFrame:
    """A generator's parameters, one row each: default (JSON), type, allowed values and
    meaning, from its class docstring (:mod:`zmpbench.describe`).

    ``attrs`` holds the rest: ``description``, ``kind`` (online or offline), ``preview``
    (with the defaults on ``model``, in words), ``support`` (whether it needs support
    polygons, in words) and ``feedback`` (whether it implements the closed loop's feedback
    mode).
    """
    import pandas as pd

    model = model or CartTable()
    desc = describe_class(generator_id, get_class(generator_id), model)
    frame = pd.DataFrame(
        [vars(p) for p in desc.params],
        columns=["name", "default", "type", "allowed", "meaning"],
    ).rename(columns={"name": "parameter"})
    frame.attrs.update(
        description=desc.description,
        kind=desc.kind,
        preview=preview_text(desc, model),
        support=support_text(desc),
        feedback="implemented (--loop feedback)" if desc.feedback else "not implemented",
    )
    return frame


def check_inputs(
    generator_id: str, generator: Generator, reference: Reference, model: CartTable
) -> None:
    """Refuse before the run inputs the reference lacks, a period that is no whole number
    of ticks, a preview beyond the reference (``zmpbench.runner``: the checks), as
    ``zmpbench generate`` does; raises UsageError saying what to change (``--param``,
    ``--dt``, ``--footsteps``)."""
    from zmpbench.errors import ParameterError, PeriodMismatch, UsageError
    from zmpbench.runner import check_preview, missing_inputs

    gid, missing = generator_id, missing_inputs(generator, reference)
    if missing:
        support = "support polygons" in missing
        without = describe_class(gid, type(generator), model).support_not_with if support else []
        off = "".join(f" or pass --param {setting}" for setting in without)
        raise UsageError(
            f"{gid} needs {' and '.join(missing)} and a ZMP CSV has none: give the walk "
            f"as a footstep plan with --footsteps FILE{off}"
        )
    try:
        check_preview(generator, reference.n, model, reference.name, "--param {}")
    except PeriodMismatch as exc:
        raise UsageError(f"{gid}: {exc.advice('--param {}', '--dt')}") from None
    except ParameterError as exc:
        raise UsageError(str(exc) if str(exc).startswith(gid) else f"{gid}: {exc}") from None
