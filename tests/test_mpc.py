from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from zmpbench import make, run
from zmpbench.errors import ParameterError
from zmpbench.generators.exact import exact_com
from zmpbench.generators.mpc_prediction import horizon_intervals, mpc_matrices
from zmpbench.geometry import foot_polygon, halfplanes
from zmpbench.metrics import realized_zmp, support_violation
from zmpbench.model import CartTable
from zmpbench.plans import Foot
from zmpbench.qp import available_solvers, make_backend
from zmpbench.scenarios import get_scenario


def test_declared_preview_and_multi_rate_horizon(model):
    gen = make("mpc", mpc_dt_s=0.1, horizon=16)
    gen.setup(model)
    assert gen.preview(model) == 320  # 16 intervals of 0.1 s, in ticks of 0.005 s
    default = make("mpc")
    assert default.preview(model) == round(default.horizon * default.mpc_dt_s / model.dt_s)
    tau = horizon_intervals(0.005, 20, 16)
    assert tau.sum() == pytest.approx(1.6) and tau[0] == 0.005
    assert gen.sample_index[0] == 1 and gen.sample_index[-1] == gen.preview(model)
    with pytest.raises(ParameterError, match="not a whole number of control periods"):
        make("mpc", mpc_dt_s=0.0123).setup(model)


@pytest.mark.parametrize("period_s, dt_s", [(0.1, 0.003), (0.0123, 0.005), (0.002, 0.005)])
def test_a_period_that_is_no_whole_number_of_ticks_names_values_that_are(period_s, dt_s):
    """Every value the message proposes is one ticks_per accepts: a multiple of dt_s for
    the parameter, a divisor of the period for the control period."""
    with pytest.raises(ParameterError) as info:
        make("mpc", mpc_dt_s=period_s).preview(CartTable(dt_s=dt_s))
    message = str(info.value)
    assert message.startswith(f"mpc_dt_s={period_s:g} is not a whole number")
    proposed = message.split("give mpc_dt_s=")[1].split(",")[0].split(" or ")
    for value in map(float, proposed):
        make("mpc", mpc_dt_s=value).preview(CartTable(dt_s=dt_s))  # accepted
    periods = message.split("(e.g. ")[1].rstrip(")").split(" or ")
    assert periods
    for dt in map(float, periods):
        make("mpc", mpc_dt_s=period_s).preview(CartTable(dt_s=dt))  # accepted


def test_condensed_qp_matches_the_jerk_model(model):
    """The jerks the QP implies drive the jerk model through the planned ZMPs."""
    tau = horizon_intervals(model.dt_s, 20, 16)
    mats = mpc_matrices(model, tau, 1.0, 1e-6, 0.0, "jerk")
    rng = np.random.default_rng(1)
    z, x0 = rng.normal(size=len(tau)), rng.normal(size=3)
    jerk = mats.jerk_z @ z + mats.jerk_x @ x0
    x = x0.copy()
    for j, t in enumerate(tau):
        m = CartTable(model.com_height_m, model.gravity, float(t))
        x = m.A @ x + m.B[:, 0] * jerk[j]
        assert x[0] - x[2] / model.omega2 == pytest.approx(z[j], abs=1e-9)
    assert np.linalg.cond(mats.hessian) < 100  # the reason for condensing on the ZMP


@pytest.mark.parametrize(
    "ratio, horizon, q_vel, jerk_term, terminal",
    [(20, 16, 0.0, "jerk", False), (5, 12, 1e-3, "increment", False), (1, 8, 0.0, "jerk", True)],
)
def test_direct_matrices_equal_the_casadi_formulation(
    model, ratio, horizon, q_vel, jerk_term, terminal
):
    from zmpbench.generators.mpc_prediction import mpc_matrices_direct, riccati_cost

    tau = horizon_intervals(model.dt_s, ratio, horizon)
    S = riccati_cost(model, float(tau.max()), 1.0, 1e-7, q_vel) if terminal else None
    args = (model, tau, 1.0, 1e-7, q_vel, jerk_term, S)
    ours, casadi_mats = mpc_matrices_direct(*args), mpc_matrices(*args)
    for name in ("hessian", "gradient_map", "jerk_z", "jerk_x", "dcm_z", "dcm_x"):
        a, b = getattr(ours, name), getattr(casadi_mats, name)
        assert a.shape == b.shape
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max()), name


def test_unconstrained_single_rate_mpc_meets_kajita():
    """Finite horizon and preview control meet for a long horizon: |dc| < 0.3 mm.

    Run at a 20 ms control period to keep the dense 240-variable QP quick; 2.4 s of
    horizon (with jerk_term='increment', Kajita's cost, a 1.6 s horizon without terminal
    cost does not stabilise the receding-horizon loop, which preview control's infinite
    horizon does).
    """
    model = CartTable(dt_s=0.02)
    ref = get_scenario("straight:ramped", model.dt_s)
    kajita = run(make("kajita-preview", preview_samples=120), ref, model)
    mpc = run(
        make(
            "mpc",
            mpc_dt_s=0.02,
            horizon=120,
            constraints=False,
            jerk_term="increment",
            terminal="none",
            r_jerk=1e-6,
            eps=1e-7,
        ),
        ref,
        model,
    )
    assert mpc.ok and mpc.extras["failed_ticks"] == 0
    assert np.abs(mpc.com[:, 0] - kajita.com[:, 0]).max() < 3e-4
    exact, _ = exact_com(model, ref.zmp)
    assert np.abs(mpc.com[:, 0] - exact[:, 0]).max() < 3e-4


def pushed_out(spec="straight:ramped"):
    """The reference's lateral sway widened by 80 %: the ZMP leaves the feet by 3 cm."""
    ref = get_scenario(spec)
    return replace(ref, zmp=ref.zmp * [1.0, 1.8], x0=None)


def violations(model, ref, traj):
    model_v = support_violation(ref, model.zmp(traj.com), np.arange(ref.n)).max()
    real_v = support_violation(ref, realized_zmp(model, traj.com[:, 0]), np.arange(1, ref.n - 1))
    return model_v, real_v.max()


def test_constraints_keep_the_zmp_in_the_support_polygon(model):
    ref = pushed_out()
    assert support_violation(ref, ref.zmp, np.arange(ref.n)).max() > 0.02
    free = run(make("mpc", constraints=False), ref, model)
    held = run(make("mpc", constraints=True), ref, model)
    margin = run(make("mpc", constraints=True, margin_m=0.005), ref, model)
    assert free.ok and held.ok and margin.ok
    assert min(violations(model, ref, free)) > 0.02
    eps = 1e-4  # solver tolerance on the ZMP variables, with the model-realized gap
    assert max(violations(model, ref, held)) < eps
    assert max(violations(model, ref, margin)) == 0.0


def test_yawed_foot_rows_match_the_rotated_rectangle():
    foot = Foot(0.3, -0.2, 0.7)
    H, h = halfplanes(foot_polygon(foot, 0.2, 0.1))
    c, s = np.cos(0.7), np.sin(0.7)
    along, across = np.array([c, s]), np.array([-s, c])
    for direction, half in ((along, 0.1), (across, 0.05), (-along, 0.1), (-across, 0.05)):
        inside = foot.xy + (half - 1e-6) * direction
        outside = foot.xy + (half + 1e-6) * direction
        assert np.all(H @ inside <= h)
        assert np.any(H @ outside > h)


def test_mpc_constraint_rows_are_the_support_polygons(model):
    """The assembled A z <= u of one tick accepts exactly the points inside each polygon
    (z in the QP's frame, whose origin is the window's first reference sample)."""
    ref = get_scenario("turn:ramped")
    gen = make("mpc", margin_m=0.0)
    gen.setup(model)
    gen.reset(ref.x0, ref.zmp[0])
    source = ref.window_source(gen.preview(model), support=True)
    k = 1300
    window, support = source.zmp(k), source.support(k)
    _, _, upper, Ax = gen.qp_vectors(window, support)
    A = gen.backend.A.copy()
    A.data[:] = Ax
    M = len(gen.sample_index)
    polygons = [ref.polygons[ref.polygon_index[min(k + i, ref.n - 1)]] for i in gen.sample_index]
    rng = np.random.default_rng(2)
    for _ in range(20):
        z = np.stack([p.mean(axis=0) + rng.normal(scale=0.08, size=2) for p in polygons])
        inside = (
            support_violation(
                replace(ref, polygons=polygons, polygon_index=np.arange(M)), z, np.arange(M)
            )
            == 0
        )
        local = z - window[0]
        rows_ok = (A @ np.r_[local[:, 0], local[:, 1]] <= upper + 1e-12).reshape(M, -1).all(axis=1)
        assert np.array_equal(rows_ok, inside)


def fixed_qp(model):
    """One tick's QP from the pushed-out walk: active inequalities and the terminal equality."""
    ref = pushed_out()
    gen = make("mpc", mpc_dt_s=0.1, horizon=16, r_jerk=1e-6, terminal="capture")
    gen.setup(model)
    gen.reset(ref.x0, ref.zmp[0])
    source = ref.window_source(gen.preview(model), support=True)
    for k in range(900):  # walk to a tick where the ZMP presses on the polygon's edge
        gen.step(source.zmp(k), source.support(k))
    q, lower, upper, Ax = gen.qp_vectors(source.zmp(900), source.support(900))
    A = gen.backend.A.copy()
    A.data[:] = Ax
    return sp.csc_matrix(gen.mats.hessian), q, A, lower, upper


@pytest.mark.parametrize("solver", available_solvers())
def test_every_back_end_gives_the_same_solution(model, solver):
    P, q, A, lower, upper = fixed_qp(model)
    anchor = "quadprog" if "quadprog" in available_solvers() else "osqp"
    reference = make_backend(anchor, P, A, 1e-10, 100000).solve(q, lower, upper, A.data)
    result = make_backend(solver, P, A, 1e-10, 100000).solve(q, lower, upper, A.data)
    assert reference.ok and result.ok, result.status
    inequality = ~np.isfinite(lower)
    Ax = A @ reference.x
    assert (Ax[inequality] > upper[inequality] - 1e-6).sum() > 0  # active rows
    assert np.abs(Ax[~inequality] - upper[~inequality]).max() < 1e-8
    assert np.abs(result.x - reference.x).max() < 1e-6


def test_capture_terminal_condition_keeps_short_horizons_bounded(model):
    ref = get_scenario("straight:ramped")
    short = dict(mpc_dt_s=0.1, horizon=4, r_jerk=1e-6)
    free = run(make("mpc", terminal="none", **short), ref, model)
    held = run(make("mpc", terminal="capture", **short), ref, model)
    costed = run(make("mpc", terminal="riccati", **short), ref, model)
    exact, _ = exact_com(model, ref.zmp)
    assert np.abs(free.com[:, 0] - exact[:, 0]).max() > 1.0  # diverges
    assert np.abs(held.com[:, 0] - exact[:, 0]).max() < 0.2
    assert np.abs(costed.com[:, 0] - exact[:, 0]).max() < 0.2
    assert free.extras["spectral_radius"] > 1 > held.extras["spectral_radius"]
    # once the CoM is 10 m off no back end can answer: those ticks fail without a solve,
    # and the divergence goes on as it is (the fallback applies the last plan, then rest)
    diverged = free.extras["solver_status"].get("diverged (no solve)", 0)
    far = np.abs(free.com[:, 0] - ref.zmp).max(axis=1) > 10.0
    assert 0 < diverged <= free.extras["failed_ticks"]
    assert diverged <= far.sum() + 1  # a tick's check sees the state before its step
    assert costed.extras["spectral_radius"] < 1


def test_infeasible_ticks_fall_back_and_are_counted(model):
    # a margin wider than half the foot makes single support infeasible
    traj = run(make("mpc", margin_m=0.06), get_scenario("straight:ramped"), model)
    assert traj.ok, traj.error
    assert traj.extras["failed_ticks"] > 0
    assert any(s != "solved" for s in traj.extras["solver_status"])
    assert np.all(np.isfinite(traj.com))


@pytest.mark.skipif("quadprog" not in available_solvers(), reason="needs quadprog (solvers)")
def test_a_solver_that_did_not_converge_still_gives_the_exact_answer(model, monkeypatch):
    """Heavy jerk weight, reference outside the feet: many rows bind. OSQP stopped after
    10 iterations never converges, yet the rows its iterate holds seed the checked
    active-set search, whose accepted points satisfy the optimality conditions: the walk
    equals the one quadprog (an active-set solver that converges) drives. (The search is
    given 40 changes, fewer than some ticks here need before any solve, so that OSQP is
    called.)"""
    from zmpbench.api import build_reference
    from zmpbench.generators import mpc as mpc_module
    from zmpbench.scenarios import straight_steps

    monkeypatch.setattr(mpc_module, "ACTIVE_SET_CHANGES", 40)

    ref = build_reference(straight_steps(4), name="four-steps")
    ref = replace(ref, zmp=ref.zmp * [1.0, 1.8], x0=None)  # the sway 3 cm out of the feet
    params = dict(r_jerk=1e-3, mpc_dt_s=0.1, horizon=16)
    stopped = run(make("mpc", max_iter=10, **params), ref, model)
    anchor = run(make("mpc", solver="quadprog", **params), ref, model)
    assert stopped.extras["failed_ticks"] == anchor.extras["failed_ticks"] == 0
    assert stopped.extras["rescued_ticks"] > 0
    assert stopped.extras["solver_status"] == {
        "maximum iterations reached": stopped.extras["rescued_ticks"]
    }
    scale = np.abs(anchor.com).max()
    assert np.abs(stopped.com - anchor.com).max() < 1e-9 * max(scale, 1.0)


def test_the_back_end_is_built_at_its_first_solve_and_the_walk_is_the_same(model, monkeypatch):
    """A back end built at the first tick that calls it drives the walk an eagerly built
    one does (OSQP stopped at 10 iterations: many solves, A's values changing; the search
    given 40 changes so that it is called); on a nominal walk, which the shortcut and the
    active-set search settle, it is never built."""
    from zmpbench.api import build_reference
    from zmpbench.generators import mpc as mpc_module
    from zmpbench.generators.mpc import LinearMpc
    from zmpbench.scenarios import straight_steps

    monkeypatch.setattr(mpc_module, "ACTIVE_SET_CHANGES", 40)

    ref = build_reference(straight_steps(4), name="four-steps")
    ref = replace(ref, zmp=ref.zmp * [1.0, 1.8], x0=None)
    params = dict(r_jerk=1e-3, mpc_dt_s=0.1, horizon=16, max_iter=10)
    lazy_gen = make("mpc", **params)
    lazy = run(lazy_gen, ref, model)
    setup = LinearMpc.setup
    monkeypatch.setattr(LinearMpc, "setup", lambda self, m: (setup(self, m), self.backend))
    eager_gen = make("mpc", **params)
    eager = run(eager_gen, ref, model)
    assert eager_gen._backend is not None and sum(lazy.extras["solver_status"].values()) > 0
    assert lazy.extras["solver_status"] == eager.extras["solver_status"]
    assert np.abs(lazy.com - eager.com).max() <= 1e-12 * np.abs(eager.com).max()
    monkeypatch.setattr(LinearMpc, "setup", setup)
    nominal = make("mpc")
    traj = run(nominal, get_scenario("straight:ramped"), model)
    assert traj.ok and not traj.extras["solver_status"] and nominal._backend is None


def test_riccati_terminal_needs_the_jerk_cost():
    with pytest.raises(ParameterError, match="terminal='riccati' needs jerk_term='jerk'"):
        make("mpc", jerk_term="increment")


def test_unknown_solver_is_a_clear_error(model):
    with pytest.raises(ParameterError, match="solver must be 'osqp'.*got 'nosuchsolver'"):
        make("mpc", solver="nosuchsolver")  # refused by the constructor, before any set-up


def test_a_known_solver_that_is_not_installed_skips_the_run(model, monkeypatch):
    import qpsolvers

    monkeypatch.setattr(qpsolvers, "available_solvers", ["osqp"])
    traj = run(make("mpc", solver="daqp"), get_scenario("straight"), model)
    assert traj.status == "skipped" and '".[solvers]"' in traj.error
    assert "pip install daqp" in traj.error and "usable here: osqp" in traj.error
    traj = run(make("mpc", solver="gurobi"), get_scenario("straight"), model)
    assert traj.status == "skipped" and "pip install gurobipy" in traj.error
    assert "the solvers extra does not bring it" in traj.error


def random_qp(seed, n=8, m=12):
    rng = np.random.default_rng(seed)
    L = rng.normal(size=(n, n))
    P = L @ L.T + n * np.eye(n)
    return P, rng.normal(size=n) * 5, rng.normal(size=(m, n)), rng.uniform(0.1, 1.0, m)


@pytest.mark.parametrize("seed", range(4))
def test_kkt_point_is_the_minimiser_and_rejects_a_wrong_guess(seed):
    """From the solver's active set the checked point is the minimiser quadprog finds;
    a point off it does not pass as one (its active set gives a different point)."""
    from zmpbench.qp import active_rows, kkt_point

    P, q, A, upper = random_qp(seed)
    reference = make_backend("quadprog", sp.csc_matrix(P), sp.csc_matrix(A), 1e-10, 1000)
    x = reference.solve(q, None, upper, sp.csc_matrix(A).data).x
    rows, ups = active_rows(A, None, upper, x, 1e-7)
    point = kkt_point(np.linalg.inv(P), q, A, None, upper, rows, ups, 1e-9, 1e-9, 0)
    assert point is not None and np.abs(point.x - x).max() < 1e-8
    # stationarity with non-negative multipliers on the held rows, by an independent solve
    y = np.linalg.lstsq(A[point.active].T, -(P @ point.x + q), rcond=None)[0]
    assert np.abs(A[point.active].T @ y + P @ point.x + q).max() < 1e-8 and (y > -1e-9).all()
    # from no guess, the check refuses unless the set needs no change (max_changes=0)
    empty = (np.zeros(0, int), np.zeros(0, bool))
    blind = kkt_point(np.linalg.inv(P), q, A, None, upper, *empty, 1e-9, 1e-9, 0)
    assert (blind is None) == (len(point.active) > 0)


@pytest.mark.parametrize(
    ("mpc_dt_s", "horizon"),
    # the 60-step QP every tick takes a minute: a long run, with the benchmark ones
    [(0.1, 20), (0.1, 30), pytest.param(0.05, 60, marks=pytest.mark.benchmark)],
)
def test_osqp_agrees_with_quadprog_at_long_horizons(model, mpc_dt_s, horizon):
    """2.0 and 3.0 s horizons, every tick solved (no shortcut), support rows active:
    OSQP's checked answers drive the CoM within 0.1 mm of quadprog's, or are failed ticks
    (on a walk of four steps, the sway pushed out of the feet, to keep the test short)."""
    from zmpbench.api import build_reference
    from zmpbench.scenarios import straight_steps

    ref = build_reference(straight_steps(4), name="four-steps")
    ref = replace(ref, zmp=ref.zmp * [1.0, 1.8], x0=None)
    params = dict(
        mpc_dt_s=mpc_dt_s,
        horizon=horizon,
        r_jerk=1e-6,
        terminal="none",
        shortcut=False,
        max_iter=4000,
    )
    anchor = run(make("mpc", solver="quadprog", **params), ref, model)
    osqp_run = run(make("mpc", **params), ref, model)
    assert anchor.extras["failed_ticks"] == 0
    failed = osqp_run.extras["failed_ticks"]
    assert failed < ref.n / 10  # eps_rel = 0: "solved" answers are near the minimiser
    if failed == 0:
        assert np.abs(osqp_run.com - anchor.com).max() < 1e-4
    else:  # every failed tick is a solver's failure or an answer refused by the check
        status = osqp_run.extras["solver_status"]
        assert failed == sum(n for name, n in status.items() if name != "solved")


def test_a_loose_solver_answer_is_a_failed_tick_not_a_wrong_one(model, monkeypatch):
    """OSQP with a relative tolerance of 1e-5 returns "solved" answers far from the
    minimiser at a 3 s horizon: the optimality check counts them as failed ticks."""
    import zmpbench.generators.mpc as mpc_module

    monkeypatch.setattr(mpc_module, "OSQP_SETTINGS", {**mpc_module.OSQP_SETTINGS, "eps_rel": 1e-5})
    ref = get_scenario("straight:ramped")
    params = dict(
        mpc_dt_s=0.1, horizon=30, r_jerk=1e-6, terminal="none", shortcut=False, max_iter=4000
    )
    traj = run(make("mpc", **params), ref, model)
    assert traj.extras["failed_ticks"] > 0
    assert traj.extras["solver_status"]["failed optimality check"] == traj.extras["failed_ticks"]


def test_riccati_terminal_cost_makes_the_mpc_the_infinite_horizon_lq_law():
    """Constraints inactive, one grid (Tm = dt): the MPC with the Riccati terminal cost
    is the infinite-horizon LQ controller of the same stage cost, here from scipy's DARE
    on the cost written out below, whatever the horizon."""
    from scipy.linalg import solve_discrete_are

    model = CartTable(dt_s=0.02)
    q_zmp, r_jerk = 1.0, 1e-6
    A, B = model.A, model.B
    C = np.array([[1.0, 0.0, -1.0 / model.omega2]])
    # stage cost q/2 (C x+)^2 + r/2 u^2, x+ = A x + B u
    Q, N, R = (
        q_zmp * (C @ A).T @ (C @ A),
        q_zmp * (C @ A).T @ (C @ B),
        r_jerk + q_zmp * (C @ B) ** 2,
    )
    S = solve_discrete_are(A, B, Q, R, s=N)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A + N.T)
    ref = get_scenario("straight:ramped", model.dt_s)
    x0 = np.array([[0.03, -0.02], [0.1, 0.05], [0.0, 0.2]])
    ref = replace(ref, zmp=np.zeros_like(ref.zmp[:300]), x0=x0, polygon_index=None)
    x, lq = x0.copy(), [x0[0].copy()]
    for _ in range(ref.n - 1):
        x = A @ x - B @ (K @ x)
        lq.append(x[0].copy())
    lq = np.array(lq)
    for horizon in (3, 10):
        gen = make(
            "mpc",
            mpc_dt_s=0.02,
            horizon=horizon,
            q_zmp=q_zmp,
            r_jerk=r_jerk,
            terminal="riccati",
            constraints=False,
        )
        traj = run(gen, ref, model)
        assert np.abs(traj.com[:, 0] - lq).max() < 1e-6
        assert np.abs(lq).max() > 0.02  # the state moved


def loop_matrix(gen, model):
    """The unconstrained MPC loop over one tick, column by column from ``step``."""
    gen.setup(model)
    gen.reset(np.zeros((3, 2)), np.zeros(2))
    window = np.zeros((gen.preview(model) + 1, 2))
    loop = np.zeros((4, 4))
    for i in range(4):
        gen.x = np.zeros((3, 2))
        gen.u_prev = np.zeros(2)
        if i < 3:
            gen.x[i] = 1.0
        else:
            gen.u_prev[:] = 1.0
        gen.step(window)
        loop[:3, i] = gen.x[:, 0]
        loop[3, i] = gen.u_prev[0]
    return loop


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"horizon": 8, "terminal": "capture"},
        {"jerk_term": "increment", "terminal": "none", "mpc_dt_s": 0.1, "horizon": 24},
    ],
)
def test_reported_spectral_radius_is_the_loops_eigenvalues(model, params):
    gen = make("mpc", constraints=False, **params)
    loop = loop_matrix(gen, model)
    radius = np.abs(np.linalg.eigvals(loop)).max()
    assert gen.extras["spectral_radius"] == pytest.approx(radius, abs=1e-9)


def test_stability_table_flags_a_loop_near_the_edge():
    """One row per configuration, the subject's first, a radius above 0.999 flagged."""
    import json

    import pandas as pd

    from zmpbench.report.sections.mpc import stability_table

    def row(generator, params, scenario, radius, zmp):
        return {
            "generator": generator,
            "params": json.dumps(params),
            "scenario": scenario,
            "extras": json.dumps({"spectral_radius": radius}) if radius else "{}",
            "zmp_realized_max_m": zmp,
            "com_max_m": 1e-3,
            "support_violation_max_m": 0.0,
            "step_us_median": 50.0,
        }

    rows = pd.DataFrame(
        [
            row("kajita-preview", {}, "straight:ramped", None, 0.012),
            row("mpc", {"r_jerk": 1e-8}, "straight:ramped", 0.9989, 0.012),
            row("mpc", {"r_jerk": 1e-8}, "turn:ramped", 0.9995, 0.013),
            row("mpc", {"r_jerk": 1e-6}, "straight:ramped", 0.98, 0.049),
        ]
    )
    table = stability_table(rows, "mpc")
    assert list(table.index) == ["r_jerk=1e-06", "r_jerk=1e-08", "kajita-preview"]
    assert table.loc["r_jerk=1e-08", "spectral radius"] == pytest.approx(0.9995)
    assert table.loc["r_jerk=1e-08", "flag"] and not table.loc["r_jerk=1e-06", "flag"]
    assert table.loc["r_jerk=1e-08", "ZMP turn:ramped [mm]"] == pytest.approx(13.0)
