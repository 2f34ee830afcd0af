"""Properties that must hold on any footstep plan, checked on random ones (hypothesis).

Each plan has 1 to 3 steps of random stride, width, lateral offset, yaw and timing, in a
random convention. The floor is computed from the reference alone: with
D2p(k) = p(k+1) - 2 p(k) + p(k-1),

    floor = max_k |D2p(k)| / 6                       (docs/methods.md#metrics, (10.7))

For a jerk-model trajectory (piecewise-constant jerk) D2c/T^2 = (a(k-1) + 4 a(k) +
a(k+1))/6 exactly, so with the model ZMP error d = p - (c - a/w^2) the realized error is

    p - (c - D2c/(w^2 T^2)) = d + D2d/6 + (D2c - D2p)/6

exactly. The exact solution (d = 0) realizes (D2c - D2p)/6: the floor, up to |D2c|/6 (the
positions' own curvature, about 1e-5 m). Any jerk-model generator's worst realized error
is then at least floor - (5/3) max|d| - max|D2c|/6: it can only go below the floor by
having model ZMP error, and then by at most what that error buys (the PZCSA ablation
`pzcsa-dc` does, by a few per cent on short walks: its model ZMP overshoots each jump by
z_u^-m / (1 - z_u^-m)). The generators that are not jerk-model trajectories (the LPF
compensation, the second-order DCM, Drake's re-planned LIPM) are held to the same bound.
"""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zmpbench import make, registry, run
from zmpbench.generators import BUILT_IN
from zmpbench.generators.base import OnlineGenerator
from zmpbench.generators.exact import exact_com
from zmpbench.metrics import realized_zmp, trajectory_metrics
from zmpbench.model import CartTable
from zmpbench.plans import Foot, FootstepPlan, Step, build_reference

MODEL = CartTable()
SETTINGS = settings(
    max_examples=20,
    deadline=None,
    derandomize=True,  # the same plans on every run: a failure is reproducible
    database=None,  # no example database written
    suppress_health_check=[HealthCheck.too_slow],
)
#: each example runs every online generator: fewer of them
SLOW = settings(SETTINGS, max_examples=10)


def online_built_ins() -> list[str]:
    """Every built-in online generator that can run here."""
    out = []
    for gid in BUILT_IN:
        spec = registry.spec(gid)
        if spec.unavailable_reason() is None and issubclass(spec.load(), OnlineGenerator):
            out.append(gid)
    return out


@st.composite
def references(draw):
    """A random footstep plan's reference, in a random convention."""
    width = draw(st.floats(0.12, 0.3))
    x, steps = 0.0, []
    for j in range(1, draw(st.integers(1, 3)) + 1):
        x += draw(st.floats(-0.1, 0.4))
        side = width / 2 if j % 2 else -width / 2
        foot = Foot(x, side + draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.4, 0.4)))
        steps.append(Step(foot, draw(st.floats(0.3, 0.9)), draw(st.floats(0.0, 0.3))))
    plan = FootstepPlan(Foot(0.0, width / 2), Foot(0.0, -width / 2), tuple(steps))
    return build_reference(plan, MODEL.dt_s, draw(st.sampled_from(["ramped", "stepped"])))


def second_difference(values: np.ndarray) -> np.ndarray:
    """D2 (n - 2, 2) of samples (n, 2), centred on samples 1 .. n - 2."""
    return values[2:] - 2.0 * values[1:-1] + values[:-2]


def floor_of(zmp: np.ndarray) -> float:
    """The jerk-model floor of the realized ZMP error [m], from the reference alone."""
    return float(np.linalg.norm(second_difference(zmp), axis=1).max() / 6.0)


@SETTINGS
@given(references())
def test_exact_has_zero_model_error_and_realizes_the_floor(ref):
    states, _ = exact_com(MODEL, ref.zmp)
    assert np.all(np.isfinite(states))
    assert np.abs(MODEL.zmp(states) - ref.zmp).max() <= 1e-9
    c = states[:, 0]
    realized_error = ref.zmp[1:-1] - realized_zmp(MODEL, c)
    predicted = (second_difference(c) - second_difference(ref.zmp)) / 6.0
    assert np.abs(realized_error - predicted).max() <= 1e-9
    worst = np.linalg.norm(realized_error, axis=1).max()
    curvature = np.linalg.norm(second_difference(c), axis=1).max() / 6.0
    assert abs(worst - floor_of(ref.zmp)) <= curvature + 1e-12


#: a reachability box holding every step of the random plans that lands outward
WIDE_BOX = {"forward_m": 2.0, "lateral_min_m": 0.0, "lateral_max_m": 2.0}


@SLOW
@given(references())
def test_online_generators_stay_above_the_floor_and_finite(ref):
    floor = floor_of(ref.zmp)
    for gid in online_built_ins():
        # mpc-stepping refuses a plan outside its reachability box (a parameter): the
        # random plans' feet may stand closer than its default 0.15 m, so it gets a wide
        # one; a step inward of the foot it lands beside stays outside any box
        params = WIDE_BOX if gid == "mpc-stepping" else {}
        traj = run(make(gid, **params), ref, MODEL)
        if gid == "mpc-stepping" and not traj.ok:  # a step inward of its foot: refused
            assert "reachability box" in traj.error and "lateral" in traj.error, traj.error
            continue
        assert traj.ok, (gid, traj.error)
        metrics = trajectory_metrics(traj, ref, MODEL, None)
        # (the IQRs of a single run are NaN by definition: no spread)
        bad = [k for k, v in metrics.items() if not math.isfinite(v) and "_iqr" not in k]
        assert not bad, (gid, bad)
        c = traj.com[:, 0]
        # realized error = model error + the signed consistency gap, sample by sample
        gap = (second_difference(c) / MODEL.dt_s**2 - traj.com[1:-1, 2]) / MODEL.omega2
        model_error = ref.zmp - MODEL.zmp(traj.com)
        realized_error = ref.zmp[1:-1] - realized_zmp(MODEL, c)
        scale = 1e-9 * max(1.0, np.abs(gap).max())
        assert np.abs(realized_error - (model_error[1:-1] + gap)).max() <= scale, gid
        curvature = np.linalg.norm(second_difference(c), axis=1).max() / 6.0
        bound = floor - 5.0 / 3.0 * metrics["zmp_max_m"] - curvature
        assert metrics["zmp_realized_max_m"] >= bound, (gid, metrics["zmp_realized_max_m"], floor)
