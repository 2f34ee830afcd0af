"""Support-polygon geometry: foot rectangles, convex hulls, half-planes, distances.

Polygons are (v, 2) arrays of vertices [m] in counter-clockwise order, as the support
polygons of a reference (see ``docs/methods.md#references-and-scenarios``): one foot
rectangle in single support, the convex hull of both feet in double support. The same
functions serve the scenarios (building the polygons and the half-planes a constrained
generator sees) and the metrics (how far a ZMP lies outside its polygon).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from zmpbench.errors import ScenarioError

#: most edges a support polygon has (the hull of two rectangles); half-planes are padded to it
MAX_EDGES = 8


class Placement(Protocol):
    """Anything placed in the plane: centre (x, y) [m] and yaw [rad] (e.g. a plan's Foot)."""

    @property
    def x(self) -> float: ...

    @property
    def y(self) -> float: ...

    @property
    def yaw(self) -> float: ...


def foot_polygon(foot: Placement, length_m: float, width_m: float) -> np.ndarray:
    """Counter-clockwise vertices (4, 2) [m] of a foot rectangle placed at ``foot``.

    length_m : extent [m] along the foot's heading (yaw); width_m : extent [m] across it.
    """
    hl, hw = length_m / 2.0, width_m / 2.0
    local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
    c, s = math.cos(foot.yaw), math.sin(foot.yaw)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([foot.x, foot.y])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (v, 2) [m] of points (n, 2): counter-clockwise, no collinear vertices.

    Computed by ``scipy.spatial.ConvexHull`` (Qhull), whose 2-D vertices are already
    counter-clockwise; the cycle is rotated to start at the vertex of smallest x (then
    smallest y) so that the same points always give the same array, row for row.
    """
    pts = np.asarray(points, dtype=float)
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError) as exc:
        raise ScenarioError(
            f"a convex hull needs at least 3 points in (n, 2) not all on one line, "
            f"got an array of shape {pts.shape}"
        ) from exc
    vertices = pts[hull.vertices]
    start = np.lexsort((vertices[:, 1], vertices[:, 0]))[0]
    return np.roll(vertices, -start, axis=0)


def halfplanes(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals H (MAX_EDGES, 2) and offsets h (MAX_EDGES,) [m] of a CCW polygon.

    A point z is inside when H z <= h; edge i runs from vertex i to vertex i + 1, and the
    rows after the last edge are padding, 0 z <= 1 (always true).
    """
    a = np.asarray(polygon, dtype=float)
    if a.shape[0] > MAX_EDGES:
        raise ScenarioError(f"support polygon has {a.shape[0]} edges, at most {MAX_EDGES}")
    edge = np.roll(a, -1, axis=0) - a
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    H = np.zeros((MAX_EDGES, 2))
    h = np.ones(MAX_EDGES)
    H[: a.shape[0]] = normal
    h[: a.shape[0]] = np.einsum("ij,ij->i", normal, a)
    return H, h


def distance_outside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Euclidean distance (n,) [m] of points (n, 2) outside a convex CCW polygon (v, 2); 0 inside.

    A point within 1e-12 of the inner side of every edge counts as inside; outside, the
    distance is to the nearest point of the polygon's boundary.
    """
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    edge = b - a  # (v, 2)
    rel = points[:, None, :] - a[None, :, :]  # (n, v, 2)
    cross = edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]
    inside = np.all(cross >= -1e-12, axis=1)
    s = np.clip(np.einsum("nvi,vi->nv", rel, edge) / np.einsum("vi,vi->v", edge, edge), 0, 1)
    nearest = a[None] + s[..., None] * edge[None]
    dist = np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)
    return np.where(inside, 0.0, dist)


def signed_margin_to_hulls(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Signed distance (m,) [m] of each point of points (m, 2) to the boundary of the convex
    hull of its own vertices (m, v, 2): positive inside, negative outside (a few vertices
    per point, e.g. the corners of the feet in contact; repeated vertices are allowed).

    Vectorized over the points without computing any hull: a directed pair of vertices
    (i, j) is an edge of the counter-clockwise hull when no vertex lies to its right
    (within 1e-12 m); the distance to the boundary is the smallest distance to these edge
    segments, and a point is inside when it lies to the left of all of them. Collinear
    vertices give overlapping edges, which change neither.
    """
    v = vertices.shape[1]
    i, j = np.nonzero(~np.eye(v, dtype=bool))  # every directed pair
    a, edge = vertices[:, i], vertices[:, j] - vertices[:, i]  # (m, e, 2)
    length2 = np.einsum("mei,mei->me", edge, edge)
    rel_v = vertices[:, None, :, :] - a[:, :, None, :]  # (m, e, v, 2)
    side = edge[..., None, 0] * rel_v[..., 1] - edge[..., None, 1] * rel_v[..., 0]
    scale = np.sqrt(length2)
    hull_edge = (side >= -1e-12 * np.maximum(scale, 1.0)[..., None]).all(axis=2)
    hull_edge &= length2 > 1e-24
    rel = points[:, None, :] - a  # (m, e, 2)
    s = np.clip(np.einsum("mei,mei->me", rel, edge) / np.where(hull_edge, length2, 1.0), 0, 1)
    dist = np.linalg.norm(rel - s[..., None] * edge, axis=2)
    cross = edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]
    inside = np.where(hull_edge, cross >= 0.0, True).all(axis=1)
    nearest = np.where(hull_edge, dist, np.inf).min(axis=1)
    return np.where(inside, nearest, -nearest)
