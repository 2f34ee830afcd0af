"""The footstep timeline of ``mpc-stepping`` (:mod:`zmpbench.generators.mpc_stepping`):
which feet carry each sample of a plan, with what weights, and the polygons of chosen
feet (docs/methods.md#mpc-stepping).

The feet are numbered as slots: 0 the initial left foot, 1 the initial right foot, 2 + i
the foot of step i. The phases are laid out exactly as
:func:`zmpbench.plans.build_reference` lays them out (the same rounding of the phase
boundaries to samples), and every sample gets the one or two slots its support polygon
is made of and the convex weights of the ramped reference ZMP over them (1 in single
support, (1 - s, s) along a transfer, 1/2 each while standing; a stepped reference's
transfer is at its end already), so that the nominal reference is ``weights @ planned
positions``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zmpbench.geometry import convex_hull, foot_polygon, halfplanes
from zmpbench.plans import Foot, FootstepPlan


@dataclass(frozen=True)
class Timeline:
    """Per sample of a plan sampled every dt_s: ``feet`` (n, 2) the slots of its support
    polygon (second -1 in single support), ``weights`` (n, 2) the reference ZMP's convex
    weights on them; per slot: ``placements`` (the planned Foot), ``landing`` (the first
    sample it carries weight, 0 for the initial feet), ``previous`` (the slot it lands
    beside: the stance foot of its swing, -1 for the initial feet) and ``side`` (+1 left,
    -1 right)."""

    feet: np.ndarray
    weights: np.ndarray
    placements: list[Foot]
    landing: np.ndarray
    previous: np.ndarray
    side: np.ndarray

    @property
    def n(self) -> int:
        return self.feet.shape[0]


def timeline(plan: FootstepPlan, dt_s: float, convention: str = "ramped") -> Timeline:
    """The :class:`Timeline` of ``plan`` at the period dt_s [s], its weights those of the
    reference of ``convention`` ("stepped": a transfer's samples already at its end)."""
    steps = plan.steps
    placements, previous, side = timeline_slots(plan)
    support = [int(previous[2])] + [2 + i for i in range(len(steps) - 1)]
    # phases: (duration, start weights {slot: w}, end weights, polygon slots, transfer)
    both0 = {0: 0.5, 1: 0.5}
    phases: list[tuple[float, dict, dict, tuple[int, ...], bool]] = []
    phases.append((plan.standing_start_s, both0, both0, (0, 1), False))
    current: dict = both0
    for j, step in enumerate(steps):
        s_j = support[j]
        ds_feet = (0, 1) if j == 0 else (support[j - 1], s_j)
        phases.append((step.double_support_s, current, {s_j: 1.0}, ds_feet, True))
        phases.append((step.single_support_s, {s_j: 1.0}, {s_j: 1.0}, (s_j,), False))
        current = {s_j: 1.0}
        if step.pause_s > 0 and j < len(steps) - 1:
            mid = {s_j: 0.5, 2 + j: 0.5}
            phases.append((step.double_support_s, current, mid, (s_j, 2 + j), True))
            phases.append((step.pause_s, mid, mid, (s_j, 2 + j), False))
            current = mid
    last = 2 + len(steps) - 1
    end_mid = {support[-1]: 0.5, last: 0.5}
    phases.append((plan.final_double_support_s, current, end_mid, (support[-1], last), True))
    phases.append((plan.standing_end_s, end_mid, end_mid, (support[-1], last), False))

    edges = np.rint(np.cumsum([0.0] + [p[0] for p in phases]) / dt_s).astype(int)
    n = int(edges[-1]) + 1
    feet = np.full((n, 2), -1, dtype=int)
    weights = np.zeros((n, 2))
    for i, (_, start, end, slots, transfer) in enumerate(phases):
        k0, k1 = int(edges[i]), int(edges[i + 1])
        if k1 <= k0:
            continue
        feet[k0:k1, : len(slots)] = slots
        s = (np.arange(k0, k1) - k0) / (k1 - k0) if transfer else np.zeros(k1 - k0)
        if transfer and convention == "stepped":
            s = np.ones(k1 - k0)
        for col, slot in enumerate(slots):
            w = (1 - s) * start.get(slot, 0.0) + s * end.get(slot, 0.0)
            weights[k0:k1, col] = w
    feet[-1], weights[-1] = feet[-2], weights[-2]
    # the final sample holds the end of the last phase (as build_reference's zmp[-1])
    weights[-1] = [end_mid[feet[-1, 0]], end_mid.get(int(feet[-1, 1]), 0.0)]
    n_slots = len(placements)
    landing = np.zeros(n_slots, dtype=int)
    for slot in range(2, n_slots):
        carried = np.flatnonzero((feet == slot).any(axis=1))
        landing[slot] = int(carried[0]) if carried.size else n
    return Timeline(feet, weights, placements, landing, previous, side)


def shifted(foot: Foot, offset: np.ndarray) -> Foot:
    """``foot`` moved by offset (2,) [m], its yaw kept."""
    return Foot(foot.x + float(offset[0]), foot.y + float(offset[1]), foot.yaw)


def support_polygon(
    feet: list[Foot], weights: tuple[float, ...], length_m: float, width_m: float, exact: bool
) -> np.ndarray:
    """CCW vertices of a sample's support polygon on ``feet`` (one or two placements).

    One foot: its rectangle. Two feet and ``exact``: the convex hull of both rectangles.
    Two feet otherwise: the Minkowski combination w_a P_a + w_b P_b of the rectangles with
    the reference ZMP's weights, which lies inside their hull wherever the feet are, and
    moves with w_a d_a + w_b d_b when they move by d_a, d_b: linear in the feet
    (docs/methods.md#mpc-stepping).
    """
    rects = [foot_polygon(f, length_m, width_m) for f in feet]
    if len(rects) == 1:
        return rects[0]
    if exact:
        return convex_hull(np.vstack(rects))
    wa, wb = weights
    if wa < 1e-9 or wb < 1e-9:
        return rects[0] if wa >= wb else rects[1]
    sums = (wa * rects[0])[:, None, :] + (wb * rects[1])[None, :, :]
    return convex_hull(sums.reshape(-1, 2))


def rotation(yaw: float) -> np.ndarray:
    """R (2, 2) of a yaw [rad]: world = R @ local."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def box_violations(
    plan: FootstepPlan, forward_m: float, lateral_min_m: float, lateral_max_m: float
) -> list[str]:
    """The planned steps outside the reachability box, in words: step i relative to the
    foot it lands beside, in that foot's frame, must have |x| <= forward_m and a lateral
    offset toward its own side within [lateral_min_m, lateral_max_m]."""
    line = timeline_slots(plan)
    out = []
    for i, step in enumerate(plan.steps):
        prev = line[0][line[1][2 + i]]
        rel = rotation(prev.yaw).T @ (step.foot.xy - prev.xy)
        lateral = line[2][2 + i] * rel[1]
        if abs(rel[0]) > forward_m + 1e-12 or not (
            lateral_min_m - 1e-12 <= lateral <= lateral_max_m + 1e-12
        ):
            out.append(
                f"step {i + 1} is {rel[0]:+.3g} m forward and {lateral:.3g} m outward of the "
                "foot it lands beside"
            )
    return out


def nearer_timeline(
    timelines: dict, xy: np.ndarray, reference: np.ndarray, ticks: np.ndarray
) -> Timeline | None:
    """Of the ramped and the stepped timelines, the one whose planned reference (planned
    positions ``xy`` (slots, 2)) at ``ticks`` is the nearer to ``reference`` (M, 2); None
    while both are as near (no transfer in sight): the plan does not say its convention,
    its reference does."""
    misses = []
    for line in timelines.values():
        feet = line.feet[ticks]
        nominal = (line.weights[ticks][:, :, None] * xy[np.where(feet < 0, 0, feet)]).sum(1)
        misses.append((float(np.abs(nominal - reference).max()), line))
    (ramped, line_r), (stepped, line_s) = misses
    if abs(ramped - stepped) <= 1e-9:
        return None
    return line_r if ramped < stepped else line_s


def box_rows(
    line: Timeline,
    slot: int,
    prev: int,
    landed: np.ndarray | None,
    forward_m: float,
    lateral_min_m: float,
    lateral_max_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R^T (2, 2), lower (2,), upper (2,)) of the reachability rows of ``slot`` on
    R^T (d_slot - d_prev) (docs/methods.md#mpc-stepping, 6b.3), R the planned yaw of the
    foot ``prev`` it lands beside; ``landed``: that foot's offset (2,) [m] once it has
    landed (then a constant in the bounds), None while it is a variable too."""
    Rt = rotation(line.placements[prev].yaw).T
    shift = Rt @ (line.placements[slot].xy - line.placements[prev].xy)
    if landed is not None:
        shift = shift - Rt @ landed
    across = (lateral_min_m, lateral_max_m)
    if line.side[slot] < 0:  # a right foot lands to the right of the left one
        across = (-lateral_max_m, -lateral_min_m)
    lo, hi = np.array([-forward_m, across[0]]), np.array([forward_m, across[1]])
    return Rt, lo - shift, hi - shift


def timeline_slots(plan: FootstepPlan) -> tuple[list[Foot], np.ndarray, np.ndarray]:
    """(placements, previous, side) of :class:`Timeline` without the sampling."""
    placements = [plan.left, plan.right] + [s.foot for s in plan.steps]
    first_support = 1 if plan.first_swing == "left" else 0
    previous = np.full(len(placements), -1)
    side = np.ones(len(placements))
    side[1] = -1.0
    moving = 0 if plan.first_swing == "left" else 1
    for i in range(len(plan.steps)):
        previous[2 + i] = first_support if i == 0 else 2 + i - 1
        side[2 + i] = 1.0 if moving == 0 else -1.0
        moving = 1 - moving
    return placements, previous, side


__all__ = [
    "Timeline",
    "box_rows",
    "nearer_timeline",
    "box_violations",
    "halfplanes",
    "rotation",
    "shifted",
    "support_polygon",
    "timeline",
    "timeline_slots",
]
