import os

import numpy as np
import pytest

from zmpbench.model import CartTable
from zmpbench.scenarios import get_scenario

# MuJoCo picks its OpenGL back end when it is first imported: without a display, EGL (as
# zmpbench.robots.physics.mujoco_module does), whichever test module imports it first
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"


@pytest.fixture(scope="session")
def model() -> CartTable:
    return CartTable()


@pytest.fixture(scope="session")
def ramped():
    return get_scenario("straight:ramped")


@pytest.fixture(scope="session")
def stepped():
    return get_scenario("straight:stepped")


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture
def register_generator(monkeypatch):
    """Declare generators for one test only: ``register_generator(id, "module:Class")``."""
    from zmpbench import registry

    monkeypatch.setattr(registry, "_SPECS", dict(registry.specs()))
    return registry.register
