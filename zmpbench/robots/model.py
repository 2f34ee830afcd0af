"""Humanoid models for whole-body validation: which URDF, which posture, which soles.

A :class:`RobotSpec` is data (no pinocchio): where the URDF is inside the installed
``example-robot-data`` package, the nominal posture (a named SRDF reference
configuration, or joint values), the sole frames and the sole rectangle. :func:`load`
builds the pinocchio model with a free-flyer base and returns a :class:`Robot`: the model,
the nominal configuration with both soles flat on the ground plane z = 0, and the
cart-table CoM height that posture gives (computed from the model, never typed). See
``docs/methods.md#whole-body-validation``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from zmpbench.errors import MissingDependency
from zmpbench.optional import import_optional, install_hint

#: how to install what whole-body validation needs
INSTALL = install_hint("robots")
#: the folder of robot descriptions inside the example-robot-data distribution (a cmeel wheel)
DATA_DIR = "cmeel.prefix/share/example-robot-data/robots"


@dataclass(frozen=True)
class JointGains:
    """PD gains and rotor armature of the joints whose names start with ``prefix``.

    kp_nm_rad [Nm/rad], kd_nms_rad [Nm s/rad], armature_kgm2 [kg m^2] (reflected rotor
    inertia, added to the joint's diagonal inertia: the URDF has none).
    """

    prefix: str
    kp_nm_rad: float
    kd_nms_rad: float
    armature_kgm2: float


@dataclass(frozen=True)
class PhysicsSpec:
    """What executing a robot in MuJoCo needs beyond its URDF (:mod:`zmpbench.robots.physics`).

    gains : the joints' PD gains and armature, the first matching prefix wins (every joint
        must match one).
    effort_scale : the actuators' torque limits as a multiple of the URDF's ``effort``
        [1] (1: the URDF's limits; the importer does not carry them over).
    sole_thickness_m : height of the sole collision box [m]; its bottom face is the sole
        rectangle, exactly at the sole frame.
    friction : sliding friction coefficient of the soles on the ground [1].
    timestep_s : simulation step [s] (``implicitfast`` integrator); settle_s : time
        standing on the first configuration before the walk [s].
    kzmp_1_s, kcom_1_s : the admittance stabilizer's gains [1/s]
        (:mod:`zmpbench.robots.stabilizer`), chosen by the sweep of ``docs/methods.md``.
    max_stride_m : the longest step (distance between consecutive placements of one
        foot [m]) this robot's legs reach at its cart-table CoM height; a walk with a
        longer one is out of reach (its rows are unsupported).
    """

    gains: tuple[JointGains, ...]
    kzmp_1_s: float
    kcom_1_s: float
    max_stride_m: float
    effort_scale: float = 1.0
    sole_thickness_m: float = 0.02
    friction: float = 1.0
    timestep_s: float = 1e-3
    settle_s: float = 1.0

    def joint_gains(self, joint: str) -> JointGains:
        """The gains of joint ``joint`` (ValueError where no prefix matches)."""
        for gains in self.gains:
            if joint.startswith(gains.prefix):
                return gains
        raise ValueError(f"no gains for joint {joint!r} in the physics spec")


@dataclass(frozen=True)
class RobotSpec:
    """A humanoid of example-robot-data, as data.

    urdf : path of the URDF under :data:`DATA_DIR`; srdf : the SRDF holding ``posture`` as
    a ``group_state`` (None: the posture is ``joint_posture``).
    posture : name of the nominal posture (an SRDF reference configuration).
    joint_posture : (joint name, angle [rad]) pairs where there is no SRDF (others at 0).
    feet : (left, right) frame names of the soles: origin at the centre of the sole
        rectangle, z axis up when the foot is flat.
    sole_offset_m : (3,) position [m] of the sole centre in the foot frame, for a model
        whose foot frame is not at the sole (added as a frame ``<foot>_sole``).
    sole_length_m, sole_width_m : the sole rectangle [m] (from the model's collision box).
    upper_body : prefixes of the joints held at the nominal posture (arms, torso, head).
    physics : what its execution in MuJoCo needs (gains, armature, limits, reach), or None.
    """

    name: str
    description: str
    urdf: str
    posture: str
    feet: tuple[str, str]
    sole_length_m: float
    sole_width_m: float
    upper_body: tuple[str, ...]
    srdf: str | None = None
    joint_posture: tuple[tuple[str, float], ...] = ()
    sole_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    physics: PhysicsSpec | None = None


@dataclass
class Robot:
    """A loaded humanoid: the pinocchio model and its nominal standing posture.

    model : ``pinocchio.Model`` with a free-flyer base (nq = nv + 1); gravity is set by
        the caller of the dynamics, never read from it.
    q_nominal : (nq,) the nominal posture with both soles flat on z = 0, feet centred on
        the origin; foot_ids : (left, right) frame ids of the soles.
    com_height_m : the CoM height [m] of ``q_nominal`` above the soles: the cart-table
        height of this robot. mass_kg : total mass [kg].
    posture_weight : (nv - 6,) weight of each joint's posture task (upper body 1, legs
        small: the legs move, the rest holds the nominal posture).
    """

    spec: RobotSpec
    model: Any
    q_nominal: np.ndarray
    foot_ids: tuple[int, int]
    com_height_m: float
    mass_kg: float
    posture_weight: np.ndarray

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def joint_names(self) -> list[str]:
        """The URDF names of the joints after the base, in configuration order."""
        return [str(n) for n in self.model.names[2:]]

    @property
    def configuration_names(self) -> list[str]:
        """A name for every entry of q (nq,): the base as position and quaternion
        (``base_x .. base_qw``, pinocchio's x, y, z, w order), then every joint."""
        base = ["base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw"]
        return base + self.joint_names


def pinocchio_module():
    """``import pinocchio``, or MissingDependency naming the extra to install: pinocchio is
    not installed, or is installed but fails to import (a shared library of another
    version, e.g. ``liburdfdom_sensor.so.4.0`` missing: ImportError or OSError)."""
    return import_optional("pinocchio", INSTALL)  # silences its hppfcl warning


def data_root() -> Path:
    """The robots folder of the installed example-robot-data; MissingDependency if absent."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise MissingDependency(
            f"whole-body validation needs example-robot-data (not installed; {INSTALL})"
        ) from None
    root = Path(str(dist.locate_file(DATA_DIR)))
    if not root.is_dir():
        raise MissingDependency(
            f"example-robot-data {dist.version} has no {DATA_DIR} folder; {INSTALL}"
        )
    return root


def unavailable_reason(spec: RobotSpec) -> str | None:
    """Why ``spec`` cannot be loaded here (a package or its URDF is missing), or None."""
    try:
        pinocchio_module()
        root = data_root()
    except MissingDependency as exc:
        return str(exc)
    if not (root / spec.urdf).is_file():
        return f"example-robot-data has no {spec.urdf}; {INSTALL}"
    return None


@functools.cache
def load(spec: RobotSpec) -> Robot:
    """Build the robot of ``spec`` (cached per process); MissingDependency without the
    ``robots`` extra."""
    pin = pinocchio_module()
    reason = unavailable_reason(spec)
    if reason:
        raise MissingDependency(f"robot {spec.name!r}: {reason}")
    root = data_root()
    model = pin.buildModelFromUrdf(str(root / spec.urdf), pin.JointModelFreeFlyer())
    if model.nq != model.nv + 1:
        raise MissingDependency(f"robot {spec.name!r}: only 1-DoF joints besides the base")
    if spec.srdf is not None:
        pin.loadReferenceConfigurations(model, str(root / spec.srdf), False)
        q = np.array(model.referenceConfigurations[spec.posture], dtype=float)
    else:
        q = pin.neutral(model)
        for joint, angle in spec.joint_posture:
            q[model.joints[model.getJointId(joint)].idx_q] = angle
    feet = []
    for frame in spec.feet:
        fid = model.getFrameId(frame)
        if any(spec.sole_offset_m):
            offset = pin.SE3(np.eye(3), np.array(spec.sole_offset_m))
            placement = model.frames[fid].placement * offset
            fid = model.addFrame(
                pin.Frame(f"{frame}_sole", model.frames[fid].parentJoint, fid, placement,
                          pin.FrameType.OP_FRAME)
            )  # fmt: skip
        feet.append(fid)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    soles = np.array([data.oMf[f].translation for f in feet])
    q[:3] -= [soles[:, 0].mean(), soles[:, 1].mean(), soles[:, 2].mean()]  # feet on z = 0
    com = pin.centerOfMass(model, data, q)
    weight = np.full(model.nv - 6, 1e-2)
    for i, joint in enumerate(model.names[2:]):
        if str(joint).startswith(spec.upper_body):
            weight[i] = 1.0
    return Robot(
        spec, model, q, (feet[0], feet[1]), float(com[2]), float(pin.computeTotalMass(model)),
        weight,
    )  # fmt: skip
