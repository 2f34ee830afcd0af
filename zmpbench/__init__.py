"""zmpbench: a reproducible benchmark of humanoid walking pattern generators.

Pipeline: model -> scenario (footsteps -> reference ZMP) -> generator -> runner ->
metrics -> results table -> report.
"""

__version__ = "0.1.0"

from zmpbench.errors import ZmpBenchError  # noqa: E402
from zmpbench.generators.base import (  # noqa: E402
    Generator,
    OfflineGenerator,
    OnlineGenerator,
    make,
    register,
    registry,
)
from zmpbench.model import CartTable  # noqa: E402
from zmpbench.runner import run  # noqa: E402
from zmpbench.scenarios import Reference, build_reference, get_scenario  # noqa: E402
from zmpbench.trajectory import Trajectory  # noqa: E402

__all__ = [
    "CartTable",
    "Generator",
    "OfflineGenerator",
    "OnlineGenerator",
    "Reference",
    "Trajectory",
    "ZmpBenchError",
    "__version__",
    "build_reference",
    "get_scenario",
    "make",
    "register",
    "registry",
    "run",
]
