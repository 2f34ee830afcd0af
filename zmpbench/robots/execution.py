"""A pattern executed in physics: the whole-body motion, its replay, the metrics of a
results row and the simulated trajectory of ``zmpbench generate --physics`` (the largest
kick a walk survives: :mod:`zmpbench.robots.kicks`). See ``docs/methods.md#physics``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from zmpbench.errors import MissingDependency, ScenarioError
from zmpbench.geometry import distance_outside, signed_margin_to_hulls
from zmpbench.model import CartTable
from zmpbench.reference import Reference
from zmpbench.robots.physics import CONTACT_SHARE, GRAVITY, build, check_physics
from zmpbench.robots.replay import PhysicsUnstable, Simulated, simulate, tilt_deg
from zmpbench.trajectory import Trajectory


@dataclass(frozen=True)
class Execution:
    """A pattern executed in physics: the whole-body motion (IK, multibody ZMP) it tracks,
    the simulation, and the walking phase's ticks [k0, k1) (first transfer to last
    touchdown)."""

    body: Any
    sim: Simulated
    k0: int
    k1: int


def execute(
    com_xy: np.ndarray,
    reference: Reference,
    model: CartTable,
    robot: str,
    mode: str = "admittance",
    kick: tuple[int, np.ndarray] | None = None,
) -> Execution:
    """Execute CoM positions com_xy (n, 2) [m] on ``robot`` in MuJoCo: the whole-body
    motion of :func:`zmpbench.robots.evaluate.whole_body`, then :func:`simulate` (with
    ``kick``: (tick, CoM velocity change (2,) [m/s]) given to the simulated robot)."""
    from zmpbench.robots.evaluate import whole_body
    from zmpbench.robots.swing import swings

    check_physics(robot, reference.plan, mode)
    body = whole_body(com_xy, reference.plan, model, robot, share=True)
    pm = build(body.robot)
    sim = simulate(pm, body.motion.q, model.dt_s, mode, com_xy, reference.zmp, kick=kick)
    k0 = int(round(reference.plan.standing_start_s / model.dt_s))
    k1 = max(sw.k1 for sw in swings(reference.plan, model.dt_s))
    return Execution(body, sim, k0, min(k1, reference.n))


def signed_margin(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Signed distance (n,) [m] of points (n, 2) to the boundary of a convex CCW polygon
    (v, 2): positive inside (to the nearest edge line), minus the distance outside."""
    a = polygon
    edge = np.roll(polygon, -1, axis=0) - a
    length = np.linalg.norm(edge, axis=1)
    rel = points[:, None, :] - a[None]
    inside = (edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]) / length
    depth = inside.min(axis=1)
    return np.where(depth >= 0.0, depth, -distance_outside(points, polygon))


def contact_polygon_margin(
    sim: Simulated, length_m: float, width_m: float, mass_kg: float, ticks: np.ndarray
) -> np.ndarray:
    """The CoP's signed margin (len(ticks),) [m] to the polygon of the feet in contact in
    the simulation (normal force above :data:`CONTACT_SHARE` of the weight) at its sole
    poses; NaN where no foot is in contact."""
    threshold = CONTACT_SHARE * mass_kg * GRAVITY
    contact = sim.foot_force_z[ticks] > threshold  # (m, 2)
    pose = sim.sole[ticks]  # (m, 2, 3)
    hl, hw = length_m / 2.0, width_m / 2.0
    local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])  # geometry.foot_polygon
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    corners = np.empty((*pose.shape[:2], 4, 2))  # (m, 2 feet, 4, 2)
    corners[..., 0] = pose[..., None, 0] + c[..., None] * local[:, 0] - s[..., None] * local[:, 1]
    corners[..., 1] = pose[..., None, 1] + s[..., None] * local[:, 0] + c[..., None] * local[:, 1]
    # a foot out of contact takes the other's corners: its hull is the one foot's
    left_only = contact[:, 0] & ~contact[:, 1]
    right_only = contact[:, 1] & ~contact[:, 0]
    corners[left_only, 1] = corners[left_only, 0]
    corners[right_only, 0] = corners[right_only, 1]
    out = np.full(ticks.shape[0], np.nan)
    valid = contact.any(axis=1) & np.isfinite(sim.cop[ticks]).all(axis=1)
    valid &= np.isfinite(corners).all(axis=(1, 2, 3))
    if valid.any():
        vertices = corners[valid].reshape(-1, 8, 2)
        out[valid] = signed_margin_to_hulls(sim.cop[ticks][valid], vertices)
    return out


def foot_slip_m(sim: Simulated, mass_kg: float, end: int) -> float:
    """The largest horizontal displacement [m] of a sole within one interval of contact
    (from its position at the interval's first sample), over samples 0 .. end - 1."""
    threshold = CONTACT_SHARE * mass_kg * GRAVITY
    slip = 0.0
    for i in (0, 1):
        contact = sim.foot_force_z[:end, i] > threshold
        edges = np.flatnonzero(np.diff(np.r_[0, contact.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            xy = sim.sole[a:b, i, :2]
            slip = max(slip, float(np.linalg.norm(xy - xy[0], axis=1).max()))
    return slip


def _rms_p95(err: np.ndarray) -> tuple[float, float]:
    err = err[np.isfinite(err)]
    if err.size == 0:
        return math.nan, math.nan
    return float(np.sqrt(np.mean(err**2))), float(np.percentile(err, 95))


def physics_metrics(
    run: Execution, reference: Reference, com_xy: np.ndarray
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The physics columns of a results row (``docs/methods.md#physics``) over the walking
    phase (up to the fall, if any), and facts for its extras."""
    from zmpbench.robots.evaluate import padded
    from zmpbench.robots.stabilizer import STABILIZER_ID, STABILIZER_VERSION
    from zmpbench.robots.swing import swings

    sim, robot = run.sim, run.body.robot
    dt = reference.dt_s
    end = run.k1 if sim.fall_tick is None else min(run.k1, sim.fall_tick)
    ticks = np.arange(run.k0, max(run.k0, end))
    cop_ref = _rms_p95(np.linalg.norm(sim.cop[ticks] - reference.zmp[ticks], axis=1))
    mb = padded(run.body.zmp)
    cop_mb = _rms_p95(np.linalg.norm(sim.cop[ticks] - mb[ticks], axis=1))
    com_err = np.linalg.norm(sim.com[ticks, :2] - com_xy[ticks], axis=1)
    margin = contact_polygon_margin(
        sim, robot.spec.sole_length_m, robot.spec.sole_width_m, robot.mass_kg, ticks
    )
    finite = margin[np.isfinite(margin)]
    last = sim.fall_tick if sim.fall_tick is not None else reference.n
    tilt = tilt_deg(sim.base[:last])
    planned = swings(reference.plan, dt)
    simulated_s = sim.settle_s + last * dt
    stabilizer = "open" if sim.mode == "open" else f"{STABILIZER_ID}-v{STABILIZER_VERSION}"
    metrics = {
        "stabilizer": stabilizer,
        "fell": bool(sim.fell),
        "fall_time_s": math.nan if sim.fall_tick is None else sim.fall_tick * dt,
        "steps_completed": sum(1 for sw in planned if sw.k1 < last),
        "cop_ref_rms_m": cop_ref[0],
        "cop_ref_p95_m": cop_ref[1],
        "cop_multibody_rms_m": cop_mb[0],
        "cop_multibody_p95_m": cop_mb[1],
        "com_tracking_rms_m": float(np.sqrt(np.mean(com_err**2))) if ticks.size else math.nan,
        "com_tracking_max_m": float(com_err.max()) if ticks.size else math.nan,
        "cop_margin_min_m": float(finite.min()) if finite.size else math.nan,
        "cop_outside_s": float((finite < 0.0).sum() * dt),
        "torque_saturation_frac": float(sim.saturated[ticks].mean()) if ticks.size else 0.0,
        "foot_slip_max_m": foot_slip_m(sim, robot.mass_kg, end),
        "tilt_max_deg": float(np.nanmax(tilt)) if tilt.size else math.nan,
        "physics_s_per_s": sim.wall_s / simulated_s,
        "physics_cpu_s_per_s": sim.cpu_s / simulated_s,
    }
    extras = {
        "steps_planned": len(planned),
        "sim_steps": sim.sim_steps,
        "settle_s": sim.settle_s,
    }
    return metrics, extras


#: the configurations a row whose trajectory is saved keeps for a strip of frames
STRIP_FRAMES = 6


def strip_frames(run: Execution, dt_s: float, count: int = STRIP_FRAMES) -> dict[str, list]:
    """``count`` instants evenly spread over the walking phase (up to the fall) and the
    simulated pinocchio configuration at each, rounded to 1e-6 (a picture's precision):
    ``{"t_s": [...], "q": [[...], ...]}``, for the report's strip of rendered frames."""
    sim, pm = run.sim, build(run.body.robot)
    end = run.k1 if sim.fall_tick is None else min(run.k1, sim.fall_tick)
    ticks = np.unique(np.linspace(run.k0, max(run.k0, end - 1), count).round().astype(int))
    q = [np.round(pm.configuration(sim.qpos[k]), 6).tolist() for k in ticks]
    return {"t_s": [round(float(k * dt_s), 6) for k in ticks], "q": q}


def physics_row(
    traj: Trajectory,
    reference: Reference,
    model: CartTable,
    robot: str,
    mode: str,
    row: dict,
    frames: bool = False,
) -> dict[str, np.ndarray]:
    """Add the multibody and physics columns of a benchmark row (``zmpbench.bench``) to
    ``row`` in place (an unstable simulation, or any failure, fails the row with the
    reason); return the series to save with the run's trajectory (each (n, 2), NaN after
    a fall): ``zmp_multibody``, ``cop`` [m], ``base_z_tilt`` (base height [m], tilt
    [deg]) and ``force_z`` (left, right [N]). ``frames``: also keep a few configurations
    in the row's extras (:func:`strip_frames`, under ``frames``)."""
    from zmpbench.robots.evaluate import multibody_metrics, padded

    com = traj.com[:, 0, :]
    try:
        executed = execute(com, reference, model, robot, mode)
        multibody, mb_extras = multibody_metrics(executed.body, traj, reference, model)
        metrics, extras = physics_metrics(executed, reference, com)
    except PhysicsUnstable as exc:
        row.update(status="failed", error=f"physics: unstable: {exc}")
        return {}
    except Exception as exc:
        row.update(status="failed", error=f"physics: {type(exc).__name__}: {exc}")
        return {}
    row.update(multibody)
    row.update(metrics)
    row["extras"] = {**(row.get("extras") or traj.extras), **mb_extras, **extras}
    if frames:
        row["extras"]["frames"] = strip_frames(executed, model.dt_s)
    sim = executed.sim
    return {
        "zmp_multibody": padded(executed.body.zmp),
        "cop": sim.cop,
        "base_z_tilt": np.column_stack([sim.base[:, 2], tilt_deg(sim.base)]),
        "force_z": sim.foot_force_z,
    }


def check_generate_options(args: Any) -> None:
    """Check ``zmpbench generate``'s robot and physics options (an argparse namespace)
    before any work: ScenarioError (one line, exit 2) for ``--stabilizer`` without
    ``--physics``, ``--physics`` without ``--robot``, an unknown stabilizer and the robot
    checks of :func:`zmpbench.robots.evaluate.check_robot_options`; MissingDependency
    without the extra. The walk's reach is checked by :func:`execute`, before anything is
    written."""
    from zmpbench.robots.evaluate import check_robot_options
    from zmpbench.robots.physics import physics_unavailable_reason
    from zmpbench.robots.stabilizer import MODES

    if args.stabilizer is not None and not args.physics:
        raise ScenarioError("--stabilizer goes with --physics")
    if args.physics and not args.robot:
        raise ScenarioError("--physics executes the walk on a robot: add --robot NAME (talos, g1)")
    if args.stabilizer is not None and args.stabilizer not in MODES:
        raise ScenarioError(f"unknown stabilizer {args.stabilizer!r}; known: {', '.join(MODES)}")
    if args.physics and physics_unavailable_reason():
        raise MissingDependency(physics_unavailable_reason())
    check_robot_options(args.robot, args.joints_out, bool(args.zmp_csv))


def physics_kick(reference: Reference, disturbances: Any) -> tuple[int, np.ndarray] | None:
    """The kick ``generate --physics`` gives the simulated robot: the scenario's
    ``kick@T:VX,VY`` (:mod:`zmpbench.disturbances`) as (its tick, (VX, VY) [m/s]), or
    None without one. ScenarioError (one line, exit 2) for the disturbances that act on
    the cart-table loop only (noise, delay, height) and for a kick after the walk."""
    from zmpbench.plant import kick_tick

    others = [kind for kind in disturbances.given if kind != "kick"]
    if others:
        raise ScenarioError(
            f"--physics gives the simulated robot kicks only; remove {', '.join(others)} "
            "(disturbances of the cart-table loop)"
        )
    tick = kick_tick(reference, disturbances)
    if tick is None:
        return None
    if tick >= reference.n:
        raise ScenarioError(f"the kick at {disturbances.kick_t_s:g} s is after the end of the walk")
    return tick, np.asarray(disturbances.kick_m_s, dtype=float)


def robot_outputs(
    traj: Trajectory,
    reference: Reference,
    model: CartTable,
    out: pd.DataFrame,
    args: Any,
    kick: tuple[int, np.ndarray] | None = None,
) -> tuple[pd.DataFrame, str]:
    """What ``zmpbench generate --robot`` writes to ``--out`` and the line it prints: the
    pattern with its multibody ZMP (and the configurations to ``--joints-out``,
    :func:`zmpbench.robots.evaluate.write_multibody_outputs`), or with ``--physics`` the
    simulated walk (:func:`simulated_frame`) in ``args.stabilizer`` mode (default
    ``admittance``; ``--joints-out``: the configurations it tracked), kicked by ``kick``
    (:func:`physics_kick`)."""
    from zmpbench.robots.evaluate import joints_frame, write_multibody_outputs

    joints = args.joints_out
    if not args.physics:
        body = write_multibody_outputs(traj, reference, model, args.robot, out, joints)
        note = f", configurations in {joints}" if joints else ""
        return out, f"{args.robot}: whole-body motion in {body.seconds:.2f} s{note}"
    com = traj.com[:, 0, :]
    executed = execute(com, reference, model, args.robot, args.stabilizer or "admittance", kick)
    if joints:
        joints_frame(executed.body, traj.t).to_csv(joints, index=False, float_format="%.17g")
    metrics, _ = physics_metrics(executed, reference, com)
    fell = f"fell at {metrics['fall_time_s']:.2f} s" if metrics["fell"] else "walked"
    kicked = ""
    if kick is not None:
        dv = kick[1]
        kicked = f"kicked at {kick[0] * model.dt_s:.3f} s by ({dv[0]:g}, {dv[1]:g}) m/s, "
    return simulated_frame(executed), (
        f"{args.robot} in physics ({metrics['stabilizer']}): {kicked}{fell}, "
        f"{metrics['steps_completed']} steps, CoP-reference RMS "
        f"{metrics['cop_ref_rms_m'] * 1e3:.1f} mm, tilt max {metrics['tilt_max_deg']:.1f} deg, "
        f"{metrics['physics_s_per_s']:.3f} s per simulated s"
    )


def simulated_frame(executed: Execution) -> pd.DataFrame:
    """The simulated trajectory as a table (``zmpbench generate --physics``): ``t`` [s]
    from the start of the walk, the base (``base_x .. base_qw``: position [m], quaternion
    x, y, z, w), the CoM (``com_x, com_y, com_z`` [m]), the CoP of both feet (``cop_x,
    cop_y`` [m], NaN without contact), the vertical contact force per foot
    (``left_force_z, right_force_z`` [N]) and ``fell`` (True from the fall on; the state
    after it is NaN)."""
    sim = executed.sim
    frame = pd.DataFrame({"t": sim.t})
    for i, name in enumerate(("base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz")):
        frame[name] = sim.base[:, i]
    frame["base_qw"] = sim.base[:, 6]
    for i, axis in enumerate("xyz"):
        frame[f"com_{axis}"] = sim.com[:, i]
    frame["cop_x"], frame["cop_y"] = sim.cop[:, 0], sim.cop[:, 1]
    frame["left_force_z"], frame["right_force_z"] = sim.foot_force_z[:, 0], sim.foot_force_z[:, 1]
    fell = np.zeros(sim.t.shape[0], dtype=bool)
    if sim.fall_tick is not None:
        fell[sim.fall_tick :] = True
    frame["fell"] = fell
    return frame
