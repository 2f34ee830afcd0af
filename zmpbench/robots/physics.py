"""A robot in MuJoCo: its model from the URDF and spec, and the centre of pressure (CoP)
of each foot from its contact forces.

:func:`build` compiles the MuJoCo model of a :class:`~zmpbench.robots.model.Robot` from
the same URDF as its pinocchio model: visuals and meshes dropped (inertias are the URDF's,
never from geometry), fixed links kept as bodies (``fusestatic="false"``), a free joint on
the base, one sole box per foot whose bottom face is the spec's sole rectangle exactly at
the sole frame (the only geoms that collide, with the ground plane only), friction and
armature from the robot's :class:`~zmpbench.robots.model.PhysicsSpec`, and one PD
actuator per joint, torque-limited at the URDF's effort limit times the spec's
``effort_scale``. MuJoCo's configuration is (x, y, z, qw, qx, qy, qz, joints in its own
order); :class:`PhysicsModel` maps pinocchio's (quaternion x, y, z, w, joints in
pinocchio's order) onto it by joint name.

The CoP of a foot comes from the contact wrench on its sole body, which MuJoCo computes
in C for all bodies at once (:func:`foot_wrenches`); :func:`contact_wrenches_loop` sums
the same contact by contact, the reference it is tested on. :func:`check_physics` checks
a physics run before any work. The replay is :mod:`zmpbench.robots.replay`, the metrics
and rows :mod:`zmpbench.robots.execution`. See ``docs/methods.md#physics``.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zmpbench.errors import MissingDependency, OutOfReach, ScenarioError
from zmpbench.plans import FootstepPlan
from zmpbench.robots.model import Robot, RobotSpec, data_root, load

#: how to install what the physics stage needs
INSTALL_PHYSICS = 'pip install ".[physics]"'
#: gravity of the simulation [m/s^2] (the cart-table model's)
GRAVITY = 9.8
#: a foot is in contact when its normal force exceeds this share of the robot's weight
CONTACT_SHARE = 0.01


@functools.cache
def mujoco_module():
    """``import mujoco`` (once per process), or MissingDependency naming the extra. Without
    a display and without ``MUJOCO_GL`` set, its offscreen rendering is EGL's."""
    if importlib.util.find_spec("mujoco") is None:
        raise MissingDependency(physics_unavailable_reason())
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"  # offscreen rendering without a display (render.py)
    import mujoco

    return mujoco


def physics_unavailable_reason() -> str | None:
    """Why the physics stage cannot run here (mujoco missing), or None."""
    if importlib.util.find_spec("mujoco") is None:
        return f"the physics stage needs mujoco (not installed; {INSTALL_PHYSICS})"
    return None


@dataclass
class PhysicsModel:
    """A robot's compiled MuJoCo model and how it maps onto pinocchio's.

    model : ``mujoco.MjModel``; robot : the pinocchio robot it was built from.
    qpos_joint : (nj,) MuJoCo qpos address of each pinocchio joint (pinocchio's order);
    dof_joint : (nj,) MuJoCo dof address of each; actuator_joint : (nj,) the actuator of each.
    kp, kd : (nj,) PD gains [Nm/rad, Nm s/rad]; effort_nm : (nj,) torque limits [Nm].
    sole_geoms : (left, right) geom ids of the sole boxes; floor_geom : the plane's id.
    base_body : MuJoCo id of the base body; sole_bodies : (2,) the bodies of the sole
    boxes; sole_roots : (2,) the root bodies of their trees (where ``cfrc_ext`` is taken).
    """

    model: Any
    robot: Robot
    qpos_joint: np.ndarray
    dof_joint: np.ndarray
    actuator_joint: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    effort_nm: np.ndarray
    sole_geoms: tuple[int, int]
    floor_geom: int
    base_body: int
    sole_bodies: np.ndarray
    sole_roots: np.ndarray
    lower_rad: np.ndarray = field(default_factory=lambda: np.empty(0))
    upper_rad: np.ndarray = field(default_factory=lambda: np.empty(0))

    def qpos(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo qpos (nq,) of a pinocchio configuration q (nq,)."""
        out = np.zeros(self.model.nq)
        out[:3] = q[:3]
        out[3] = q[6]  # w first
        out[4:7] = q[3:6]
        out[self.qpos_joint] = q[7:]
        return out

    def configuration(self, qpos: np.ndarray) -> np.ndarray:
        """The pinocchio configuration (nq,) of a MuJoCo qpos (nq,)."""
        q = np.empty(self.model.nq)
        q[:3] = qpos[:3]
        q[3:6] = qpos[4:7]
        q[6] = qpos[3]
        q[7:] = qpos[self.qpos_joint]
        return q


def _urdf_without_geometry(path: str) -> str:
    """The URDF text without visuals and collisions, with the compiler options that keep
    fixed links and the URDF's inertias (MuJoCo's ``<mujoco>`` extension element)."""
    root = ET.parse(path).getroot()
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    return urdf_for_mujoco(root, discard_visual=True)


def urdf_for_mujoco(root: ET.Element, discard_visual: bool) -> str:
    """A URDF tree's text with MuJoCo's ``<mujoco>`` compiler extension: fixed links kept
    (no fusing), mesh paths as given, the URDF's own inertias, angles in radians."""
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension,
        "compiler",
        fusestatic="false",
        strippath="false",
        discardvisual="true" if discard_visual else "false",
        inertiafromgeom="false",
        balanceinertia="false",
        angle="radian",
    )
    return ET.tostring(root, encoding="unicode")


def build(robot: Robot) -> PhysicsModel:
    """The MuJoCo model of ``robot`` (cached per process; see the module docstring).

    Raises MissingDependency without mujoco, ScenarioError for a robot without a physics
    spec.
    """
    return _build(robot.spec)


@functools.cache
def _build(robot_spec: RobotSpec) -> PhysicsModel:
    mujoco = mujoco_module()
    robot = load(robot_spec)
    spec_physics = robot.spec.physics
    if spec_physics is None:
        raise ScenarioError(f"robot {robot.name!r} has no physics spec (gains, limits)")
    spec = mujoco.MjSpec.from_string(_urdf_without_geometry(str(data_root() / robot.spec.urdf)))
    spec.option.timestep = spec_physics.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -GRAVITY]
    base = spec.worldbody.first_body()
    base.add_freejoint()
    floor = spec.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0.0, 0.0, 0.05]
    floor.contype, floor.conaffinity = 0, 1
    floor.friction = [spec_physics.friction, 0.005, 0.0001]
    pin_model = robot.model
    for side, foot in zip(("left", "right"), robot.spec.feet, strict=True):
        body = spec.body(foot)
        if body is None:
            raise ScenarioError(f"robot {robot.name!r}: no body {foot!r} in the MuJoCo model")
        h = spec_physics.sole_thickness_m
        geom = body.add_geom()
        geom.name = f"{side}_sole_box"
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = [robot.spec.sole_length_m / 2, robot.spec.sole_width_m / 2, h / 2]
        offset = np.array(robot.spec.sole_offset_m)
        geom.pos = offset + [0.0, 0.0, h / 2]  # bottom face at the sole frame
        geom.contype, geom.conaffinity = 1, 0  # with the floor only, never each other
        geom.friction = [spec_physics.friction, 0.005, 0.0001]
        geom.mass = 0.0
        geom.density = 0.0
    names = robot.joint_names
    effort = np.asarray(pin_model.effortLimit[6:], dtype=float) * spec_physics.effort_scale
    kp, kd = np.empty(len(names)), np.empty(len(names))
    for i, name in enumerate(names):
        gains = spec_physics.joint_gains(name)
        joint = spec.joint(name)
        joint.armature = gains.armature_kgm2
        kp[i], kd[i] = gains.kp_nm_rad, gains.kd_nms_rad
        act = spec.add_actuator()
        act.name = name
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.gainprm[0] = kp[i]
        act.biasprm[0:3] = [0.0, -kp[i], -kd[i]]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-effort[i], effort[i]]
    model = spec.compile()
    soles = (int(model.geom("left_sole_box").id), int(model.geom("right_sole_box").id))
    qpos_joint = np.array([model.joint(n).qposadr[0] for n in names])
    dof_joint = np.array([model.joint(n).dofadr[0] for n in names])
    actuator_joint = np.array([model.actuator(n).id for n in names])
    return PhysicsModel(
        model=model,
        robot=robot,
        qpos_joint=qpos_joint,
        dof_joint=dof_joint,
        actuator_joint=actuator_joint,
        kp=kp,
        kd=kd,
        effort_nm=effort,
        sole_geoms=soles,
        floor_geom=model.geom("floor").id,
        base_body=int(model.body(base.name).id),
        sole_bodies=model.geom_bodyid[list(soles)].copy(),
        sole_roots=model.body_rootid[model.geom_bodyid[list(soles)]].copy(),
        lower_rad=np.asarray(pin_model.lowerPositionLimit[7:], dtype=float),
        upper_rad=np.asarray(pin_model.upperPositionLimit[7:], dtype=float),
    )


def foot_wrenches(pm: PhysicsModel, data: Any) -> np.ndarray:
    """Per foot (left, right), the vertical contact force [N] and the two CoP numerators
    [N m] on the ground plane: rows (2, 3) of [f_z, p_x f_z, p_y f_z].

    The contact wrench on each sole body (its sole box is its only geom) is MuJoCo's
    ``cfrc_ext`` (torque tau and force f about the subtree CoM O of the body's tree,
    world axes), filled by ``mj_rnePostConstraint`` in C for all bodies at once. The
    point p of z = 0 about which its moment has no horizontal component is
    p_x = O_x - (tau_y + O_z f_x) / f_z, p_y = O_y + (tau_x - O_z f_y) / f_z
    (numerators returned multiplied by f_z, so that feet add up).
    """
    mujoco = mujoco_module()
    mujoco.mj_rnePostConstraint(pm.model, data)
    return wrench_rows(data.cfrc_ext[pm.sole_bodies], data.subtree_com[pm.sole_roots])


def wrench_rows(cfrc: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """The rows [f_z, p_x f_z, p_y f_z] (..., 2, 3) of :func:`foot_wrenches` from the sole
    bodies' ``cfrc_ext`` (..., 2, 6) (torque, force) and their trees' subtree CoM (..., 2, 3)
    (any leading shape: one sample, or the samples of a run)."""
    tau, f = cfrc[..., :3], cfrc[..., 3:]
    out = np.empty((*cfrc.shape[:-1], 3))
    out[..., 0] = f[..., 2]
    out[..., 1] = origin[..., 0] * f[..., 2] - tau[..., 1] - origin[..., 2] * f[..., 0]
    out[..., 2] = origin[..., 1] * f[..., 2] + tau[..., 0] - origin[..., 2] * f[..., 1]
    return out


def contact_wrenches_loop(pm: PhysicsModel, data: Any) -> np.ndarray:
    """The same rows as :func:`foot_wrenches`, summed contact by contact with
    ``mj_contactForce`` (a Python loop: the reference the vectorized form is tested on)."""
    mujoco = mujoco_module()
    out = np.zeros((2, 3))
    local = np.zeros(6)
    for i in range(data.ncon):
        con = data.contact[i]
        mujoco.mj_contactForce(pm.model, data, i, local)
        force = con.frame.reshape(3, 3).T @ local[:3]  # on geom[1] from geom[0]
        if con.geom[0] == pm.floor_geom:
            sole = con.geom[1]
        else:
            sole, force = con.geom[0], -force
        foot = pm.sole_geoms.index(int(sole))
        x, y, z = con.pos
        out[foot] += [force[2], x * force[2] - z * force[0], y * force[2] - z * force[1]]
    return out


def cop(wrenches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The CoP (2,) of both feet together and per foot (2, 2) [m] from
    :func:`foot_wrenches` rows (NaN where a foot carries no force)."""
    fz = wrenches[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        per_foot = wrenches[:, 1:] / fz[:, None]
        total = wrenches[:, 1:].sum(axis=0) / fz.sum()
    return total, per_foot


def max_stride_m(plan: FootstepPlan) -> float:
    """The longest horizontal distance [m] between consecutive placements of one foot."""
    placed = [plan.left, plan.right]
    foot = 0 if plan.first_swing == "left" else 1
    longest = 0.0
    for step in plan.steps:
        a, b = placed[foot], step.foot
        longest = max(longest, math.hypot(b.x - a.x, b.y - a.y))
        placed[foot] = step.foot
        foot = 1 - foot
    return longest


def check_physics(robot: str, plan: FootstepPlan | None, mode: str) -> None:
    """Check a physics run before any work: ScenarioError for an unknown mode or a walk
    without a footstep plan, MissingDependency without mujoco or the robot, OutOfReach
    for a stride longer than the robot's spec reaches."""
    from zmpbench.robots import get_robot, require_robot
    from zmpbench.robots.stabilizer import MODES

    if mode not in MODES:
        raise ScenarioError(f"unknown stabilizer {mode!r}; known: {', '.join(MODES)}")
    if plan is None:
        raise ScenarioError(
            "the physics stage needs the footstep plan of the walk: give --scenario or "
            "--footsteps, not --zmp-csv"
        )
    reason = physics_unavailable_reason()
    if reason:
        raise MissingDependency(reason)
    require_robot(robot)
    spec = get_robot(robot).spec.physics
    if spec is None:
        raise ScenarioError(f"robot {robot!r} has no physics spec")
    stride = max_stride_m(plan)
    if stride > spec.max_stride_m + 1e-9:
        raise OutOfReach(
            f"a stride of {stride:.3f} m is out of {robot}'s reach (at most "
            f"{spec.max_stride_m:.2f} m between placements of one foot)"
        )
