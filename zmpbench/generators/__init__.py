"""Built-in generators; importing this package registers them."""

from zmpbench.generators import (  # noqa: F401
    drake_zmp,
    exact,
    kajita,
    mpc,
    placo_lipm,
    pzcsa,
    pzcsa_dc,
    pzcsa_lpf,
)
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
