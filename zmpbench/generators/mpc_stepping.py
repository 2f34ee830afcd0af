"""Linear MPC that places the next footsteps (after Herdt, Diedam, Wieber, Dimitrov,
Mombaur and Diehl, "Online walking motion generation with automatic footstep placement",
Advanced Robotics 2010), re-solved every tick (docs/methods.md#mpc-stepping).

The prediction, the stage cost and the Riccati terminal cost are those of ``mpc``
(:mod:`zmpbench.generators.mpc_prediction`, jerk term "jerk", no velocity term); the
decision variables are the predicted ZMPs z (both axes) and the offsets d_i = f_i - f_i^plan
of the footsteps that land inside the horizon from their planned positions. The foot in
contact, and every foot that has landed, is fixed; the yaws are the plan's, fixed in
advance, so that every row below is linear in (z, d):

    min  J_mpc(z; r + W d) + q_step/2 sum_i |d_i|^2
    s.t. G_j (z_j - W_j d) <= g_j      ZMP of sample j in the polygon of its feet
         b_lo <= R_p^T (d_i - d_p) + R_p^T (f_i^plan - f_p^plan) <= b_hi    reachability

where r is the reference window (the plan's reference ZMP), W (M, F) the convex weights
of each sample's reference ZMP on its free feet (:mod:`zmpbench.generators.
stepping_timeline`): the reference moves with the feet it rests on, so undisturbed the
planned footsteps are the minimiser (d = 0). (G_j, g_j) is the foot's rectangle in single
support; in a double support whose feet have both landed the hull of the two chosen feet;
otherwise the Minkowski combination w_a P_a + w_b P_b of the two rectangles with the
reference's weights, which lies inside their hull wherever the feet land (a conservative,
linear stand-in for the hull). The box is in the frame of the foot p the step lands
beside: |x| <= forward_m, and toward the step's own side lateral_min_m to lateral_max_m.

Every answer satisfies the QP's optimality conditions: an active-set iteration
(:func:`zmpbench.qp_check.kkt_point`) from the previous tick's active set, then from the
empty one, returns only checked points; where it does not converge a qpsolvers back end
solves and its answer is accepted only through the same check. A tick with no checked
answer applies the previous plan (``failed_ticks``). What the timeline alone fixes of a
tick's QP is built once per tick and kept (:class:`zmpbench.generators.stepping_shape.
TickShapes`, shared by a push trial's copies). The chosen footsteps are in the
extras (``footsteps``); in the closed loop the plant's ZMP is held in the chosen feet
(``places_footsteps``, :meth:`MpcStepping.support_polygon`).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from zmpbench.errors import GeneratorFailure, ParameterError
from zmpbench.generators.base import OnlineGenerator
from zmpbench.generators.mpc_prediction import (
    PredictionGrid,
    closed_loop_spectral_radius,
    mpc_matrices_direct,
    riccati_cost,
)
from zmpbench.generators.stepping_qp import checked_solve, reference_blocks
from zmpbench.generators.stepping_shape import (
    TickShape,
    TickShapes,
    copy_sharing,
    scatter_index,
)
from zmpbench.generators.stepping_timeline import (
    box_rows,
    box_violations,
    halfplanes,
    nearer_timeline,
    shifted,
    support_polygon,
    timeline,
)
from zmpbench.geometry import MAX_EDGES
from zmpbench.model import CartTable
from zmpbench.params import check_non_negative, check_positive
from zmpbench.plans import FootstepPlan
from zmpbench.qp import check_solver

#: what a copy of the generator shares (never changed once made; TickShapes: see there)
_SHARED = frozenset(
    {"mats", "model", "H1", "H1_inv", "G_r", "R_rr", "R_rx", "_scatter", "_plan", "_shapes"}
    | {"_timelines", "timeline", "_planned_xy", "_landing", "_reach", "sample_index"}
)
#: caches whose entries never change: a copy gets its own dictionary of the same entries
_CACHES = frozenset({"_hulls", "_boxes", "_patched"})


class MpcStepping(PredictionGrid, OnlineGenerator):
    """Linear MPC with footstep placement (Herdt 2010): the next footsteps are variables.

    Parameters
    ----------
    mpc_dt_s : prediction period Tm [s] {> 0, a multiple of the control period}.
    horizon : prediction steps N; at least one step of the plan long {integer > 0}.
    q_zmp : weight of ZMP tracking {> 0}.
    r_jerk : weight of the jerk {> 0}.
    q_step : weight [1/m^2, relative to q_zmp] of the pull of each chosen footstep toward
        the planned one {> 0}.
    forward_m : reach [m] of a step along the heading of the foot it lands beside, either
        way {> 0}.
    lateral_min_m, lateral_max_m : reach [m] of a step across that foot, toward its own
        side {0 <= min < max}.
    solver : the qpsolvers back end solving a tick the active-set iteration does not
        settle (its answer is checked the same way) {a qpsolvers solver name}.
    max_changes : active-set changes the iteration may make per tick {integer > 0}.
    check_tol_m : how far [m] a back end's answer may lie from the checked point {> 0}.
    """

    description = (
        "Linear MPC that places the next footsteps (Herdt 2010): ZMPs and footstep "
        "positions in one QP; needs the footstep plan"
    )
    receives = frozenset({"plan", "state"})
    requires = ("qpsolvers",)  # the fallback back end (a core dependency): imported apart
    #: the closed loop holds the plant's ZMP in this generator's chosen feet
    places_footsteps = True

    def __init__(
        self,
        mpc_dt_s: float = 0.1,
        horizon: int = 16,
        q_zmp: float = 1.0,
        r_jerk: float = 1e-8,
        q_step: float = 10.0,
        forward_m: float = 0.5,
        lateral_min_m: float = 0.15,
        lateral_max_m: float = 0.4,
        solver: str = "osqp",
        max_changes: int = 40,
        check_tol_m: float = 1e-3,
    ) -> None:
        super().__init__()
        check_positive("mpc_dt_s", mpc_dt_s)
        check_positive("horizon", horizon, integer=True)
        check_positive("q_zmp", q_zmp)
        check_positive("r_jerk", r_jerk)
        check_positive("q_step", q_step)
        check_positive("forward_m", forward_m)
        check_non_negative("lateral_min_m", lateral_min_m)
        check_positive("lateral_max_m", lateral_max_m)
        if lateral_max_m <= lateral_min_m:
            raise ParameterError(
                f"lateral_max_m={lateral_max_m} must exceed lateral_min_m={lateral_min_m}"
            )
        check_solver("solver", solver)
        check_positive("max_changes", max_changes, integer=True)
        check_positive("check_tol_m", check_tol_m)
        self.mpc_dt_s = mpc_dt_s
        self.horizon = int(horizon)
        self.q_zmp = q_zmp
        self.r_jerk = r_jerk
        self.q_step = q_step
        self.forward_m = forward_m
        self.lateral_min_m = lateral_min_m
        self.lateral_max_m = lateral_max_m
        self.solver = solver
        self.max_changes = int(max_changes)
        self.check_tol_m = check_tol_m

    def setup(self, model: CartTable) -> None:
        super().setup(model)
        intervals = self.prediction_grid(model)
        S = riccati_cost(model, self.mpc_dt_s, self.q_zmp, self.r_jerk, 0.0)
        self.mats = mats = mpc_matrices_direct(
            model, intervals, self.q_zmp, self.r_jerk, 0.0, "jerk", S
        )
        M = self.M = len(intervals)
        self.H1 = mats.hessian[:M, :M]
        self.H1_inv = cho_solve(cho_factor(self.H1), np.eye(M))
        self.G_r = mats.gradient_map[:M, 6 : 6 + M]  # d^2 J / dz dr, per axis
        self.R_rr, self.R_rx = reference_blocks(mats, self.q_zmp, S)
        self._scatter: dict[int, np.ndarray] = {}  # per count of free slots
        self.spectral_radius = closed_loop_spectral_radius(
            SimpleNamespace(mats=mats, terminal="riccati"), model
        )

    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        self.x = np.asarray(x0, dtype=float).copy()
        self.u_prev = np.zeros(2)
        self.k = 0
        self.offsets = np.zeros((0, 2))  # per slot: chosen minus planned [m]
        self._plan: FootstepPlan | None = None
        self._solved: tuple[np.ndarray, np.ndarray] | None = None
        self.plan_age = 0
        self._active = (np.zeros(0, int), np.zeros(0, bool))
        self._hulls: dict = {}
        self._boxes: dict = {}
        self._patched: dict = {}
        self._shapes: TickShapes | None = None
        self.status: Counter[str] = Counter()
        self.failed_ticks = 0

    def _set_plan(self, plan: FootstepPlan) -> None:
        """Take a (new) plan: its timeline, checked against the box and the horizon."""
        bad = box_violations(plan, self.forward_m, self.lateral_min_m, self.lateral_max_m)
        if bad:
            raise ParameterError(
                f"the reachability box (forward_m={self.forward_m:g}, lateral_min_m="
                f"{self.lateral_min_m:g}, lateral_max_m={self.lateral_max_m:g}) excludes the "
                f"planned footsteps: {bad[0]}; widen forward_m, lateral_min_m or lateral_max_m"
            )
        longest = max(s.single_support_s + s.double_support_s for s in plan.steps)
        if self.horizon * self.mpc_dt_s < longest - 1e-9:
            need = math.ceil(longest / self.mpc_dt_s - 1e-9)
            raise ParameterError(
                f"horizon={self.horizon} ({self.horizon * self.mpc_dt_s:g} s) is shorter than "
                f"one step of the plan ({longest:g} s): give horizon={need} or more"
            )
        self._plan = plan
        self._timelines = {c: timeline(plan, self.model.dt_s, c) for c in ("ramped", "stepped")}
        self.timeline = self._timelines["ramped"]
        self._planned_xy = np.array([f.xy for f in self.timeline.placements])
        self._landing = self.timeline.landing.tolist()
        self._hulls, self._boxes, self._patched = {}, {}, {}
        self._shapes = self._tick_shapes()
        self._reach = (self.forward_m, self.lateral_min_m, self.lateral_max_m)
        kept = self.offsets[: len(self.timeline.placements)]
        self.offsets = np.zeros((len(self.timeline.placements), 2))
        self.offsets[: len(kept)] = kept

    def placement(self, slot: int):
        """The chosen placement of a slot (planned + its offset so far)."""
        foot = self.timeline.placements[slot]
        offset = self.offsets[slot]
        return foot if not offset.any() else shifted(foot, offset)

    def support_polygon(self, k: int) -> np.ndarray:
        """CCW vertices (v, 2) [m] of tick k's support polygon on the chosen (landed) feet."""
        tl = self.timeline
        return self._hull(tuple(s for s in tl.feet[min(k, tl.n - 1)].tolist() if s >= 0))[0]

    def _hull(self, slots: tuple) -> tuple:
        """(vertices (v, 2), G (MAX_EDGES, 2), g (MAX_EDGES,)) of the polygon of the landed
        ``slots`` at their chosen placements: a rectangle, or the hull of two; cached (a
        landed foot never moves again)."""
        out = self._hulls.get(slots)
        if out is None:
            plan, feet = self._plan, [self.placement(s) for s in slots]
            ones = (1.0,) * len(slots)
            vertices = support_polygon(feet, ones, plan.foot_length_m, plan.foot_width_m, True)
            out = self._hulls[slots] = (vertices, *halfplanes(vertices))
        return out

    def __deepcopy__(self, memo: dict) -> MpcStepping:
        """A copy (a push trial) that shares what never changes once made (the set-up, the
        plan, its timelines and :class:`TickShapes`): :func:`copy_sharing`."""
        return copy_sharing(self, memo, _SHARED, _CACHES)

    # -- one tick ------------------------------------------------------------------------
    def step(
        self,
        window: np.ndarray,
        plan: FootstepPlan | None = None,
        state: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """One tick; with ``state`` (3, 2) the measured CoM state (feedback mode), which
        returns the plan for tick k and the ZMP command (2,) over tick k."""
        if plan is None:
            raise GeneratorFailure("mpc-stepping needs the footstep plan (a ZMP CSV has none)")
        if plan is not self._plan:  # a new plan, or a copy of the same one (only taken)
            if plan != self._plan:
                self._set_plan(plan)
            self._plan = plan
        previous = self.x
        if state is not None:
            self.x = np.array(state, dtype=float)
        state = self.x
        origin = window[0]
        local = state.copy()
        local[0] -= origin
        shape = self._shape(window)
        x = self.solve(shape, *self._rows(shape, window, origin, local))
        if x is not None:
            M, F = self.M, len(shape.free)
            z = x[: 2 * M].reshape(2, M).T
            d = x[2 * M :].reshape(2, F).T
            self.offsets[shape.free] = d
            jerk = self.mats.jerk_z[0] @ z + self.mats.jerk_x[0] @ local
            self._solved = (z, local)
            self.plan_age = 0
        else:
            self.failed_ticks += 1
            jerk = self.fallback_jerk()
        self.plan_age += 1
        self.k += 1
        self.x = self.model.A @ state + self.model.B * jerk
        self.u_prev = jerk
        if previous is state:  # open loop
            return state, None
        return previous, self.x[0] - self.x[2] / self.model.omega2

    def qp(self, window: np.ndarray, origin: np.ndarray, local: np.ndarray):
        """(P, P^-1, q, A, lower, upper, free slots) of this tick's QP in the frame at
        ``origin`` (variables [z_x (M), z_y (M), d_x (F), d_y (F)])."""
        shape = self._shape(window)
        return (
            shape.hessian(self.H1),
            shape.P_inv,
            *self._rows(shape, window, origin, local),
            shape.free,
        )

    def _shape(self, window: np.ndarray) -> TickShape:
        """This tick's :class:`TickShape` (the convention chosen first, from ``window``)."""
        if len(self._timelines) > 1:
            ticks = np.minimum(self.k + self.sample_index, self.timeline.n - 1)
            self._convention_of(window[self.sample_index], ticks)
        return self._shapes.at(self.k)

    def _rows(self, shape: TickShape, window: np.ndarray, origin: np.ndarray, local: np.ndarray):
        """(q, A, lower, upper) of this tick's QP on its ``shape``: what the state, the
        window and the landed feet add (their offsets move the reference and the polygons
        they stand on)."""
        M, F = self.M, len(shape.free)
        n, n_poly = 2 * M + 2 * F, M * MAX_EDGES
        moved = shape.moves @ self.offsets[shape.feet]  # (M, 2, 2): the landed feet's
        fixed, shift = moved[:, 0], moved[:, 1] - origin  # in the reference, the polygon
        values, g = shape.values, shape.g
        if shape.exact:  # samples on the hull of two landed feet: its rows (W = 0 there)
            values, g = self._exact_rows(shape)
        Gx, Gy = values[:n_poly].reshape(M, MAX_EDGES), values[n_poly : 2 * n_poly].reshape(M, -1)
        upper_poly = g + Gx * shift[:, :1] + Gy * shift[:, 1:]
        A = np.zeros((n_poly + 2 * F, n))
        index = self._scatter.get(F)
        if index is None:
            index = self._scatter[F] = scatter_index(M, F)
        A.flat[index] = values
        r = window[self.sample_index] - origin + fixed
        p = np.concatenate(
            [local.ravel(order="F"), r.ravel(order="F"), self.u_prev, np.zeros(2 * M)]
        )
        q = np.empty(n)
        q[: 2 * M] = self.mats.gradient_map @ p
        q_d = shape.q_r @ r + shape.q_x @ local  # (F, 2)
        q[2 * M : 2 * M + F], q[2 * M + F :] = q_d[:, 0], q_d[:, 1]
        lower, upper = np.full(A.shape[0], -np.inf), np.empty(A.shape[0])
        upper[:n_poly] = upper_poly.ravel()
        for i, (slot, (prev, prev_free)) in enumerate(zip(shape.free, shape.boxes, strict=True)):
            box = self._boxes.get((slot, prev_free))
            if box is None:  # a landed previous foot never moves again: cached with it
                landed = None if prev_free else self.offsets[prev]
                box = box_rows(self.timeline, slot, prev, landed, *self._reach)
                self._boxes[(slot, prev_free)] = box
            row = n_poly + 2 * i
            lower[row : row + 2], upper[row : row + 2] = box[1], box[2]
        return q, A, lower, upper

    def _exact_rows(self, shape: TickShape) -> tuple[np.ndarray, np.ndarray]:
        """``shape``'s values and g with the rows of its samples on two landed feet
        (:meth:`TickShape.on_hulls`); kept with the shape, as the feet never move again."""
        found = self._patched.get(id(shape))
        if found is None or found[0] is not shape:
            if len(self._patched) > 256:
                self._patched.clear()
            found = self._patched[id(shape)] = (shape, *shape.on_hulls(self._hull))
        return found[1:]

    def _convention_of(self, reference: np.ndarray, ticks: np.ndarray):
        """The ramped or stepped timeline, as the window's ``reference`` (M, 2) at ``ticks``
        tells at the first transfer in sight (:func:`nearer_timeline`); then kept."""
        if len(self._timelines) > 1:
            line = nearer_timeline(self._timelines, self._planned_xy, reference, ticks)
            if line is not None:
                self.timeline, self._timelines = line, {"chosen": line}
                self._shapes = self._tick_shapes()
        return self.timeline

    def _tick_shapes(self) -> TickShapes:
        """A new cache of the current timeline's :class:`TickShape` per tick."""
        names = ("H1_inv", "G_r", "R_rr", "R_rx", "q_step")
        foot_m = (self._plan.foot_length_m, self._plan.foot_width_m)
        constants = {a: getattr(self, a) for a in names}
        return TickShapes(self.timeline, self.sample_index, constants, foot_m)

    def solve(self, shape: TickShape, q, A, lower, upper) -> np.ndarray | None:
        """The checked minimiser, or None (a failed tick):
        :func:`zmpbench.generators.stepping_qp.checked_solve`."""
        x, self._active = checked_solve(
            lambda: shape.hessian(self.H1), shape.P_inv, q, A, lower, upper, self._active,
            self.solver, self.max_changes, self.check_tol_m, self.status,
        )  # fmt: skip
        return x

    def fallback_jerk(self) -> np.ndarray:
        """The last successful plan's jerk (2,) at the current tick; zero past its end."""
        if self._solved is None or self.plan_age >= self.sample_index[-1]:
            return np.zeros(2)
        z, state = self._solved
        slot = int(np.searchsorted(self.interval_start, self.plan_age, side="right")) - 1
        return self.mats.jerk_z[slot] @ z + self.mats.jerk_x[slot] @ state

    def chosen_plan(self) -> FootstepPlan | None:
        """The plan with its footsteps where this generator placed them (None before a
        plan)."""
        if self._plan is None:
            return None
        steps = tuple(
            replace(s, foot=self.placement(2 + i)) for i, s in enumerate(self._plan.steps)
        )
        return replace(self._plan, steps=steps)

    @property
    def extras(self) -> dict:
        out = {
            "failed_ticks": getattr(self, "failed_ticks", 0),
            "solver_status": dict(getattr(self, "status", {})),
            "spectral_radius": getattr(self, "spectral_radius", float("nan")),
        }
        chosen = self.chosen_plan() if hasattr(self, "_plan") else None
        if chosen is not None:
            planned = np.array([s.foot.xy for s in self._plan.steps])
            xy = np.array([s.foot.xy for s in chosen.steps])
            out["footsteps"] = xy.round(12).tolist()
            out["footstep_shift_max_m"] = float(np.linalg.norm(xy - planned, axis=1).max())
        return out
