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


@pytest.fixture(scope="session")
def talos():
    """The Talos robot (the robots extra); a module that uses it skips where unavailable."""
    from zmpbench.robots import get_robot

    return get_robot("talos")


@pytest.fixture(scope="session")
def talos_model(talos) -> CartTable:
    """The cart-table at Talos' half-sitting CoM height."""
    return CartTable(com_height_m=talos.com_height_m)


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture
def register_generator(monkeypatch):
    """Declare generators for one test only: ``register_generator(id, "module:Class")``."""
    from zmpbench import registry

    monkeypatch.setattr(registry, "_SPECS", dict(registry.specs()))
    return registry.register
