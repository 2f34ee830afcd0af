"""The projection of a commanded ZMP onto the support polygon of its tick: the centre of
pressure of the plant (:mod:`zmpbench.plant`) cannot leave the feet. Vectorized
(:func:`project_onto_polygon`) and per tick in scalars (:class:`SupportProjector`, the
closed loop's path), onto the reference's polygons or onto the feet a generator placed
itself (:class:`ChosenSupportProjector`). See ``docs/methods.md#the-plant``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from zmpbench.geometry import halfplanes
from zmpbench.reference import Reference

#: a commanded ZMP within this distance [m] outside its polygon counts as inside (rounding)
INSIDE_TOL_M = 1e-12


def project_onto_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Euclidean projection (m, 2) of points (m, 2) [m] onto a convex CCW polygon (v, 2).

    A point inside (within :data:`INSIDE_TOL_M` of every edge's inner side, the test of
    :func:`zmpbench.geometry.halfplanes`) is returned unchanged; any other goes to the
    nearest point of the boundary: over the edges, the clipped foot of the perpendicular.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    a = np.asarray(polygon, dtype=float)
    v = a.shape[0]
    H, h = halfplanes(a)
    inside = np.all(points @ H[:v].T <= h[:v] + INSIDE_TOL_M, axis=1)
    edge = np.roll(a, -1, axis=0) - a  # (v, 2)
    rel = points[:, None, :] - a[None]  # (m, v, 2)
    s = np.clip(np.einsum("mvi,vi->mv", rel, edge) / np.einsum("vi,vi->v", edge, edge), 0, 1)
    nearest = a[None] + s[..., None] * edge[None]  # (m, v, 2)
    best = np.argmin(
        np.einsum("mvi,mvi->mv", points[:, None] - nearest, points[:, None] - nearest), 1
    )
    out = nearest[np.arange(points.shape[0]), best]
    return np.where(inside[:, None], points, out)


class SupportProjector:
    """The projection onto the support polygon of each tick of a reference, one point at
    a time in scalars (the closed loop's per-tick path), the same projection as
    :func:`project_onto_polygon`. Each polygon is prepared once, as Python floats (numpy
    scalars cost several times more per operation), and listed per tick: ``boxes[k]``
    ((x_lo, x_hi, y_lo, y_hi), an axis-aligned box inside the polygon: a point in it is
    inside without the half-planes, :func:`inner_box`) and ``edges[k]`` ((nx, ny, h + tol,
    ax, ay, ex, ey, 1/|e|^2) per edge: its half-plane, the inside test, and its segment,
    for the nearest boundary point)."""

    def __init__(self, reference: Reference) -> None:
        if reference.polygon_index is None:
            raise ValueError(f"reference {reference.name!r} has no support polygons")
        prepared = [_edges(p) for p in reference.polygons]
        self._index = reference.polygon_index
        index = self._index.tolist()
        self.edges = [prepared[i][0] for i in index]
        self.boxes = [prepared[i][1] for i in index]
        self._prepared = prepared

    @functools.cached_property
    def halfplanes(self) -> tuple[np.ndarray, np.ndarray]:
        """Per tick, every edge's outward normal (n, e, 2) and offset + tolerance (n, e),
        ``edges``' half-planes as arrays (the vectorized inside test: n . z <= h on every
        edge); polygons of fewer than e edges padded with 0 . z <= inf."""
        m, e = len(self._prepared), max(len(edges) for edges, _ in self._prepared)
        normals, offsets = np.zeros((m, e, 2)), np.full((m, e), np.inf)
        for i, (edges, _) in enumerate(self._prepared):
            rows = np.array(edges, dtype=float).reshape(-1, 8)
            normals[i, : len(rows)], offsets[i, : len(rows)] = rows[:, 0:2], rows[:, 2]
        return normals[self._index], offsets[self._index]

    def __deepcopy__(self, memo: dict) -> SupportProjector:
        """Itself: it never changes once made, and a push trial copies the generator, and
        with it the reference this projector is kept on, many times."""
        return self

    def project(self, k: int, x: float, y: float) -> tuple[float, float, bool]:
        """The projection (x, y) [m] of the point (x, y) onto tick k's support polygon, and
        whether it moved (the command was saturated)."""
        x_lo, x_hi, y_lo, y_hi = self.boxes[k]
        if x_lo <= x <= x_hi and y_lo <= y <= y_hi:
            return x, y, False
        return halfplane_projection(self.edges[k], x, y)


class ChosenSupportProjector:
    """The projection onto the support polygon of the feet a generator placed itself (a
    generator with ``places_footsteps``, e.g. ``mpc-stepping``): at tick k, after the
    generator's call of tick k, ``generator.support_polygon(k)`` (CCW vertices of the
    feet in contact at k, all landed); each polygon's edges and box prepared once per
    array, and ``edges[k]`` and ``boxes[k]`` read as :class:`SupportProjector`'s."""

    def __init__(self, generator) -> None:
        self._polygon_at = generator.support_polygon
        self._polygon: np.ndarray | None = None
        self._prepared: tuple[tuple, tuple] = ((), EMPTY_BOX)
        self.edges, self.boxes = _PerTick(self, 0), _PerTick(self, 1)

    def prepared(self, k: int) -> tuple[tuple, tuple]:
        """(edges, box) of tick k's chosen polygon."""
        polygon = self._polygon_at(k)
        if polygon is not self._polygon:  # held, so its identity is never reused
            self._polygon, self._prepared = polygon, _edges(polygon)
        return self._prepared

    def project(self, k: int, x: float, y: float) -> tuple[float, float, bool]:
        """As :meth:`SupportProjector.project`, onto the generator's chosen feet."""
        edges, (x_lo, x_hi, y_lo, y_hi) = self.prepared(k)
        if x_lo <= x <= x_hi and y_lo <= y <= y_hi:
            return x, y, False
        return halfplane_projection(edges, x, y)


class _PerTick:
    """``edges`` or ``boxes`` of a :class:`ChosenSupportProjector`, indexed by tick."""

    __slots__ = ("_of", "_part")

    def __init__(self, of: ChosenSupportProjector, part: int) -> None:
        self._of, self._part = of, part

    def __getitem__(self, k: int) -> tuple:
        return self._of.prepared(k)[self._part]


def projector_for(reference: Reference, generator=None):
    """The projector of a loop: onto the feet ``generator`` placed where it places its own
    footsteps (``places_footsteps``), else onto the reference's polygons."""
    if generator is not None and getattr(generator, "places_footsteps", False):
        return ChosenSupportProjector(generator)
    return projector_of(reference)


def projector_of(reference: Reference) -> SupportProjector:
    """The reference's :class:`SupportProjector`, prepared once per reference object (its
    polygons do not change) and kept on it: every loop of a bisection shares it."""
    cached = reference.__dict__.get("_support_projector")
    if cached is None:
        cached = reference.__dict__["_support_projector"] = SupportProjector(reference)
    return cached


def _edges(polygon: np.ndarray) -> tuple[tuple, tuple]:
    """A CCW polygon's edges ((nx, ny, h + tol, ax, ay, ex, ey, 1/|e|^2) per edge: unit
    outward normal, offset, start vertex, edge vector) and :func:`inner_box`, Python
    floats."""
    a = np.asarray(polygon, dtype=float)
    v = a.shape[0]
    H, h = halfplanes(a)
    e = np.roll(a, -1, axis=0) - a
    inv = 1.0 / (e * e).sum(1)
    edges = np.column_stack([H[:v], h[:v] + INSIDE_TOL_M, a, e, inv]).tolist()
    return tuple(map(tuple, edges)), inner_box(a, H[:v], h[:v])


#: a box no point is in (a polygon without an inner box)
EMPTY_BOX = (math.inf, -math.inf, math.inf, -math.inf)
#: the inner box's shrink below the largest that fits [relative]: its corners then pass the
#: half-planes by far more than any rounding of n . z (:func:`inner_box`)
BOX_SHRINK = 1e-9


def inner_box(
    polygon: np.ndarray, normals: np.ndarray, offsets: np.ndarray
) -> tuple[float, float, float, float]:
    """An axis-aligned box (x_lo, x_hi, y_lo, y_hi) [m] inside a convex CCW polygon (v, 2)
    with outward unit ``normals`` (v, 2) and ``offsets`` (v,): the polygon's bounding box,
    shrunk about the mean of its vertices until it fits (an axis-aligned rectangle is its
    own box, up to :data:`BOX_SHRINK`), or :data:`EMPTY_BOX`.

    A fast inside test: the box is convex, so every point in it satisfies n . z <= h
    wherever its four corners do, and the corners satisfy it with a margin of about
    BOX_SHRINK times the box's size (a tenth of a nanometre for a foot) where the rounding
    of n . z is 1e-16 of the coordinates: a point in the box passes the half-plane test
    (and :data:`INSIDE_TOL_M`) exactly as computed, so testing the box first changes no
    result. Points outside the box go to the half-planes."""
    centre = polygon.mean(axis=0)
    half = 0.5 * (polygon.max(axis=0) - polygon.min(axis=0))
    reach = np.abs(normals) @ half  # (v,) n . corner - n . centre at the farthest corner
    room = offsets - normals @ centre
    if not np.all(reach > 0) or np.any(room <= 0):
        return EMPTY_BOX
    scale = float(np.min(room / reach)) * (1.0 - BOX_SHRINK)
    lo, hi = centre - scale * half, centre + scale * half
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    if np.any(corners @ normals.T > offsets):  # rounding beyond the margin: no box
        return EMPTY_BOX
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def halfplane_projection(edges: tuple, x: float, y: float) -> tuple[float, float, bool]:
    """The projection (x, y) [m] of the point (x, y) onto a convex polygon given by its
    ``edges`` (:class:`SupportProjector`), and whether it moved: the point itself if it
    passes every half-plane, else the nearest point of the boundary, the clipped foot of
    the perpendicular on the nearest edge.

    That point lies on an edge whose half-plane the point violates (the nearest point of a
    convex polygon to a point outside it is on an edge the point is beyond, or at a vertex
    of one), so only those edges are searched."""
    best, bx, by = math.inf, x, y
    for nx, ny, h, ax, ay, ex, ey, inv in edges:
        if nx * x + ny * y > h:
            s = ((x - ax) * ex + (y - ay) * ey) * inv
            s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
            qx, qy = ax + s * ex, ay + s * ey
            d = (qx - x) * (qx - x) + (qy - y) * (qy - y)
            if d < best:
                best, bx, by = d, qx, qy
    return bx, by, best < math.inf
