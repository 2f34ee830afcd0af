"""A pattern on a robot: its whole-body motion, multibody ZMP, metrics and output files.

:func:`whole_body` turns a CoM pattern and the footstep plan of its reference into joint
trajectories (:mod:`~zmpbench.robots.swing`, :mod:`~zmpbench.robots.ik`) and their ZMP
(:mod:`~zmpbench.robots.dynamics`); :func:`multibody_metrics` gives the columns of a
results row; :func:`write_multibody_outputs` the files of ``zmpbench generate --robot``.
See ``docs/methods.md#whole-body-validation``.
"""

from __future__ import annotations

import hashlib
import pickle
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from zmpbench.errors import ScenarioError
from zmpbench.metrics import realized_zmp, support_violation
from zmpbench.model import CartTable
from zmpbench.plans import FootstepPlan
from zmpbench.reference import Reference
from zmpbench.robots import get_robot, require_robot
from zmpbench.robots.dynamics import leg_roots, multibody_zmp_parts
from zmpbench.robots.ik import WholeBodyMotion, solve_motion
from zmpbench.robots.model import Robot
from zmpbench.robots.swing import CLEARANCE_M, foot_motion
from zmpbench.shared import shared
from zmpbench.trajectory import Trajectory

if TYPE_CHECKING:  # pandas only for the joints file: a multibody run needs none
    import pandas as pd

#: the columns of a multibody row (besides ``robot``), see :func:`multibody_metrics`
MULTIBODY_COLUMNS = (
    "zmp_multibody_rms_m",
    "zmp_multibody_max_m",
    "support_violation_multibody_max_m",
    "ik_residual_max_m",
    "zmp_model_gap_max_m",
    "wholebody_ms",
)


@dataclass(frozen=True)
class WholeBody:
    """A pattern executed by a robot.

    robot : the robot; motion : its configurations and IK residuals;
    zmp : (n - 2, 2) multibody ZMP at samples 1 .. n - 2 [m]; seconds : wall time of the
    whole evaluation (foot trajectories, IK and ZMP) [s]; legs : (n - 2, 2) [m] the part
    of the ZMP's departure from the point-mass ZMP that the legs' angular momentum about
    the CoM makes (the rest is the upper body's: base, torso, arms and head).
    """

    robot: Robot
    motion: WholeBodyMotion
    zmp: np.ndarray
    seconds: float
    legs: np.ndarray | None = None


def whole_body(
    com_xy: np.ndarray,
    plan: FootstepPlan | None,
    model: CartTable,
    robot: str,
    clearance_m: float = CLEARANCE_M,
    share: bool = False,
) -> WholeBody:
    """Execute CoM positions com_xy (n, 2) [m] at the constant height ``model.com_height_m``
    with the feet of ``plan`` on robot ``robot``; the ZMP with ``model.gravity``.

    ``share``: the evaluation is a deterministic function of these inputs, so the jobs of
    one run that execute the same pattern on the same robot (the multibody, physics and
    model-error experiments) compute it once (:mod:`zmpbench.shared`), ``seconds`` being
    the time it took there; a generator's own use (``kajita-2stage``, whose compute it is
    part of) never shares.

    Raises ScenarioError without a plan, MissingDependency without the ``robots`` extra.
    """
    if plan is None:
        raise ScenarioError(
            "whole-body validation needs the footstep plan of the reference (a named "
            "scenario or a plan file, not a ZMP CSV)"
        )
    body = get_robot(robot)

    def compute() -> tuple[WholeBodyMotion, np.ndarray, float, np.ndarray]:
        t0 = time.perf_counter()
        n = com_xy.shape[0]
        feet = foot_motion(plan, model.dt_s, n, clearance_m)
        com = np.column_stack([com_xy, np.full(n, model.com_height_m)])
        motion = solve_motion(body, com, feet)
        zmp, _, parts = multibody_zmp_parts(
            body, motion.q, model.dt_s, model.gravity, leg_roots(body)
        )
        return motion, zmp, time.perf_counter() - t0, parts.sum(axis=1)

    if share:
        inputs = pickle.dumps((np.asarray(com_xy), plan, model, robot, clearance_m), protocol=4)
        key = "whole body " + hashlib.sha1(inputs).hexdigest()
        motion, zmp, seconds, legs = shared(key, compute)[0]
    else:
        motion, zmp, seconds, legs = compute()
    return WholeBody(body, motion, zmp, seconds, legs)


def multibody_metrics(
    body: WholeBody, traj: Trajectory, reference: Reference, model: CartTable
) -> tuple[dict[str, float], dict[str, float]]:
    """The multibody columns of a row, and facts for its extras.

    zmp_multibody_* : reference minus multibody ZMP (2-D norm, RMS and max over samples
    1 .. n - 2) [m]; support_violation_multibody_max_m : its distance outside the support
    polygon [m]; ik_residual_max_m : largest CoM or sole position residual of the IK [m];
    zmp_model_gap_max_m : multibody against the cart-table (realized) ZMP of the same CoM
    positions [m]; wholebody_ms : the evaluation's wall time [ms].
    """
    inner = np.arange(1, reference.n - 1)
    err = np.linalg.norm(reference.zmp[inner] - body.zmp, axis=1)
    cart = realized_zmp(model, traj.com[:, 0, :])
    out = {
        "zmp_multibody_rms_m": float(np.sqrt(np.mean(err**2))),
        "zmp_multibody_max_m": float(err.max()),
        "ik_residual_max_m": float(body.motion.residual_m.max()),
        "zmp_model_gap_max_m": float(np.linalg.norm(body.zmp - cart, axis=1).max()),
        "wholebody_ms": body.seconds * 1e3,
    }
    if reference.polygon_index is not None:
        viol = support_violation(reference, body.zmp, inner)
        out["support_violation_multibody_max_m"] = float(viol.max())
    extras = {
        **gap_parts(body.zmp - cart, body.legs),
        "ik_residual_max_rad": float(body.motion.residual_rad.max()),
        "ik_iterations_max": int(body.motion.iterations[1:].max(initial=0)),
        "joint_limit_excess_rad": body.motion.joint_limit_rad,
    }
    return out, extras


def gap_parts(gap: np.ndarray, legs: np.ndarray | None) -> dict[str, float]:
    """How the gap (n - 2, 2) [m] between the multibody and the cart-table ZMP of the same
    CoM divides between the legs' angular momentum (``legs``, same shape) and the rest of
    the body's: at the sample of the largest gap, its size and the upper body's part of
    it along its direction (``gap_at_worst_m``, ``gap_upper_body_at_worst_m``); over the
    walk, the upper body's share of the gap by projection,
    sum(upper . gap) / sum(|gap|^2) (``gap_upper_body_share``). Empty without ``legs``."""
    if legs is None:
        return {}
    upper = gap - legs
    k = int(np.argmax(np.linalg.norm(gap, axis=1)))
    size = float(np.linalg.norm(gap[k]))
    along = float(upper[k] @ gap[k] / size) if size > 0 else 0.0
    total = float(np.sum(gap * gap))
    share = float(np.sum(upper * gap) / total) if total > 0 else float("nan")
    return {
        "gap_at_worst_m": size,
        "gap_upper_body_at_worst_m": along,
        "gap_upper_body_share": share,
    }


def multibody_row(
    traj: Trajectory,
    reference: Reference,
    model: CartTable,
    robot: str,
    row: dict,
    clearance_m: float = CLEARANCE_M,
) -> dict[str, np.ndarray]:
    """Add the multibody columns of a benchmark row (``zmpbench.bench.evaluate``) to ``row``
    in place, the swing feet at ``clearance_m`` [m], its extras merged with the row's (a
    failed whole-body evaluation fails the row); return the series to save with the run's
    trajectory: ``zmp_multibody`` (n, 2) [m], NaN at the first and last sample."""
    try:
        body = whole_body(traj.com[:, 0, :], reference.plan, model, robot, clearance_m, share=True)
        metrics, extras = multibody_metrics(body, traj, reference, model)
    except Exception as exc:
        row.update(status="failed", error=f"multibody: {type(exc).__name__}: {exc}")
        return {}
    row.update(metrics)
    row["extras"] = {**(row.get("extras") or traj.extras), **extras}
    return {"zmp_multibody": padded(body.zmp)}


def padded(interior: np.ndarray) -> np.ndarray:
    """A series (n - 2, 2) of the interior samples 1 .. n - 2 as (n, 2), NaN at both ends."""
    out = np.full((interior.shape[0] + 2, 2), np.nan)
    out[1:-1] = interior
    return out


def joints_frame(body: WholeBody, t: np.ndarray) -> pd.DataFrame:
    """The configurations as a table: ``t`` [s], the base (``base_x .. base_qw``: world
    position [m] and unit quaternion x, y, z, w) and every joint by its URDF name [rad]."""
    import pandas as pd

    frame = pd.DataFrame(body.motion.q, columns=body.robot.configuration_names)
    frame.insert(0, "t", t)
    return frame


def write_multibody_outputs(
    traj: Trajectory,
    reference: Reference,
    model: CartTable,
    robot: str,
    out: pd.DataFrame,
    joints_out: str | None = None,
) -> WholeBody:
    """For ``zmpbench generate --robot``: add ``mb_zmp_x, mb_zmp_y`` (NaN at the first and
    last sample, where no central difference exists) to the output table ``out`` in
    place, and write the configurations to ``joints_out`` (a CSV, :func:`joints_frame`)."""
    body = whole_body(traj.com[:, 0, :], reference.plan, model, robot)
    zmp = padded(body.zmp)
    out["mb_zmp_x"] = zmp[:, 0]
    out["mb_zmp_y"] = zmp[:, 1]
    if joints_out is not None:
        joints_frame(body, traj.t).to_csv(joints_out, index=False, float_format="%.17g")
    return body


def check_robot_options(robot: str | None, joints_out: str | None, zmp_csv: bool) -> None:
    """Check ``zmpbench generate``'s robot options before any work: ScenarioError (one
    line, exit 2) for ``--joints-out`` without ``--robot``, a ZMP CSV (it has no footstep
    plan) or an unknown robot; MissingDependency without the ``robots`` extra."""
    if joints_out and not robot:
        raise ScenarioError("--joints-out goes with --robot NAME")
    if zmp_csv:
        raise ScenarioError(
            "--robot needs the footstep plan of the walk: give --scenario or --footsteps, "
            "not --zmp-csv"
        )
    require_robot(robot)
