"""Viability of the closed loop's plant: per tick, half-planes on the plant's divergent
component of motion (DCM) outside which no run survives, whatever the controller commands
(docs/methods.md#push-recovery); a push trial stops there as a fall. And the survival
condition at the end of a run that they are computed back from."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from zmpbench.reference import Reference

if TYPE_CHECKING:
    from zmpbench.plant import Lipm

#: survival at the end: |c - p_final| and |c'| within these on both axes [m, m/s]
SURVIVE_POSITION_M = 0.05
SURVIVE_VELOCITY_M_S = 0.05


def ends_standing(rows: np.ndarray, reference: Reference) -> bool:
    """:func:`zmpbench.loop.survived` on a loop record's rows (m, 9) that did not fall: its
    last state."""
    cx, cy, vx, vy = rows[-1][:4].tolist()
    px, py = reference.zmp[-1]
    return bool(
        abs(cx - px) <= SURVIVE_POSITION_M
        and abs(cy - py) <= SURVIVE_POSITION_M
        and abs(vx) <= SURVIVE_VELOCITY_M_S
        and abs(vy) <= SURVIVE_VELOCITY_M_S
    )


@dataclass(frozen=True)
class Viability:
    """Half-planes n . xi <= h_k(n) per tick k on the plant's DCM
    (:func:`viability_bounds`): ``normals`` the unit normals (nx, ny), ``bounds[k]`` the
    h_k of each [m] (one tuple per tick: few objects, cheap to build in a forked job)."""

    normals: tuple
    bounds: list


#: the directions of the viability half-planes (:func:`viability_bounds`)
VIABILITY_DIRECTIONS = 16
#: a DCM must be this far [m] beyond a viability half-plane to stop a trial (rounding, and
#: the projection's tolerance)
VIABILITY_MARGIN_M = 1e-9


def viability_bounds(
    reference: Reference, plant: Lipm, directions: int = VIABILITY_DIRECTIONS
) -> Viability:
    """Per tick k, half-planes n . xi <= h_k(n) that the plant's DCM xi_k = c + c'/w_p at
    the start of tick k satisfies in every run that survives from there
    (docs/methods.md#push-recovery).

    With the ZMP p_j held in the support polygon S_j over tick j, xi_j = a xi_(j+1) +
    (1 - a) p_j, a = exp(-w_p T); so n . xi_k <= h_k(n) with h_k = (1 - a) h_(S_k) + a
    h_(k+1) and h_(S) the support function of S (the largest n . v over its vertices). At
    the last tick survival (:func:`zmpbench.loop.survived`) bounds xi within 0.05 m (1 +
    1/w_p) of the final ZMP on each axis: h_(n-1)(n) = n . p_final + 0.05 (1 + 1/w_p)
    (|nx| + |ny|). A DCM beyond one half-plane cannot survive, whatever the controller
    commands: a trial stops there as a fall, with the answer it would have reached.
    ``directions`` unit normals evenly spaced (the axes among them).
    """
    angles = np.arange(directions) * (2.0 * np.pi / directions)
    normals = np.column_stack([np.cos(angles), np.sin(angles)])  # (D, 2)
    support = np.array([(np.asarray(p) @ normals.T).max(axis=0) for p in reference.polygons])
    per_tick = support[reference.polygon_index]  # (n, D)
    w = plant.omega
    a = math.exp(-w * plant.dt_s)
    box = SURVIVE_POSITION_M + SURVIVE_VELOCITY_M_S / w
    h = np.empty_like(per_tick)
    h[-1] = normals @ reference.zmp[-1] + box * np.abs(normals).sum(axis=1)
    for k in range(reference.n - 2, -1, -1):
        h[k] = (1.0 - a) * per_tick[k] + a * h[k + 1]
    h += VIABILITY_MARGIN_M
    return Viability(tuple(map(tuple, normals.tolist())), list(map(tuple, h.tolist())))
