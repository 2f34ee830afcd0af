import numpy as np
import pytest

from zmpbench.model import CartTable
from zmpbench.scenarios import get_scenario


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


def pad_end(values: np.ndarray, preview: int) -> np.ndarray:
    """values (n, ...) followed by ``preview`` copies of its last entry: the windows a
    generator must see, written independently of the WindowSource under test."""
    return np.concatenate([values, np.repeat(values[-1:], preview, axis=0)])
