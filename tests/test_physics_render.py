"""Rendered frames of a simulated walk (zmpbench.robots.render) and the physics section's
strip of them."""

# ruff: noqa: E402 (the imports follow the skip without mujoco or pinocchio)

import json

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

from zmpbench.robots import get_robot, robot_unavailable_reason
from zmpbench.robots.render import RenderUnavailable, render_frames, visual_model

if robot_unavailable_reason("talos"):
    pytest.skip(robot_unavailable_reason("talos"), allow_module_level=True)


def test_the_visual_model_is_posed_by_joint_name_like_pinocchio():
    """The visual model's sole frames, posed at a displaced configuration, are where
    pinocchio puts them (the same URDF, joints mapped by name)."""
    talos = get_robot("talos")
    model, address = visual_model(talos)
    q = talos.q_nominal.copy()
    q[:3] += [0.3, -0.2, 0.05]
    q[7:] += np.linspace(-0.1, 0.1, q.size - 7)
    data = mujoco.MjData(model)
    data.qpos[:3], data.qpos[3], data.qpos[4:7] = q[:3], q[6], q[3:6]
    data.qpos[address] = q[7:]
    mujoco.mj_kinematics(model, data)
    pdata = talos.model.createData()
    pin.framesForwardKinematics(talos.model, pdata, q)
    for name, fid in zip(talos.spec.feet, talos.foot_ids, strict=True):
        np.testing.assert_allclose(
            data.xpos[model.body(name).id], pdata.oMf[fid].translation, atol=1e-9
        )


def test_render_frames_draws_the_robot_where_a_back_end_exists():
    talos = get_robot("talos")
    try:
        images = render_frames(talos, talos.q_nominal[None], width=64, height=96)
    except RenderUnavailable as exc:
        pytest.skip(str(exc))
    assert len(images) == 1 and images[0].shape == (96, 64, 3)
    assert images[0].dtype == np.uint8 and images[0].std() > 5.0  # not a blank image


def test_the_section_says_why_it_draws_no_strip(monkeypatch, tmp_path):
    from zmpbench.report.blocks import Text
    from zmpbench.report.context import SectionContext
    from zmpbench.report.sections import physics
    from zmpbench.report.spec import ReportSpec
    from zmpbench.results import to_frame
    from zmpbench.robots import render

    def unavailable(*args, **kwargs):
        raise RenderUnavailable("no offscreen OpenGL back end here (test)")

    monkeypatch.setattr(render, "render_frames", unavailable)
    frames = {"t_s": [0.0], "q": [get_robot("talos").q_nominal.tolist()]}
    rows = to_frame(
        [{"experiment": "physics", "scenario": "straight-v1:ramped", "generator": "exact",
          "params": "{}", "status": "ok", "robot": "talos", "stabilizer": "kajita-iros2010-v1",
          "fell": False, "steps_completed": 10, "cop_ref_rms_m": 0.05,
          "physics_s_per_s": 0.1, "physics_cpu_s_per_s": 0.1,
          "extras": json.dumps({"frames": frames})}]
    )  # fmt: skip
    blocks = physics.build(rows, SectionContext("physics", "t", "d", tmp_path), ReportSpec())
    text = " ".join(b.text for b in blocks if isinstance(b, Text))
    assert "No strip of rendered frames: no offscreen OpenGL back end here (test)." in text
