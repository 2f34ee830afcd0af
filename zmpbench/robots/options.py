"""The robot keys of an experiment file (:mod:`zmpbench.experiments`): ``robot`` (at the
top or in a ``[[runs]]`` table), ``swing_clearance_m`` and ``physics``, checked when the
file is loaded."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from zmpbench.model import CartTable
from zmpbench.robots.swing import CLEARANCE_M


def _typed(data: dict, key: str, kind: type, fail) -> Any:
    value = data[key]
    if not isinstance(value, kind):
        raise fail(key, f"must be a {kind.__name__}, got {type(value).__name__} {value!r}")
    return value


def robot_key(
    data: dict, model_params: dict, model: CartTable, fail
) -> tuple[str | None, CartTable, list[tuple[str, str]]]:
    """The ``robot`` key: the robot, the model at its CoM height, and why its rows are
    skipped here (empty when it loads)."""
    if "robot" not in data:
        return None, model, []
    robot = _typed(data, "robot", str, fail)
    from zmpbench.robots import ROBOTS, get_robot, robot_unavailable_reason

    if robot not in ROBOTS:
        raise fail("robot", f"unknown robot {robot!r}; known robots: {', '.join(ROBOTS)}")
    if "com_height_m" in model_params:
        raise fail("model.com_height_m", f"is set by robot = {robot!r} (its CoM height)")
    reason = robot_unavailable_reason(robot)
    if reason:
        return robot, model, [(f"robot {robot}", reason)]
    return robot, replace(model, com_height_m=get_robot(robot).com_height_m), []


def physics_key(data: dict, robot: str | None, fail) -> list[str | None]:
    """The ``physics`` key: the execution modes in MuJoCo ([None]: no physics stage)."""
    if "physics" not in data:
        return [None]
    from zmpbench.robots.stabilizer import MODES

    modes = _typed(data, "physics", list, fail)
    if robot is None:
        raise fail("physics", "needs robot = NAME (the robot executed in MuJoCo)")
    if not modes:
        raise fail("physics", f"must list modes among {', '.join(MODES)}")
    for mode in modes:
        if mode not in MODES:
            raise fail("physics", f"unknown mode {mode!r}; known: {', '.join(MODES)}")
    return list(modes)


def clearance_key(data: dict, robot: str | None, default: float, fail) -> float:
    """The ``swing_clearance_m`` key: the swing feet's peak height [m] of the whole-body
    evaluation (``default`` where the table does not set it), a finite number >= 0 that
    needs a robot."""
    if "swing_clearance_m" not in data:
        return default
    value = data["swing_clearance_m"]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(
            "swing_clearance_m", f"must be a number [m], got {type(value).__name__} {value!r}"
        )
    if robot is None:
        raise fail("swing_clearance_m", "needs robot = NAME (the robot whose swing feet it sets)")
    if not math.isfinite(value) or value < 0:
        raise fail("swing_clearance_m", f"must be a finite number >= 0 [m], got {value!r}")
    return float(value)


def clearance_with_physics(clearance_m: float, modes: list[str | None], fail) -> None:
    """Refuse a swing clearance other than the default with a physics stage: the MuJoCo
    execution replays the whole-body motion of the default swing profile."""
    if clearance_m != CLEARANCE_M and modes != [None]:
        raise fail(
            "swing_clearance_m",
            f"is not taken with physics (its MuJoCo execution uses the default "
            f"{CLEARANCE_M:g} m clearance): set it in a run without physics",
        )
