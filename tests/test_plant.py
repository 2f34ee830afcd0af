"""The plant: exact integration of the LIPM with the ZMP held, and the projection onto
the feet."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from zmpbench.geometry import convex_hull, distance_outside, foot_polygon, halfplanes
from zmpbench.model import CartTable
from zmpbench.plans import Foot
from zmpbench.plant import Lipm
from zmpbench.projection import (
    INSIDE_TOL_M,
    ChosenSupportProjector,
    SupportProjector,
    halfplane_projection,
    inner_box,
    project_onto_polygon,
    projector_for,
)

PLANT = Lipm.of(CartTable())


def test_one_tick_matches_a_numerical_integration(rng):
    w2 = PLANT.omega2
    for _ in range(5):
        c, v, p = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        c1, v1 = PLANT.step(c, v, p)
        for i in range(2):
            sol = solve_ivp(
                lambda t, y, i=i, p=p: [y[1], w2 * (y[0] - p[i])],
                (0.0, PLANT.dt_s),
                [c[i], v[i]],
                rtol=1e-12,
                atol=1e-14,
            )
            scale = 1.0 + abs(c[i]) + abs(v[i]) + abs(p[i])
            assert abs(sol.y[0, -1] - c1[i]) <= 1e-9 * scale
            assert abs(sol.y[1, -1] - v1[i]) <= 1e-9 * scale


def test_orbital_energy_is_conserved_with_the_zmp_held(rng):
    """With p constant, E = c'^2 - w^2 (c - p)^2 is constant along the motion, per axis."""
    c, v, p = rng.normal(size=2) * 0.1, rng.normal(size=2) * 0.1, rng.normal(size=2) * 0.1
    states = PLANT.simulate(c, v, np.tile(p, (200, 1)))
    energy = states[:, 1] ** 2 - PLANT.omega2 * (states[:, 0] - p) ** 2
    scale = np.abs(states[:, 1] ** 2).max() + PLANT.omega2 * ((states[:, 0] - p) ** 2).max()
    assert np.abs(energy - energy[0]).max() <= 1e-9 * scale


def test_a_held_zmp_under_the_com_at_rest_is_an_equilibrium():
    p = np.array([0.3, -0.1])
    states = PLANT.simulate(p, np.zeros(2), np.tile(p, (100, 1)))
    assert np.abs(states[:, 0] - p).max() <= 1e-15 and np.abs(states[:, 1]).max() <= 1e-15


def test_a_taller_plant_falls_slower():
    short, tall = Lipm(0.6, 9.8, 0.005), Lipm(1.0, 9.8, 0.005)
    c = np.array([0.01, 0.0])
    p = np.zeros((100, 2))
    assert tall.simulate(c, np.zeros(2), p)[-1, 0, 0] < short.simulate(c, np.zeros(2), p)[-1, 0, 0]


def _polygon(x, y, yaw, two, dx, dy):
    one = foot_polygon(Foot(x, y, yaw), 0.2, 0.1)
    if not two:
        return one
    return convex_hull(np.vstack([one, foot_polygon(Foot(x + dx, y + dy, yaw), 0.2, 0.1)]))


polygons = st.builds(
    _polygon,
    st.floats(-1, 1),
    st.floats(-1, 1),
    st.floats(-math.pi, math.pi),
    st.booleans(),
    st.floats(-0.4, 0.4),
    st.floats(-0.3, 0.3),
)


@settings(max_examples=60, deadline=None)
@given(polygons, st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2)), min_size=1, max_size=8))
def test_the_projection_is_the_nearest_point_of_the_polygon(polygon, points):
    points = np.array(points)
    projected = project_onto_polygon(points, polygon)
    assert distance_outside(projected, polygon).max() <= 1e-9
    outside = distance_outside(points, polygon)
    moved = np.linalg.norm(projected - points, axis=1)
    # inside: unchanged; outside: moved by exactly the distance to the polygon
    assert np.all(moved[outside == 0] <= 1e-9)
    assert np.allclose(moved, outside, atol=1e-9)
    # no vertex nor edge point is nearer
    edges = np.linspace(0, 1, 41)[:, None, None]
    boundary = (polygon + edges * (np.roll(polygon, -1, axis=0) - polygon)).reshape(-1, 2)
    nearest = np.linalg.norm(points[:, None] - boundary[None], axis=2).min(axis=1)
    assert np.all(moved <= nearest + 1e-9)


@settings(max_examples=60, deadline=None)
@given(polygons, st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=8))
def test_the_inner_box_is_inside_the_polygon(polygon, fractions):
    """Every point of the inner box (its corners among them) passes every half-plane as
    computed in floats, so testing the box first changes no projection; a rectangle's box
    is nearly the rectangle itself."""
    v = polygon.shape[0]
    H, h = halfplanes(polygon)
    x_lo, x_hi, y_lo, y_hi = inner_box(polygon, H[:v], h[:v])
    assert x_lo < x_hi and y_lo < y_hi  # a foot always holds a box
    points = [(x_lo, y_lo), (x_hi, y_lo), (x_hi, y_hi), (x_lo, y_hi)]
    points += [(x_lo + a * (x_hi - x_lo), y_lo + b * (y_hi - y_lo)) for a, b in fractions]
    for x, y in points:
        for (nx, ny), offset in zip(H[:v].tolist(), h[:v].tolist(), strict=True):
            assert nx * x + ny * y <= offset + INSIDE_TOL_M
    upright = foot_polygon(Foot(0.3, -0.1), 0.2, 0.1)
    H, h = halfplanes(upright)
    box = np.array(inner_box(upright, H[:4], h[:4]))
    assert np.abs(box - [0.2, 0.4, -0.15, -0.05]).max() <= 1e-9


@settings(max_examples=60, deadline=None)
@given(polygons, st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2)), min_size=1, max_size=8))
def test_the_scalar_projection_searches_the_violated_edges_only(polygon, points):
    """The nearest boundary point among the edges a point is beyond is the projection."""
    v = polygon.shape[0]
    H, h = halfplanes(polygon)
    e = np.roll(polygon, -1, axis=0) - polygon
    edges = np.column_stack([H[:v], h[:v] + INSIDE_TOL_M, polygon, e, 1 / (e * e).sum(1)])
    edges = tuple(map(tuple, edges.tolist()))
    for x, y in points:
        px, py, moved = halfplane_projection(edges, x, y)
        expected = project_onto_polygon(np.array([[x, y]]), polygon)[0]
        assert np.hypot(px - expected[0], py - expected[1]) <= 1e-12 * (1 + np.hypot(x, y))
        assert moved == bool(distance_outside(np.array([[x, y]]), polygon)[0] > 1e-12)


def test_the_per_tick_projector_agrees_with_the_vectorised_one(ramped, rng):
    projector = SupportProjector(ramped)
    for k in rng.integers(0, ramped.n, size=50):
        z = ramped.zmp[k] + rng.normal(size=2) * 0.2
        *p, moved = projector.project(int(k), float(z[0]), float(z[1]))
        polygon = ramped.polygons[ramped.polygon_index[k]]
        assert np.allclose(p, project_onto_polygon(z[None], polygon)[0], atol=1e-12)
        assert moved == (distance_outside(z[None], polygon)[0] > 1e-12)


def test_a_reference_without_polygons_has_no_projector(ramped):
    from zmpbench.reference import reference_from_array

    csv = reference_from_array(ramped.t, ramped.zmp)
    with pytest.raises(ValueError, match="no support polygons"):
        SupportProjector(csv)


def test_a_generator_that_places_its_feet_is_projected_onto_them(ramped):
    """With ``places_footsteps`` the loop projects onto the generator's own polygon of the
    tick (here moved 0.4 m from the reference's), exactly as onto any polygon."""

    class Placer:
        places_footsteps = True

        def __init__(self) -> None:
            self.moved = foot_polygon(Foot(0.4, 0.0), 0.2, 0.1)

        def support_polygon(self, k: int) -> np.ndarray:
            return self.moved

    placer = Placer()
    projector = projector_for(ramped, placer)
    assert isinstance(projector, ChosenSupportProjector)
    assert isinstance(projector_for(ramped, object()), SupportProjector)
    rng = np.random.default_rng(3)
    for x, y in rng.uniform(-0.6, 0.6, size=(50, 2)):
        px, py, moved = projector.project(7, float(x), float(y))
        expected = project_onto_polygon(np.array([[x, y]]), placer.moved)[0]
        assert np.hypot(px - expected[0], py - expected[1]) < 1e-12
        assert moved == bool(distance_outside(np.array([[x, y]]), placer.moved)[0] > 0)


def test_a_copied_reference_shares_its_projector(ramped):
    """Push trials deep-copy the generator with its reference: the projector, made once
    per reference and never changed, is shared rather than copied."""
    import copy

    from zmpbench.projection import projector_of

    projector = projector_of(ramped)
    twin = copy.deepcopy(ramped)
    assert projector_of(twin) is projector
    assert twin.zmp is not ramped.zmp
