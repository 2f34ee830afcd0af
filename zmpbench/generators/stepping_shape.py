"""The part of a tick's QP in ``mpc-stepping`` (:mod:`zmpbench.generators.mpc_stepping`)
that its footstep timeline alone fixes, built once per tick and kept
(docs/methods.md#mpc-stepping).

Which slots carry each predicted sample, with what weights, and which of them are free,
follow from the tick once the plan and its convention are known; so do the weights W,
the Hessian's inverse, the footstep part of the gradient's maps, the reachability rows'
coefficients and the polygon rows with every foot at its planned position. What the
state, the window and the feet that have landed add (the ZMP reference, the bounds) is
the generator's, per tick: a landed foot's single support rectangle, and a transfer's
Minkowski combination, move with its offset (their normals stay, their offsets move by
the normals times the translation), so only a double support on two landed feet (their
hull) needs its polygon anew.
"""

from __future__ import annotations

import copy
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from zmpbench.generators.stepping_timeline import Timeline, rotation, support_polygon
from zmpbench.geometry import MAX_EDGES, halfplanes
from zmpbench.plans import Foot


@dataclass
class TickShape:
    """The timeline's part of one tick's QP, variables [z_x (M), z_y (M), d_x (F), d_y (F)];
    never changed once built.

    free (F,): the free slots; W (M, F): their weights in each sample's reference; P_inv
    (n, n), n = 2 M + 2 F, of the Hessian, whose blocks beside H are coupling (M, F) = G_r W
    and feet_block (F, F) (:meth:`hessian`, 6b.2); q_r (F, M), q_x (F, 3): the footsteps'
    gradient q_d = q_r r + q_x x0 per axis; boxes (F,): per free slot its previous slot and
    whether that one is free too. The constraint matrix A is ``values`` scattered at
    :func:`scatter_index` (F): the polygon rows (MAX_EDGES per sample) of the planned
    feet, then the reachability rows (6b.3); g (M, MAX_EDGES): the polygons' offsets.
    feet (M, 2): each sample's slots (0 for none); moves (M, 2, 2): per sample the weights
    of its landed slots in its reference ([:, 0]) and in its polygon's translation
    ([:, 1]); exact: the samples (index, slots) on the hull of two landed feet, whose rows
    are left at zero here.
    """

    free: list[int]
    W: np.ndarray
    P_inv: np.ndarray
    coupling: np.ndarray
    feet_block: np.ndarray
    q_r: np.ndarray
    q_x: np.ndarray
    boxes: list[tuple[int, bool]]
    values: np.ndarray
    g: np.ndarray
    feet: np.ndarray
    moves: np.ndarray
    exact: list[tuple[int, tuple[int, ...]]]

    def hessian(self, H1: np.ndarray) -> np.ndarray:
        """P (n, n) = per axis [[H, G_r W], [W^T G_r^T, W^T R_rr W + q_step I]] (6b.2)."""
        M, F = self.W.shape
        n = 2 * M + 2 * F
        P = np.zeros((n, n))
        for axis in range(2):
            z, d = slice(axis * M, (axis + 1) * M), slice(2 * M + axis * F, 2 * M + (axis + 1) * F)
            P[z, z], P[z, d], P[d, z], P[d, d] = H1, self.coupling, self.coupling.T, self.feet_block
        return P

    def on_hulls(self, hull: Callable[[tuple], tuple]) -> tuple[np.ndarray, np.ndarray]:
        """(values, g) with the rows of the ``exact`` samples those of ``hull(slots)``
        ((vertices, G (MAX_EDGES, 2), g (MAX_EDGES,)) of the chosen feet's hull)."""
        values, g = self.values.copy(), self.g.copy()
        n_poly = g.size
        for j, slots in self.exact:
            _, G_j, g[j] = hull(slots)
            rows = slice(j * MAX_EDGES, (j + 1) * MAX_EDGES)
            values[rows], values[n_poly:][rows] = G_j[:, 0], G_j[:, 1]
        return values, g


def copy_sharing(obj: Any, memo: dict, shared: frozenset, caches: frozenset) -> Any:
    """A deep copy of ``obj`` that keeps its attributes named in ``shared`` (never changed
    once made) and gets a new dictionary of the same entries for those in ``caches``
    (whose entries never change): a push trial copies a generator many times."""
    out = object.__new__(type(obj))
    memo[id(obj)] = out
    for name, value in vars(obj).items():
        if name in shared:
            out.__dict__[name] = value
        elif name in caches:
            out.__dict__[name] = dict(value)
        else:
            out.__dict__[name] = copy.deepcopy(value, memo)
    return out


def scatter_index(M: int, F: int) -> np.ndarray:
    """Flat indices into A (M MAX_EDGES + 2 F, 2 M + 2 F) of :attr:`TickShape.values`: the
    polygon rows' z_x, z_y coefficients (one per row, on its sample), their d_x, d_y
    coefficients (F per row), then the reachability rows whole."""
    n, n_poly = 2 * M + 2 * F, M * MAX_EDGES
    rows, samples = np.arange(n_poly), np.repeat(np.arange(M), MAX_EDGES)
    d = (rows[:, None] * n + 2 * M + np.arange(F)[None, :]).ravel()
    box = np.arange(n_poly * n, (n_poly + 2 * F) * n)
    return np.concatenate([rows * n + samples, rows * n + M + samples, d, d + F, box])


class TickShapes:
    """The :class:`TickShape` of each tick of one timeline ``line``, built on first use
    and kept for the ticks a walk passes again: the trials of a bisection resume from one
    tick and re-solve the ticks after it, and a stepped reference repeats a shape for
    several ticks. Built from the MPC's constants (``H1_inv`` (M, M) = H^-1, ``G_r`` (M, M)
    = d^2 J / dz dr, ``R_rr``, ``R_rx``, ``q_step``), the predicted samples' ticks ahead
    (``sample_index`` (M,)) and the foot's size [m]; at most ``limit`` ticks kept (the least
    recently used dropped). A copy of a generator (a push trial) shares the cache: what it
    holds is a function of the tick alone, whatever state the copy is in."""

    def __init__(
        self,
        line: Timeline,
        sample_index: np.ndarray,
        constants: dict,
        foot_m: tuple[float, float],
        limit: int = 1536,
    ) -> None:
        self.line, self.sample_index, self.constants = line, sample_index, constants
        self.foot_m, self.limit = foot_m, limit
        self.landing = line.landing.tolist()
        self.by_tick: OrderedDict[int, TickShape] = OrderedDict()
        self.by_content: dict[tuple, TickShape] = {}
        self.samples: dict[tuple, tuple] = {}
        self.combinations: dict[tuple, tuple] = {}
        #: per slot, R^T of its planned yaw: the frame of a step landing beside it (6b.3)
        self.box_rotation = [rotation(foot.yaw).T for foot in line.placements]

    def __deepcopy__(self, memo: dict) -> TickShapes:
        return self

    def at(self, k: int) -> TickShape:
        """Tick k's shape."""
        by_tick = self.by_tick
        shape = by_tick.get(k)
        if shape is not None:
            by_tick.move_to_end(k)
            return shape
        line = self.line
        ticks = np.minimum(k + self.sample_index, line.n - 1)
        feet_k, weights_k = line.feet[ticks], line.weights[ticks].round(12)
        feet, landing = feet_k.tolist(), self.landing
        free = sorted({s for row in feet for s in row if s >= 0 and landing[s] > k})
        key = (feet_k.tobytes(), weights_k.tobytes(), tuple(free))
        shape = self.by_content.get(key)
        if shape is None:
            if len(self.by_content) >= 64:  # a stepped reference's repeats are neighbours
                self.by_content.clear()
            shape = self._build(feet, weights_k.tolist(), free)
            shape.feet = np.maximum(feet_k, 0)
            self.by_content[key] = shape
        by_tick[k] = shape
        if len(by_tick) > self.limit:
            by_tick.popitem(last=False)
        return shape

    def _build(self, feet: list, weights: list, free: list[int]) -> TickShape:
        c, line = self.constants, self.line
        M, F = len(feet), len(free)
        column = {s: i for i, s in enumerate(free)}
        W, table, moves, exact = [[0.0] * F for _ in feet], [], [], []
        for j, (a, b), (wa, wb) in zip(range(M), feet, weights, strict=True):
            a_free, b_free = a in column, b in column
            if a_free:
                W[j][column[a]] += wa
            if b_free:
                W[j][column[b]] += wb
            key = (a, b, wa, wb, a_free, b_free)
            rows = self.samples.get(key)
            if rows is None:
                if len(self.samples) > 4096:  # a long walk's transfers: keep memory bounded
                    self.samples.clear()
                rows = self.samples[key] = self._sample(*key)
            if rows is _EXACT:
                exact.append((j, (a, b)))
                rows = _NO_ROWS
            table.append(rows[0])
            moves.append(((0.0 if a_free else wa, 0.0 if b_free or b < 0 else wb), rows[1]))
        W, table = np.array(W).reshape(M, F), np.array(table)  # table: Gx, Gy, g per sample
        coupling = c["G_r"] @ W
        feet_block = W.T @ c["R_rr"] @ W + c["q_step"] * np.eye(F)
        # the axes decouple in the cost: per axis [[H1, C], [C^T, D]]^-1 by its Schur
        # complement on the precomputed H1^-1 (a dense inverse per tick costs 10x more)
        K = c["H1_inv"] @ coupling
        schur_inv = small_inverse(feet_block - coupling.T @ K) if F else np.zeros((0, 0))
        KS = K @ schur_inv
        inv_zz, inv_zd = c["H1_inv"] + KS @ K.T, -KS
        n = 2 * M + 2 * F
        P_inv = np.zeros((n, n))
        for axis in range(2):
            z, d = slice(axis * M, (axis + 1) * M), slice(2 * M + axis * F, 2 * M + (axis + 1) * F)
            P_inv[z, z], P_inv[z, d], P_inv[d, z], P_inv[d, d] = (
                inv_zz, inv_zd, inv_zd.T, schur_inv,
            )  # fmt: skip
        A_box, boxes = np.zeros((2 * F, n)), []
        for i, slot in enumerate(free):
            prev = int(line.previous[slot])
            boxes.append((prev, prev in column))
            Rt = self.box_rotation[prev]
            for axis in range(2):
                if prev in column:
                    A_box[2 * i : 2 * i + 2, 2 * M + axis * F + column[prev]] = -Rt[:, axis]
                A_box[2 * i : 2 * i + 2, 2 * M + axis * F + i] = Rt[:, axis]
        Gx, Gy = table[:, :MAX_EDGES], table[:, MAX_EDGES : 2 * MAX_EDGES]
        d_cols = [-(G[:, :, None] * W[:, None, :]).ravel() for G in (Gx, Gy)]
        values = np.concatenate([Gx.ravel(), Gy.ravel(), *d_cols, A_box.ravel()])
        q_r, q_x = W.T @ c["R_rr"], W.T @ c["R_rx"]
        g = table[:, 2 * MAX_EDGES :]
        return TickShape(
            free, W, P_inv, coupling, feet_block, q_r, q_x, boxes, values, g, None,
            np.array(moves), exact,
        )  # fmt: skip

    def _sample(self, a: int, b: int, wa: float, wb: float, a_free: bool, b_free: bool):
        """(Gx, Gy, g (3 MAX_EDGES,), poly_w (2,)) of a sample on slots a, b (b = -1 in
        single support) with weights wa, wb, every foot at its planned position: the
        half-planes G z <= g of its polygon (:func:`stepping_timeline.support_polygon`) and
        the weights of its landed slots in that polygon's translation; or _EXACT for two
        landed feet (their hull is not a translation of the planned one)."""
        if b >= 0 and not (a_free or b_free):
            return _EXACT
        placements = self.line.placements
        if b >= 0 and wa >= 1e-9 and wb >= 1e-9:  # w_a P_a + w_b P_b
            moves = (wa, wb)
            G, g = self._combination(placements[a].yaw, placements[b].yaw, wa, wb)
            g = g + G @ (wa * placements[a].xy + wb * placements[b].xy)
        else:  # one rectangle (of the two, the heavier: support_polygon)
            moves = (1.0, 0.0) if b < 0 or wa >= wb else (0.0, 1.0)
            foot = placements[a if moves[0] else b]
            G, g = halfplanes(support_polygon([foot], (1.0,), *self.foot_m, True))
        poly_w = (0.0 if a_free else moves[0], 0.0 if b_free else moves[1])
        return np.concatenate([G[:, 0], G[:, 1], g]), poly_w

    def _combination(self, yaw_a: float, yaw_b: float, wa: float, wb: float):
        """Half-planes (G, g) of w_a P_a + w_b P_b for rectangles P_a, P_b of yaws yaw_a,
        yaw_b [rad] centred at the origin (:func:`stepping_timeline.support_polygon`);
        cached: the combination of two placed feet is this one moved by w_a c_a + w_b c_b."""
        key = (yaw_a, yaw_b, wa, wb)
        out = self.combinations.get(key)
        if out is None:
            feet = [Foot(0.0, 0.0, yaw_a), Foot(0.0, 0.0, yaw_b)]
            vertices = support_polygon(feet, (wa, wb), *self.foot_m, False)
            if len(self.combinations) > 4096:
                self.combinations.clear()
            out = self.combinations[key] = halfplanes(vertices)
        return out


def small_inverse(S: np.ndarray) -> np.ndarray:
    """The inverse of a small symmetric positive definite S (F, F): closed form for F <= 2
    (the footstep block: at most two steps in a horizon, mostly), LAPACK beyond."""
    if S.shape[0] == 1:
        return 1.0 / S
    if S.shape[0] == 2:
        (a, b), (c, d) = S.tolist()
        return np.array([[d, -b], [-c, a]]) / (a * d - b * c)
    return np.linalg.inv(S)


#: a sample whose polygon is the hull of two landed feet (built per tick by the generator)
_EXACT = ("exact",)
#: its rows in the shape: zero (the generator fills them in)
_NO_ROWS = (np.zeros(3 * MAX_EDGES), (0.0, 0.0))

__all__ = ["TickShape", "TickShapes", "copy_sharing", "scatter_index", "small_inverse"]
