"""The report's sections: the explicit list of builders an experiment can name.

An experiment file picks its section with ``[report] builder = "NAME"`` (see
:mod:`zmpbench.experiments`). Each entry below names the module that builds the section
and the ``[report]`` keys the section needs or accepts; the module is imported only when
the report is built, so experiment files are checked against this list without importing
matplotlib. A module's ``build(rows, ctx, spec)`` returns the section's blocks
(:mod:`zmpbench.report.blocks`).

Adding a section: one module here with a ``build`` function, one entry in
:data:`SECTIONS`, one test.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from zmpbench.report.context import Builder


@dataclass(frozen=True)
class Section:
    """A report builder: its module and the ``[report]`` keys it reads."""

    module: str
    summary: str
    required: tuple[str, ...] = ()
    optional: tuple[str, ...] = ()

    @property
    def keys(self) -> tuple[str, ...]:
        return (*self.required, *self.optional)


#: every report builder by name, in the order the experiment files use them
SECTIONS: dict[str, Section] = {
    "default": Section("default", "errors and compute per run, one table per scenario"),
    "overview": Section(
        "overview",
        "worst case per generator and reference convention, CoM error per scenario",
        required=("baseline",),
    ),
    "paper": Section(
        "paper",
        "the seed paper's replication: error tables, the PZCSA error identity, Figs. 3-5",
        required=("subject",),
        optional=("compensated", "ablation", "baseline", "zoom_s"),
    ),
    "preview-sweep": Section(
        "preview_sweep",
        "errors against preview length; the compensation's gain over its subject",
        required=("subject", "compensated"),
    ),
    "mpc": Section(
        "mpc",
        "a horizon sweep with and without constraints, and the QP back ends",
        required=("subject", "baseline"),
        optional=("sweep", "backend", "reference_backend", "anchor_backends", "figure_params"),
    ),
    "replanning": Section("replanning", "errors against the announcement lead time"),
    "robustness": Section("robustness", "errors from a perturbed initial state"),
    "timing": Section(
        "timing",
        "per-tick compute against preview, and accuracy against compute (Pareto front)",
        required=("baseline",),
    ),
    "memory": Section("memory", "peak memory and compute of one run per fresh interpreter"),
    "peers": Section(
        "peers",
        "every configuration side by side, and ratios of declared pairs",
        optional=("pairs", "solve_every_tick"),
    ),
    "multibody": Section(
        "multibody",
        "cart-table against multibody ZMP on a robot, the ranking, the two-stage gain",
        required=("subject", "compensated"),
        optional=("baseline",),
    ),
    "physics": Section(
        "physics",
        "the patterns executed in MuJoCo: which walk, CoP errors, margins, cost",
        optional=("subject", "compensated"),
    ),
    "model-error": Section("model_error", "errors of generators designed with a wrong CoM height"),
    "mechanisms": Section(
        "mechanisms",
        "the jerk-model floor, the compensation's realized error taken apart, pushes",
        required=("subject", "compensated"),
        optional=("servo", "baseline"),
    ),
    "effort": Section(
        "effort",
        "tracking error against CoM jerk from weight sweeps, methods at matched effort",
        optional=("baseline",),
    ),
    "push-recovery": Section(
        "push_recovery",
        "the largest kick survived per mode, direction and phase; noise and delay",
        optional=("subject", "baseline", "stepping"),
    ),
    "noise-delay": Section(
        "noise_delay",
        "closed-loop errors against measurement noise and delay, a kick under both",
    ),
    "sigma-sweep": Section(
        "sigma_sweep",
        "realized ZMP and CoM error against a time constant, per series order",
        required=("sweep",),
        optional=("baseline",),
    ),
}


def builder_names() -> list[str]:
    """The names an experiment's ``[report] builder`` may take."""
    return list(SECTIONS)


def load_builder(name: str) -> Builder:
    """The ``build`` function of a section (imports its module, and so matplotlib)."""
    module = importlib.import_module(f"{__name__}.{SECTIONS[name].module}")
    return module.build
