"""The replay of a whole-body motion in MuJoCo, open loop or under the stabilizer.

:func:`simulate` stands the robot on the motion's first configuration for the spec's
``settle_s``, then tracks the motion's joint trajectory (linearly interpolated between
the pattern's ticks) by PD with velocity feed-forward, open loop or with the stabilizer
of :mod:`zmpbench.robots.stabilizer`, recording at every tick the base, CoM, CoP and
contact forces, and stops at a fall. It is one run of a :class:`Replay`, which prepares
a motion once and can stop at a tick and resume there (a :class:`Resume`), as the kicks
of :mod:`zmpbench.robots.kicks` do. See ``docs/methods.md#physics``.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from zmpbench.errors import ScenarioError
from zmpbench.robots.physics import PhysicsModel, mujoco_module, wrench_rows

#: the robot has fallen when its base is this much below its standing height [m] ...
FALL_DROP_M = 0.25
#: ... or its base tilts more than this from the vertical [rad]
FALL_TILT_RAD = math.radians(45.0)
#: a joint further than this beyond its URDF limits makes the simulation unstable [rad]
JOINT_LIMIT_SLACK_RAD = 0.1


class PhysicsUnstable(Exception):
    """The simulation left the physical (NaN state, a joint far beyond its limits)."""


@dataclass
class Simulated:
    """A motion executed in MuJoCo, sampled at the pattern's ticks 0 .. n - 1 (each sample
    before that tick's commands are applied: MjData's kinematics and contact forces of the
    last simulation step, whose start is one step, 1 ms, before the tick).

    t : (n,) time from the start of the walk [s]; base : (n, 7) base position [m] and
    quaternion (x, y, z, w); com : (n, 3) CoM [m]; cop : (n, 2) CoP of both feet [m] (NaN
    without contact); foot_force_z : (n, 2) vertical contact force per foot [N];
    sole : (n, 2, 3) sole pose per foot (x, y [m], yaw [rad]); saturated : (n,) True where
    some joint torque is at its limit; fell : whether it fell (the samples after the fall
    are NaN); fall_tick : the first sample of the fall, or None; settle_s : the standing
    time simulated before the walk [s]; wall_s : wall time of the simulation [s];
    sim_steps : simulation steps taken (standing included); mode : 'open' or 'admittance';
    qpos : (n, nq) MuJoCo's configuration at each sample (the state then, not the last
    step's start; NaN after a fall).
    """

    t: np.ndarray
    base: np.ndarray
    com: np.ndarray
    cop: np.ndarray
    foot_force_z: np.ndarray
    sole: np.ndarray
    saturated: np.ndarray
    fell: bool
    fall_tick: int | None
    settle_s: float
    wall_s: float
    cpu_s: float
    sim_steps: int
    mode: str
    qpos: np.ndarray | None = None


@dataclass
class Resume:
    """A replay stopped at the start of tick ``k`` (before its sample and its commands), to
    go on from: :meth:`Replay.run` continues it as if it had never stopped, so that kicks
    at tick k share the simulation before it (a run copies what it changes). data : the
    ``mujoco.MjData``; delta : the stabilizer's CoM shift (2,) [m]; record : the samples
    before k (raw MjData rows); steps : simulation steps so far; z0 : the base height after
    standing [m]; wall_s, cpu_s : the time spent so far [s]."""

    k: int
    data: Any
    delta: np.ndarray
    record: dict[str, np.ndarray]
    steps: int
    z0: float
    wall_s: float
    cpu_s: float


class Replay:
    """The replay of configurations q (n, nq) (pinocchio's, sampled every ``dt_s`` [s]) in
    MuJoCo (module docstring), prepared once (the joint targets in actuator order, their
    velocity feed-forward, the stabilizer's CoM-shift maps) and run any number of times
    from the start or from a :class:`Resume`. ``mode``: ``'open'`` (joint PD alone) or
    ``'admittance'`` (the stabilizer: needs com_ref (n, 2) and zmp_ref (n, 2) [m];
    ``gains`` an :class:`~zmpbench.robots.stabilizer.AdmittanceGains`, default the robot
    spec's)."""

    def __init__(
        self,
        pm: PhysicsModel,
        q: np.ndarray,
        dt_s: float,
        mode: str = "admittance",
        com_ref: np.ndarray | None = None,
        zmp_ref: np.ndarray | None = None,
        gains: Any = None,
    ) -> None:
        from zmpbench.robots.stabilizer import MODES, AdmittanceGains, com_shift_maps

        if mode not in MODES:
            raise ScenarioError(f"unknown stabilizer {mode!r}; known: {', '.join(MODES)}")
        self.pm, self.q, self.dt_s, self.mode = pm, q, dt_s, mode
        h = pm.model.opt.timestep
        self.sub = int(round(dt_s / h))
        if abs(self.sub * h - dt_s) > 1e-9 * dt_s:
            raise ScenarioError(f"the pattern's period {dt_s} s is not a multiple of {h} s")
        phys = pm.robot.spec.physics
        self.settle = int(round(phys.settle_s / h))
        # actuator a drives pinocchio joint order[a]: everything in actuator order, so that
        # a control is one copy into MjData.ctrl
        order = np.argsort(pm.actuator_joint)
        joints = q[:, 7:][:, order]
        # the targets move linearly over a tick (the last tick holds): per-step increments
        self.increment = np.zeros_like(joints)
        self.increment[:-1] = np.diff(joints, axis=0) / self.sub
        # velocity feed-forward from central differences of the joint trajectory [rad/s]:
        # ctrl = q_ref + (kd / kp) v_ref gives the torque kp (q_ref - q) + kd (v_ref - v)
        self.lead = (pm.kd / pm.kp)[order]
        self.base_ctrl = joints + self.lead * np.gradient(joints, dt_s, axis=0)
        self.first = joints[0]
        self.ramp = np.arange(self.sub, dtype=float)[:, None]
        self.shift = None
        if mode == "admittance":
            if com_ref is None or zmp_ref is None:
                raise ScenarioError("the admittance stabilizer needs the CoM and ZMP references")
            self.gains = gains or AdmittanceGains(phys.kzmp_1_s, phys.kcom_1_s)
            self.shift = com_shift_maps(pm.robot, q)[:, order]  # (n, nu, 2)
            self.com_ref, self.zmp_ref = com_ref, zmp_ref
        self.limit = pm.effort_nm[order] * (1.0 - 1e-6)
        self.lower = (pm.lower_rad - JOINT_LIMIT_SLACK_RAD)[order]
        self.upper = (pm.upper_rad + JOINT_LIMIT_SLACK_RAD)[order]
        self.qpos_act = pm.qpos_joint[order]  # the qpos address of each actuator's joint

    def start(self) -> Resume:
        """Stand ``settle_s`` on q[0]: the replay at the start of tick 0."""
        mujoco = mujoco_module()
        t0, c0 = time.perf_counter(), time.process_time()
        model, pm = self.pm.model, self.pm
        data = mujoco.MjData(model)
        data.qpos[:] = pm.qpos(self.q[0])
        data.ctrl[:] = self.first
        mujoco.mj_forward(model, data)
        mujoco.mj_step(model, data, nstep=self.settle)
        n, nu = self.q.shape[0], model.nu
        record = {
            "xpos": np.full((n, 3), np.nan),
            "xquat": np.full((n, 4), np.nan),
            "com": np.full((n, 3), np.nan),
            "cfrc": np.full((n, 2, 6), np.nan),
            "origin": np.full((n, 2, 3), np.nan),
            "geom_xpos": np.full((n, 2, 3), np.nan),
            "geom_xmat": np.full((n, 2, 9), np.nan),
            "force": np.zeros((n, nu)),
            "qpos": np.full((n, model.nq), np.nan),
        }
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        return Resume(0, data, np.zeros(2), record, self.settle, float(data.qpos[2]), wall, cpu)

    def run(
        self,
        start: Resume | None = None,
        kick: tuple[int, np.ndarray] | None = None,
        stop_at: int | None = None,
    ) -> tuple[Simulated | None, Resume | None]:
        """Run from ``start`` (default :meth:`start`; left unchanged) to the end or a fall:
        (the :class:`Simulated`, None); with ``stop_at`` a tick, stop at its start instead:
        (None, the :class:`Resume` there). ``kick``: (tick k, velocity change (2,) [m/s]):
        the cart-table's kick of the CoM velocity as the same change of momentum, a
        horizontal force m dv / h on the base over the first simulation step of tick k (h
        the step, m the robot's mass).

        Raises PhysicsUnstable where the state becomes NaN or a joint goes more than
        :data:`JOINT_LIMIT_SLACK_RAD` beyond its limits.
        """
        mujoco = mujoco_module()
        start = start or self.start()
        t0, c0 = time.perf_counter(), time.process_time()
        pm, model = self.pm, self.pm.model
        data = copy.copy(start.data)  # mj_copyData
        record = {key: value.copy() for key, value in start.record.items()}
        xpos, xquat, com = record["xpos"], record["xquat"], record["com"]
        cfrc, origin = record["cfrc"], record["origin"]
        gxpos, gxmat = record["geom_xpos"], record["geom_xmat"]
        force, qpos_record = record["force"], record["qpos"]
        qpos, ctrl, xfrc = data.qpos, data.ctrl, data.xfrc_applied
        body_xpos, body_xquat, subtree_com = data.xpos, data.xquat, data.subtree_com
        cfrc_ext, geom_xpos, geom_xmat = data.cfrc_ext, data.geom_xpos, data.geom_xmat
        act_force = data.actuator_force
        bb, sb, sr, sg = pm.base_body, pm.sole_bodies, pm.sole_roots, list(pm.sole_geoms)
        qa, base_ctrl, increment, lead = self.qpos_act, self.base_ctrl, self.increment, self.lead
        step, rne = mujoco.mj_step, mujoco.mj_rnePostConstraint
        sub, ramp, n, dt = self.sub, self.ramp, self.q.shape[0], self.dt_s
        kick_tick = -1 if kick is None else int(kick[0])
        if kick is not None:
            kick_force = pm.robot.mass_kg * np.asarray(kick[1], float) / model.opt.timestep
        stab = self.shift is not None
        if stab:
            kzmp, kcom = self.gains.kzmp_1_s, self.gains.kcom_1_s
            zmp_ref, com_ref, shift = self.zmp_ref, self.com_ref, self.shift
        delta, z_fall = start.delta.copy(), start.z0 - FALL_DROP_M
        steps, fall_tick = start.steps, None
        for k in range(start.k, n):
            if k == stop_at:
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                resume = Resume(
                    k, data, delta, record, steps, start.z0, start.wall_s + wall, start.cpu_s + cpu
                )
                return None, resume
            # the sample: MjData's kinematics and contact forces (those of the start of the
            # last step), raw; the checks on the state now
            rne(model, data)
            xpos[k] = body_xpos[bb]
            xquat[k] = body_xquat[bb]
            com[k] = subtree_com[0]
            cfrc[k] = cfrc_ext[sb]
            origin[k] = subtree_com[sr]
            gxpos[k] = geom_xpos[sg]
            gxmat[k] = geom_xmat[sg]
            force[k] = act_force
            qpos_record[k] = qpos
            z, qx, qy = float(qpos[2]), float(qpos[4]), float(qpos[5])
            if not (math.isfinite(z) and math.isfinite(qx) and math.isfinite(qy)):
                self._check_joints(qpos_record[:, qa], k)
                raise PhysicsUnstable(f"the simulation diverged (NaN state) at t = {k * dt:.3f} s")
            tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
            if z < z_fall or tilt > FALL_TILT_RAD:
                fall_tick = k
                break
            if stab:
                w, o = cfrc[k], origin[k]
                fz = w[0, 5] + w[1, 5]
                if fz > 0.0:  # the CoP of both feet (physics.wrench_rows, in scalars)
                    px = o[0, 0] * w[0, 5] - w[0, 1] - o[0, 2] * w[0, 3]
                    px += o[1, 0] * w[1, 5] - w[1, 1] - o[1, 2] * w[1, 3]
                    py = o[0, 1] * w[0, 5] + w[0, 0] - o[0, 2] * w[0, 4]
                    py += o[1, 1] * w[1, 5] + w[1, 0] - o[1, 2] * w[1, 4]
                    p = np.array([px / fz, py / fz])
                else:
                    p = zmp_ref[k]
                rate = kzmp * (p - zmp_ref[k]) + kcom * (com_ref[k] - com[k, :2])
                delta = delta + dt * rate
                first = base_ctrl[k] + shift[k] @ delta + lead * (shift[k] @ rate)
            else:
                first = base_ctrl[k]
            block = first + ramp * increment[k]  # (sub, nu): the controls of the tick's steps
            for s in range(sub):
                ctrl[:] = block[s]
                if k == kick_tick and s == 0:
                    xfrc[bb, :2] = kick_force
                    step(model, data)
                    xfrc[bb, :2] = 0.0
                else:
                    step(model, data)
            steps += sub
        self._check_joints(qpos_record[:, qa], n if fall_tick is None else fall_tick)
        wall = start.wall_s + time.perf_counter() - t0
        cpu = start.cpu_s + time.process_time() - c0
        return self._simulated(record, fall_tick, steps, wall, cpu), None

    def _check_joints(self, joints: np.ndarray, end: int) -> None:
        """PhysicsUnstable at the first sample before ``end`` where a joint is more than
        :data:`JOINT_LIMIT_SLACK_RAD` beyond its limits."""
        beyond = np.maximum(self.lower - joints[:end], joints[:end] - self.upper)
        bad = np.flatnonzero((beyond > 0.0).any(axis=1))
        if bad.size:
            k = int(bad[0])
            raise PhysicsUnstable(
                f"a joint went {beyond[k].max() + JOINT_LIMIT_SLACK_RAD:.3f} rad beyond its "
                f"limits at t = {k * self.dt_s:.3f} s"
            )

    def _simulated(
        self, record: dict, fall_tick: int | None, steps: int, wall: float, cpu: float
    ) -> Simulated:
        """The samples of a finished run (raw MjData rows turned into the record)."""
        n = self.q.shape[0]
        xquat = record["xquat"]
        base = np.column_stack([record["xpos"], xquat[:, 1:], xquat[:, :1]])  # x, y, z, w
        wrench = wrench_rows(record["cfrc"], record["origin"])  # (n, 2, 3)
        R = record["geom_xmat"]
        half = self.pm.robot.spec.physics.sole_thickness_m / 2
        sole = np.empty((n, 2, 3))
        sole[..., 0] = record["geom_xpos"][..., 0] - half * R[..., 2]
        sole[..., 1] = record["geom_xpos"][..., 1] - half * R[..., 5]
        sole[..., 2] = np.arctan2(R[..., 3], R[..., 0])
        saturated = (np.abs(record["force"]) >= self.limit).any(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            fz = wrench[:, :, 0]
            cop_xy = wrench[:, :, 1:].sum(axis=1) / fz.sum(axis=1)[:, None]
        return Simulated(
            t=np.arange(n) * self.dt_s,
            base=base,
            com=record["com"],
            cop=cop_xy,
            foot_force_z=fz,
            sole=sole,
            saturated=saturated,
            fell=fall_tick is not None,
            fall_tick=fall_tick,
            settle_s=self.settle * self.pm.model.opt.timestep,
            wall_s=wall,
            cpu_s=cpu,
            sim_steps=steps,
            mode=self.mode,
            qpos=record["qpos"],
        )


def simulate(
    pm: PhysicsModel,
    q: np.ndarray,
    dt_s: float,
    mode: str = "admittance",
    com_ref: np.ndarray | None = None,
    zmp_ref: np.ndarray | None = None,
    gains: Any = None,
    kick: tuple[int, np.ndarray] | None = None,
) -> Simulated:
    """Execute configurations q (n, nq) (pinocchio's, sampled every ``dt_s`` [s]) in
    MuJoCo (module docstring; :class:`Replay` for the arguments): stand ``settle_s`` on
    q[0], then track q by joint PD with velocity feed-forward, open loop or under the
    stabilizer, with an optional ``kick`` (tick, velocity change (2,) [m/s]).

    Raises PhysicsUnstable where the state becomes NaN or a joint goes more than
    :data:`JOINT_LIMIT_SLACK_RAD` beyond its limits.
    """
    return Replay(pm, q, dt_s, mode, com_ref, zmp_ref, gains).run(kick=kick)[0]


def tilt_deg(base: np.ndarray) -> np.ndarray:
    """Tilt (n,) [deg] of the base from the vertical, from its quaternions (n, 7 with x,
    y, z, w at 3:7): the angle between its z axis and the world's."""
    qx, qy = base[:, 3], base[:, 4]
    return np.degrees(np.arccos(np.clip(1.0 - 2.0 * (qx**2 + qy**2), -1.0, 1.0)))
