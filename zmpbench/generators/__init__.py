"""Built-in generators; importing this package registers them."""

from zmpbench.generators import exact, kajita, mpc, pzcsa, pzcsa_dc, pzcsa_lpf  # noqa: F401
from zmpbench.generators.base import (
    Generator,
    OfflineGenerator,
    OnlineGenerator,
    get_class,
    make,
    register,
    registry,
    unavailable,
)

__all__ = [
    "Generator",
    "OfflineGenerator",
    "OnlineGenerator",
    "get_class",
    "make",
    "register",
    "registry",
    "unavailable",
]
