"""Rendered frames of a simulated walk: the robot's visual meshes posed at simulated
configurations, drawn offscreen by MuJoCo (``mujoco.Renderer``).

The simulation's model (:mod:`zmpbench.robots.physics`) carries no visual geometry;
:func:`visual_model` builds another from the same URDF with its visual meshes (the
package's mesh paths resolved in the robot data's folder) and no collisions, a free
base, a ground plane and a light. :func:`render_frames` poses it at pinocchio
configurations (mapped by joint name) and renders each from a camera that follows the
base, over a checkered floor (0.5 m squares). Offscreen rendering needs an OpenGL back
end (EGL without a display: ``MUJOCO_GL``); without one :func:`render_frames` raises
RenderUnavailable, saying why. See ``docs/methods.md#physics``.
"""

from __future__ import annotations

import functools
import os
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from zmpbench.robots.model import Robot, RobotSpec, data_root, load
from zmpbench.robots.physics import mujoco_module, urdf_for_mujoco


class RenderUnavailable(Exception):
    """No offscreen OpenGL back end here (the message says which one failed, and how)."""


#: how mesh files are named in the robots' URDFs (example-robot-data's package)
PACKAGE_PREFIX = "package://example-robot-data/robots/"
#: camera: distance [m], azimuth and elevation [deg], height of the point looked at [m]
CAMERA = {"distance": 3.2, "azimuth": 135.0, "elevation": -12.0, "height_share": 0.65}


def _visual_urdf(path: str) -> str:
    root = ET.parse(path).getroot()
    for link in root.findall("link"):
        for element in link.findall("collision"):
            link.remove(element)
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith(PACKAGE_PREFIX):
            mesh.set("filename", str(data_root() / name[len(PACKAGE_PREFIX) :]))
    return urdf_for_mujoco(root, discard_visual=False)


def visual_model(robot: Robot) -> tuple[Any, np.ndarray]:
    """The visual MuJoCo model of ``robot`` (cached per process) and the qpos address of
    each of its joints in pinocchio's order."""
    return _visual(robot.spec)


@functools.cache
def _visual(spec: RobotSpec) -> tuple[Any, np.ndarray]:
    mujoco = mujoco_module()
    robot = load(spec)
    mj = mujoco.MjSpec.from_string(_visual_urdf(str(data_root() / spec.urdf)))
    mj.worldbody.first_body().add_freejoint()
    texture = mj.add_texture()  # a checker of 0.5 m squares: the walk's progress shows
    texture.name, texture.type = "checker", mujoco.mjtTexture.mjTEXTURE_2D
    texture.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    texture.rgb1, texture.rgb2 = [0.86, 0.86, 0.84], [0.66, 0.66, 0.64]
    texture.width = texture.height = 256
    material = mj.add_material()
    material.name = "checker"
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "checker"
    material.texrepeat, material.texuniform = [1.0, 1.0], True
    floor = mj.worldbody.add_geom()
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0.0, 0.0, 0.05]
    floor.material = "checker"
    floor.contype = floor.conaffinity = 0
    light = mj.worldbody.add_light()
    light.pos = [0.0, 0.0, 5.0]
    light.dir = [0.0, 0.0, -1.0]
    model = mj.compile()
    address = np.array([model.joint(name).qposadr[0] for name in robot.joint_names])
    return model, address


def render_frames(
    robot: Robot, configurations: np.ndarray, width: int = 240, height: int = 320
) -> list[np.ndarray]:
    """Images (height, width, 3) uint8 of ``robot`` at each pinocchio configuration of
    configurations (k, nq), from a camera at :data:`CAMERA` looking at the base.

    Raises RenderUnavailable where no OpenGL context can be made, MissingDependency
    without mujoco."""
    mujoco = mujoco_module()
    model, address = visual_model(robot)
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.distance = CAMERA["distance"]
    camera.azimuth = CAMERA["azimuth"]
    camera.elevation = CAMERA["elevation"]
    images = []
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:  # no OpenGL context could be made
        text = str(exc).strip().splitlines()
        raise RenderUnavailable(
            f"no offscreen OpenGL back end here ({type(exc).__name__}: "
            f"{text[0] if text else 'no message'}; MUJOCO_GL={os.environ.get('MUJOCO_GL')})"
        ) from None
    with renderer:
        flags = renderer.scene.flags  # software OpenGL: shadows and reflections cost most
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        for q in np.asarray(configurations, dtype=float):
            data.qpos[:3] = q[:3]
            data.qpos[3], data.qpos[4:7] = q[6], q[3:6]  # MuJoCo: w first
            data.qpos[address] = q[7:]
            mujoco.mj_forward(model, data)
            camera.lookat[:] = [q[0], q[1], CAMERA["height_share"] * robot.com_height_m]
            renderer.update_scene(data, camera)
            images.append(renderer.render().copy())
    return images
