"""The one result type of a generator run."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Trajectory:
    """What one run of a generator on one reference produced.

    t : (n,) sample times [s].
    com : (n, 3, 2) CoM states [c, c', c''] per axis [m, m/s, m/s^2], NaN where not reached.
    zmp_claimed : (n, 2) the generator's own desired ZMP [m], or None if it has none.
    preview_samples : future reference samples the generator saw at each tick
        (n - 1 for an offline generator, which receives the whole reference).
    setup_s : time spent in setup (gains, factorisations) [s]; for an offline generator
        also the whole solve.
    step_s : (n,) time of each online call [s], or None for an offline generator.
    status : "ok", "failed", or "skipped" (an optional dependency is missing);
        error : the failure's or skip's message ("" when ok).
    extras : method-specific data (solver statuses, warnings, ...), JSON-serialisable.
    """

    generator: str
    params: dict[str, Any]
    scenario: str
    t: np.ndarray
    com: np.ndarray
    zmp_claimed: np.ndarray | None
    preview_samples: int
    setup_s: float
    step_s: np.ndarray | None
    status: str = "ok"
    error: str = ""
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def n(self) -> int:
        return self.t.shape[0]
