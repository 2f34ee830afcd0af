"""The projection of a commanded ZMP onto the support polygon of its tick: the centre of
pressure of the plant (:mod:`zmpbench.plant`) cannot leave the feet. Vectorized
(:func:`project_onto_polygon`) and per tick in scalars (:class:`SupportProjector`, the
closed loop's path), onto the reference's polygons or onto the feet a generator placed
itself (:class:`ChosenSupportProjector`). See ``docs/methods.md#the-plant``.
"""

from __future__ import annotations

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
    :func:`project_onto_polygon`. Each polygon's half-planes and edges are prepared once,
    as Python floats (numpy scalars cost several times more per operation), and listed per
    tick: ``planes[k]`` ((nx, ny, h + tol) per edge, the inside test) and ``segments[k]``
    ((ax, ay, ex, ey, 1/|e|^2) per edge, the nearest boundary point)."""

    def __init__(self, reference: Reference) -> None:
        if reference.polygon_index is None:
            raise ValueError(f"reference {reference.name!r} has no support polygons")
        prepared = [_edges(p) for p in reference.polygons]
        index = reference.polygon_index.tolist()
        self.planes = [prepared[i][0] for i in index]
        self.segments = [prepared[i][1] for i in index]

    def __deepcopy__(self, memo: dict) -> SupportProjector:
        """Itself: it never changes once made, and a push trial copies the generator, and
        with it the reference this projector is kept on, many times."""
        return self

    def project(self, k: int, x: float, y: float) -> tuple[float, float, bool]:
        """The projection (x, y) [m] of the point (x, y) onto tick k's support polygon, and
        whether it moved (the command was saturated)."""
        for nx, ny, h in self.planes[k]:
            if nx * x + ny * y > h:
                return (*nearest_on_boundary(self.segments[k], x, y), True)
        return x, y, False


class ChosenSupportProjector:
    """The projection onto the support polygon of the feet a generator placed itself (a
    generator with ``places_footsteps``, e.g. ``mpc-stepping``): at tick k, after the
    generator's call of tick k, ``generator.support_polygon(k)`` (CCW vertices of the
    feet in contact at k, all landed); each polygon's half-planes and edges prepared once
    per array, and ``planes[k]``/``segments[k]`` read as :class:`SupportProjector`'s."""

    def __init__(self, generator) -> None:
        self._polygon_at = generator.support_polygon
        self._polygon: np.ndarray | None = None
        self._prepared: tuple[tuple, tuple] = ((), ())
        self.planes, self.segments = _PerTick(self, 0), _PerTick(self, 1)

    def prepared(self, k: int) -> tuple[tuple, tuple]:
        """(planes, segments) of tick k's chosen polygon."""
        polygon = self._polygon_at(k)
        if polygon is not self._polygon:  # held, so its identity is never reused
            self._polygon, self._prepared = polygon, _edges(polygon)
        return self._prepared

    def project(self, k: int, x: float, y: float) -> tuple[float, float, bool]:
        """As :meth:`SupportProjector.project`, onto the generator's chosen feet."""
        planes, segments = self.prepared(k)
        for nx, ny, h in planes:
            if nx * x + ny * y > h:
                return (*nearest_on_boundary(segments, x, y), True)
        return x, y, False


class _PerTick:
    """``planes`` or ``segments`` of a :class:`ChosenSupportProjector`, indexed by tick."""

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
    """A CCW polygon's half-planes ((nx, ny, h + tol) per edge) and edges ((ax, ay, ex, ey,
    1/|e|^2) per edge), Python floats."""
    a = np.asarray(polygon, dtype=float)
    v = a.shape[0]
    H, h = halfplanes(a)
    e = np.roll(a, -1, axis=0) - a
    inv = 1.0 / (e * e).sum(1)
    planes = np.column_stack([H[:v], h[:v] + INSIDE_TOL_M]).tolist()
    segments = np.column_stack([a, e, inv]).tolist()
    return tuple(map(tuple, planes)), tuple(map(tuple, segments))


def nearest_on_boundary(segments: tuple, zx: float, zy: float) -> tuple[float, float]:
    """The point of a convex polygon's boundary nearest to (zx, zy), over its edges
    ``segments`` (:class:`SupportProjector`): the clipped foot of the perpendicular."""
    best, bx, by = math.inf, zx, zy
    for ax, ay, ex, ey, inv in segments:
        s = ((zx - ax) * ex + (zy - ay) * ey) * inv
        s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
        qx, qy = ax + s * ex, ay + s * ey
        d = (qx - zx) * (qx - zx) + (qy - zy) * (qy - zy)
        if d < best:
            best, bx, by = d, qx, qy
    return bx, by
