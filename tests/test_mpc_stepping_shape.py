"""The timeline's part of mpc-stepping's QP, kept per tick (stepping_shape): kept shapes
equal fresh builds at every tick of a walk and of its push trials, the rows on moved
feet equal the polygons of the chosen feet built directly, and a copy of the generator
shares what never changes without the copies leaking into each other."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from zmpbench.generators.mpc_stepping import MpcStepping
from zmpbench.generators.stepping_shape import TickShapes, small_inverse
from zmpbench.generators.stepping_timeline import support_polygon
from zmpbench.geometry import MAX_EDGES, halfplanes
from zmpbench.loop import run_loop
from zmpbench.model import CartTable
from zmpbench.plans import Foot, FootstepPlan, Step, build_reference
from zmpbench.push import FeedbackKicks, Push, kick_direction, kick_text, kick_time
from zmpbench.runner import OnlineTicks

#: three steps of 0.3 m, standing just longer than the 1.6 s horizon
PLAN = FootstepPlan(
    left=Foot(0.0, 0.1),
    right=Foot(0.0, -0.1),
    steps=tuple(Step(Foot(0.3 * (i + 1), 0.1 if i % 2 == 0 else -0.1)) for i in range(3)),
    standing_start_s=1.7,
    standing_end_s=1.0,
)
ARRAYS = ("W", "P_inv", "coupling", "feet_block", "q_r", "q_x", "values", "g", "feet", "moves")


@pytest.fixture(scope="module", params=["ramped", "stepped"])
def walk(request):
    return build_reference(PLAN, 0.005, request.param, f"three-steps-{request.param}")


def close(a: np.ndarray, b: np.ndarray, rel: float = 1e-12) -> bool:
    """a and b of one shape, equal to ``rel`` of their magnitude (at least 1)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    return a.shape == b.shape and float(np.abs(a - b).max(initial=0.0)) <= rel * scale


def test_kept_shapes_equal_fresh_builds_at_every_tick(walk, monkeypatch):
    """Every shape a walk and two push trials resumed from its copy use, most of the
    trials' ones kept from the walk, equals one built from nothing for its tick."""
    at, kept = TickShapes.at, []

    def checked(self: TickShapes, k: int):
        kept.append(k in self.by_tick)
        shape = at(self, k)
        fresh = at(TickShapes(self.line, self.sample_index, self.constants, self.foot_m), k)
        assert (shape.free, shape.boxes, shape.exact) == (fresh.free, fresh.boxes, fresh.exact)
        for name in ARRAYS:
            assert close(getattr(shape, name), getattr(fresh, name)), (k, name)
        return shape

    monkeypatch.setattr(TickShapes, "at", checked)
    push = Push("forward", "single", step=2)
    t_s, direction = kick_time(walk.plan, push), kick_direction(walk.plan, push)
    kicks = FeedbackKicks(MpcStepping, walk, CartTable(), t_s, direction)
    walked = len(kept)
    assert walked >= walk.n - 1
    for speed_m_s in (0.3, 0.8):
        kicks.survives(speed_m_s)
    trials = kept[walked:]
    assert len(trials) > 100 and np.mean(trials) > 0.9


def direct_rows(gen: MpcStepping, window: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per predicted sample (G (MAX_EDGES, 2), upper (MAX_EDGES,)) of its polygon rows in
    the frame at window[0], built directly from the feet: landed ones where they were
    placed, free ones where planned (docs/methods.md#mpc-stepping)."""
    line, plan, k, origin = gen.timeline, gen._plan, gen.k, window[0]
    out = []
    for t in np.minimum(k + gen.sample_index, line.n - 1):
        slots = [int(s) for s in line.feet[t] if s >= 0]
        weights = tuple(float(w) for w in line.weights[t][: len(slots)].round(12))
        free = [s for s in slots if line.landing[s] > k]
        feet = [line.placements[s] if s in free else gen.placement(s) for s in slots]
        size = (plan.foot_length_m, plan.foot_width_m)
        G, g = halfplanes(support_polygon(feet, weights, *size, exact=not free))
        out.append((G, g - G @ origin))
    return out


def sorted_rows(G: np.ndarray, upper: np.ndarray) -> np.ndarray:
    rows = np.column_stack([G, upper])
    return rows[np.lexsort(np.round(rows.T[::-1], 9))]


def test_rows_on_moved_feet_equal_the_polygons_of_the_chosen_feet(walk):
    """At every tick of a kicked walk, whose steps move, each sample's polygon rows (its
    normals on its ZMP, the bound) and the reference the QP tracks equal those built
    from the chosen feet directly: a landed foot's polygon is the planned one moved."""
    push = Push("forward", "single", step=2)
    t_s = kick_time(walk.plan, push)
    kick = kick_text(t_s, kick_direction(walk.plan, push), 0.5)
    gen = MpcStepping()
    traj = run_loop(gen, walk, loop="feedback", disturbances=kick)
    assert traj.ok and traj.extras["footstep_shift_max_m"] > 0.02
    gen = MpcStepping()
    model = CartTable(dt_s=walk.dt_s)
    gen.setup(model)
    ticks = OnlineTicks(gen, "t", walk, gen.preview(model))
    gen.reset(walk.x0.copy(), walk.zmp[0].copy())
    M, moved_ticks = gen.M, 0
    for k in range(walk.n - 1):
        window, state = ticks.window(k), traj.com[k]
        if k:  # the generator's QP at tick k from the kicked walk's state
            local = state.copy()
            local[0] -= window[0]
            P, P_inv, q, A, lower, upper, free = gen.qp(window, window[0], local)
            assert close(P @ P_inv, np.eye(len(q)), 1e-9)
            for j, (G, bound) in enumerate(direct_rows(gen, window)):
                rows = slice(j * MAX_EDGES, (j + 1) * MAX_EDGES)
                ours = sorted_rows(A[rows][:, [j, M + j]], upper[rows])
                assert close(ours, sorted_rows(G, bound)), (k, j)
            landed = [s for s in range(len(gen.offsets)) if gen.timeline.landing[s] <= k]
            moved_ticks += bool(np.abs(gen.offsets[landed]).max() > 0.02)
        gen.step(window, **{**ticks.inputs(k), "state": state})
    assert moved_ticks > 100


def test_a_copy_shares_what_never_changes_and_leaks_nothing(walk):
    """A copy at tick K shares the set-up and the kept shapes; kicked for 150 ticks, it
    changes neither the original, which then goes on as a generator never copied."""
    model = CartTable(dt_s=walk.dt_s)
    gens = [MpcStepping(), MpcStepping()]
    for gen in gens:
        gen.setup(model)
        gen.reset(walk.x0.copy(), walk.zmp[0].copy())
    ticks = OnlineTicks(gens[0], "t", walk, gens[0].preview(model))
    K = int(kick_time(walk.plan, Push("forward", "single", step=2)) / walk.dt_s)
    for k in range(K):
        for gen in gens:
            gen.step(ticks.window(k), **ticks.inputs(k))
    copied = copy.deepcopy(gens[0])
    assert copied._shapes is gens[0]._shapes and copied.mats is gens[0].mats
    assert copied.offsets is not gens[0].offsets and copied._hulls is not gens[0]._hulls
    for k in range(K, K + 150):
        pushed = copied.x.copy()
        pushed[1, 0] += 0.005  # pushed forward, tick after tick
        copied.step(ticks.window(k), **{**ticks.inputs(k), "state": pushed})
    assert np.abs(copied.offsets - gens[1].offsets).max() > 2e-3
    for k in range(K, walk.n - 1):
        out = [gen.step(ticks.window(k), **ticks.inputs(k))[0] for gen in gens]
        assert close(out[0], out[1])
    assert close(gens[0].offsets, gens[1].offsets)


@pytest.mark.parametrize("size", [1, 2, 3])
def test_small_inverse_is_the_inverse(size):
    rng = np.random.default_rng(size)
    L = rng.normal(size=(size, size))
    S = L @ L.T + size * np.eye(size)
    assert close(small_inverse(S) @ S, np.eye(size), 1e-13)
