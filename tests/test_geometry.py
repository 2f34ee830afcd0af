import numpy as np
import pytest

from zmpbench.errors import ScenarioError
from zmpbench.geometry import MAX_EDGES, convex_hull, distance_outside, foot_polygon, halfplanes
from zmpbench.plans import Foot


def signed_area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def turns(polygon: np.ndarray) -> np.ndarray:
    """Cross product of consecutive edges at every vertex (> 0: a left turn)."""
    edge = np.roll(polygon, -1, axis=0) - polygon
    nxt = np.roll(edge, -1, axis=0)
    return edge[:, 0] * nxt[:, 1] - edge[:, 1] * nxt[:, 0]


def test_foot_polygon_is_a_ccw_rectangle_along_its_yaw():
    poly = foot_polygon(Foot(0, 0, np.pi / 2), 0.2, 0.1)
    assert np.allclose(np.ptp(poly, axis=0), [0.1, 0.2])
    assert signed_area(poly) == pytest.approx(0.02)
    assert np.allclose(foot_polygon(Foot(0.3, -0.1), 0.2, 0.1).mean(axis=0), [0.3, -0.1])


def test_hull_of_a_square_with_inner_and_edge_points():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    extra = np.array([[0.5, 0.5], [0.5, 0.0], [0.0, 0.5], [1.0, 0.25], [0.0, 0.0]])
    pts = np.vstack([extra[:2], square[::-1], extra[2:]])
    hull = convex_hull(pts)
    # counter-clockwise from the vertex of smallest x (then y); inner, duplicate and
    # collinear points are not vertices
    assert np.array_equal(hull, square)


def test_hull_of_two_feet_is_ccw_and_contains_both():
    feet = [Foot(0.3, 0.1, 0.2), Foot(0.55, -0.12, 0.35)]
    pts = np.vstack([foot_polygon(f, 0.2, 0.1) for f in feet])
    hull = convex_hull(pts)
    assert 4 <= hull.shape[0] <= MAX_EDGES
    assert signed_area(hull) > 0 and np.all(turns(hull) > 0)
    assert all(any(np.array_equal(v, p) for p in pts) for v in hull)  # vertices are inputs
    assert distance_outside(pts, hull).max() == 0.0
    H, h = halfplanes(hull)
    assert np.all(pts @ H.T <= h + 1e-12)
    # points known outside: beyond each foot's far corner, and far away
    outside = np.array([[1.0, 0.0], [0.0, 0.5], [0.43, 0.5], [-1.0, -1.0]])
    assert np.all(distance_outside(outside, hull) > 0)
    assert np.all(np.any(outside @ H.T > h, axis=1))


def test_hull_does_not_depend_on_the_order_of_the_points(rng):
    pts = rng.normal(size=(40, 2))
    hull = convex_hull(pts)
    assert np.array_equal(convex_hull(pts[rng.permutation(40)]), hull)
    assert signed_area(hull) > 0 and np.all(turns(hull) > 0)
    assert hull[0, 0] == pts[:, 0].min()
    assert distance_outside(pts, hull).max() == 0.0


def test_hull_of_degenerate_points_is_refused():
    with pytest.raises(ScenarioError, match="at least 3 points"):
        convex_hull(np.array([[0.0, 0.0], [1.0, 1.0]]))
    with pytest.raises(ScenarioError, match="not all on one line"):
        convex_hull(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))


def test_halfplanes_are_unit_outward_and_padded():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    H, h = halfplanes(square)
    assert H.shape == (MAX_EDGES, 2) and h.shape == (MAX_EDGES,)
    assert np.allclose(H[:4], [[0, -1], [1, 0], [0, 1], [-1, 0]])
    assert np.allclose(h[:4], [0, 1, 1, 0])
    assert np.all(H[4:] == 0) and np.all(h[4:] == 1)  # padding: 0 z <= 1
    with pytest.raises(ScenarioError, match=f"at most {MAX_EDGES}"):
        angles = np.linspace(0, 2 * np.pi, MAX_EDGES + 2)[:-1]
        halfplanes(np.stack([np.cos(angles), np.sin(angles)], axis=1))


def test_distance_outside_a_square():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    pts = np.array([[0.5, 0.5], [1.5, 0.5], [2.0, 2.0], [0.5, -0.25], [1.0, 1.0]])
    d = distance_outside(pts, square)
    assert d == pytest.approx([0.0, 0.5, np.sqrt(2), 0.25, 0.0])


def _signed_margin(point: np.ndarray, polygon: np.ndarray) -> float:
    """Signed distance of a point to a convex CCW polygon's boundary, one hull at a time:
    the smallest distance to an edge line inside, minus the distance outside."""
    edge = np.roll(polygon, -1, axis=0) - polygon
    rel = point - polygon
    depth = ((edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]) / np.linalg.norm(edge, axis=1)).min()
    return depth if depth >= 0.0 else -float(distance_outside(point[None], polygon)[0])


def test_signed_margin_to_hulls_is_the_hull_by_hull_margin(rng):
    """Against convex_hull of each point's vertices: two feet at random poses (some side
    by side at the same heading, whose front and back edges are collinear), and one foot
    given twice (its own rectangle)."""
    from zmpbench.geometry import signed_margin_to_hulls

    vertices, points, expected = [], [], []
    for i in range(200):
        yaw = rng.uniform(-0.5, 0.5)
        a = Foot(rng.uniform(-0.1, 0.1), 0.1, yaw)
        if i % 3 == 0:  # side by side, aligned
            b = Foot(a.x + 0.2 * np.sin(yaw), a.y - 0.2 * np.cos(yaw), yaw)
        else:
            b = Foot(rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.0), rng.uniform(-0.5, 0.5))
        corners = [foot_polygon(a, 0.2, 0.1), foot_polygon(b, 0.2, 0.1)]
        if i % 5 == 0:
            corners[1] = corners[0]  # one foot only
        stacked = np.vstack(corners)
        point = rng.uniform(-0.4, 0.4, size=2)
        vertices.append(stacked)
        points.append(point)
        hull = corners[0] if i % 5 == 0 else convex_hull(stacked)
        expected.append(_signed_margin(point, hull))
    got = signed_margin_to_hulls(np.array(points), np.array(vertices))
    np.testing.assert_allclose(got, expected, atol=1e-12)
    assert (got > 0).any() and (got < 0).any()
