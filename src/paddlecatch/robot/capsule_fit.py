"""Fit a minimum-volume capsule around a point set (mesh vertices, box corners).

A capsule (segment ``a``-``b`` [m] and radius [m]) is convex, so containing
every vertex of a mesh means containing the mesh's convex hull - what MuJoCo
collides with - and the mesh itself, what Coal collides with.

The fit minimises the volume ``pi r^2 |b - a| + 4/3 pi r^3`` subject to
containment. For a fixed axis line (point ``c``, unit direction ``u``) the
problem is one-dimensional: with the axial coordinate ``s_i`` and the distance
``d_i`` of vertex i from the line, a radius ``r >= max d_i`` admits the shortest
segment ``[t0, t1]`` along the line with

    t1 = max_i (s_i - sqrt(r^2 - d_i^2)),   t0 = min_i (s_i + sqrt(r^2 - d_i^2)),

so the volume is a function of ``r`` alone, minimised on a grid and refined by
golden-section search. The four line parameters (two tilt angles of the axis,
two offsets across it) are searched by Nelder-Mead from each principal axis of
the points (PCA) in turn. The final radius is recomputed as the largest
distance of the points from the segment, so containment holds to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.optimize import minimize
from scipy.spatial import ConvexHull


@dataclass(frozen=True)
class Capsule:
    """A capsule in some frame F.

    Attributes:
        a_F, b_F: (3,) segment endpoints [m].
        radius: [m].
    """

    a_F: np.ndarray
    b_F: np.ndarray
    radius: float

    @property
    def volume(self) -> float:
        """Volume [m^3]: cylinder plus two hemispheres."""
        length = float(np.linalg.norm(self.b_F - self.a_F))
        return np.pi * self.radius**2 * length + 4.0 / 3.0 * np.pi * self.radius**3


def capsule_volume(radius: float, length: float) -> float:
    """Volume of a capsule of radius [m] and segment length [m], in m^3."""
    return np.pi * radius**2 * length + 4.0 / 3.0 * np.pi * radius**3


def point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) distances [m] of points (N, 3) from the segment a-b (3,) [m]."""
    ab = b - a
    denom = float(ab @ ab)
    t = np.zeros(len(points)) if denom == 0.0 else np.clip((points - a) @ ab / denom, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


@njit(cache=True, nogil=True, error_model="numpy")
def _extent(s, d2, r):
    """Shortest segment [t0, t1] along the line for radius r [m]."""
    t0, t1 = np.inf, -np.inf
    for i in range(s.shape[0]):
        h = np.sqrt(max(r * r - d2[i], 0.0))
        t0 = min(t0, s[i] + h)
        t1 = max(t1, s[i] - h)
    return t0, t1


@njit(cache=True, nogil=True, error_model="numpy")
def _volume_at(s, d2, r):
    """Volume [m^3] of the shortest capsule of radius r around the line (N,) s, d^2."""
    t0, t1 = _extent(s, d2, r)
    return np.pi * r * r * max(t1 - t0, 0.0) + 4.0 / 3.0 * np.pi * r * r * r


@njit(cache=True, nogil=True, error_model="numpy")
def best_radius(s, d, grid=48, iters=60):
    """Radius [m] and volume [m^3] of the smallest capsule around a line, for the
    points' axial coordinates ``s`` (N,) [m] and distances ``d`` (N,) [m] from it:
    a grid over [max d, bounding-sphere radius], then golden-section search
    between the best grid point's neighbours."""
    d2 = d * d
    r0 = np.max(d)
    r1 = np.sqrt(r0 * r0 + (0.5 * (np.max(s) - np.min(s))) ** 2) + 1e-12
    step = (r1 - r0) / (grid - 1)
    k_best, f_best = 0, np.inf
    for k in range(grid):
        f = _volume_at(s, d2, r0 + k * step)
        if f < f_best:
            k_best, f_best = k, f
    lo = r0 + max(k_best - 1, 0) * step
    hi = r0 + min(k_best + 1, grid - 1) * step
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = _volume_at(s, d2, x1), _volume_at(s, d2, x2)
    for _ in range(iters):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = _volume_at(s, d2, x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = _volume_at(s, d2, x2)
    r_best = r0 + k_best * step
    if f1 < f_best:
        r_best, f_best = x1, f1
    if f2 < f_best:
        r_best, f_best = x2, f2
    return r_best, f_best


@njit(cache=True, nogil=True, error_model="numpy")
def _line_volume(points, c, u):
    """Smallest capsule volume [m^3] with its axis on the line c + t u."""
    n = points.shape[0]
    s, d = np.empty(n), np.empty(n)
    for i in range(n):
        x0, x1, x2 = points[i, 0] - c[0], points[i, 1] - c[1], points[i, 2] - c[2]
        si = x0 * u[0] + x1 * u[1] + x2 * u[2]
        y0, y1, y2 = x0 - si * u[0], x1 - si * u[1], x2 - si * u[2]
        s[i], d[i] = si, np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    return best_radius(s, d)[1]


def _line(params: np.ndarray, centre: np.ndarray, basis: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """Axis point and unit direction from (tilt1, tilt2, offset1, offset2)."""
    u = basis[0] + params[0] * basis[1] + params[1] * basis[2]
    u = u / np.linalg.norm(u)
    return centre + params[2] * basis[1] + params[3] * basis[2], u


def _line_coordinates(points: np.ndarray, c: np.ndarray, u: np.ndarray):
    rel = points - c
    s = rel @ u
    d = np.linalg.norm(rel - s[:, None] * u, axis=1)
    return s, d


def capsule_around_line(points: np.ndarray, c: np.ndarray, u: np.ndarray) -> Capsule:
    """Smallest capsule with its axis on the line through c (3,) along unit u (3,)."""
    s, d = _line_coordinates(points, c, u)
    r, _ = best_radius(s, d)
    t0, t1 = _extent(s, d * d, r)
    if t1 < t0:  # a sphere contains them: put it in the middle of the admissible range
        t0 = t1 = 0.5 * (t0 + t1)
    a, b = c + t0 * u, c + t1 * u
    return Capsule(a, b, float(np.max(point_segment_distances(points, a, b))))


def box_corners(half_extents: np.ndarray) -> np.ndarray:
    """(8, 3) corners of a box centred at the origin with the given half sides [m]."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return signs * np.asarray(half_extents, dtype=float)


def box_capsule(half_extents: np.ndarray) -> Capsule:
    """Smallest capsule around a box centred at the origin, its axis on the box's
    longest side (by symmetry the optimum; checked against :func:`fit_capsule`)."""
    half = np.asarray(half_extents, dtype=float)
    axis = np.zeros(3)
    axis[int(np.argmax(half))] = 1.0
    return capsule_around_line(box_corners(half), np.zeros(3), axis)


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) [m] and principal axes (3, 3) (rows, largest spread first)."""
    centre = points.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((points - centre).T))
    return centre, vecs[:, ::-1].T.copy()


def fit_capsule(points: np.ndarray) -> Capsule:
    """Minimum-volume capsule containing every point of ``points`` (N, 3) [m].

    Deterministic: the same points give the same capsule.
    """
    points = np.asarray(points, dtype=float)
    centre, axes = principal_axes(points)
    scale = float(np.max(np.linalg.norm(points - centre, axis=1)))
    best: Capsule | None = None
    for k in range(3):
        basis = np.roll(axes, -k, axis=0)

        def volume(params: np.ndarray, basis: np.ndarray = basis) -> float:
            c, u = _line(params, centre, basis)
            return _line_volume(points, c, u)

        x = np.zeros(4)
        for step in (0.2, 0.02):  # a restart refreshes the simplex (Nelder-Mead stalls on kinks)
            simplex = np.vstack([x, x + np.diag([step, step, step * scale, step * scale])])
            res = minimize(volume, x, method="Nelder-Mead",
                           options={"initial_simplex": simplex, "xatol": 1e-7, "fatol": 1e-12,
                                    "maxiter": 2000})
            x = res.x
        c, u = _line(x, centre, basis)
        cap = capsule_around_line(points, c, u)
        if best is None or cap.volume < best.volume:
            best = cap
    assert best is not None
    return best


def clip_hull(points: np.ndarray, normal: np.ndarray, offset: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of the two halves of the convex hull of ``points`` cut by the
    plane ``normal . x = offset`` [m]: the hull vertices on each side plus the
    points where hull edges cross the plane (on both sides).

    A capsule around each half then contains that half of the hull, so the
    two capsules together contain the whole hull (and the mesh inside it).
    """
    hull = ConvexHull(points)
    vertices = points[hull.vertices]
    level = points @ normal - offset
    edges = set()
    for tri in hull.simplices:
        for i in range(3):
            j, k = sorted((int(tri[i]), int(tri[(i + 1) % 3])))
            edges.add((j, k))
    cross = []
    for j, k in sorted(edges):
        if level[j] * level[k] < 0.0:
            w = level[j] / (level[j] - level[k])
            cross.append(points[j] + w * (points[k] - points[j]))
    cross_arr = np.array(cross).reshape(-1, 3)
    side = vertices @ normal - offset
    below = np.vstack([vertices[side <= 0.0], cross_arr])
    above = np.vstack([vertices[side >= 0.0], cross_arr])
    return below, above


def capsule_surface_points(cap: Capsule, n_around: int = 48, n_along: int = 16) -> np.ndarray:
    """(M, 3) points spread over the capsule's surface [m]: rings on the cylinder
    and on the two hemispherical caps (for tightness measures)."""
    axis = cap.b_F - cap.a_F
    length = float(np.linalg.norm(axis))
    u = axis / length if length > 0.0 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    phi = np.linspace(0.0, 2.0 * np.pi, n_around, endpoint=False)
    ring = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    out = [cap.a_F + s * axis + cap.radius * ring for s in np.linspace(0.0, 1.0, n_along)]
    for end, sign in ((cap.a_F, -1.0), (cap.b_F, 1.0)):
        for theta in np.linspace(0.0, 0.5 * np.pi, n_along // 2 + 1)[1:]:
            out.append(end + cap.radius * (np.cos(theta) * ring + sign * np.sin(theta) * u))
    return np.vstack(out)


def distance_to_hull(points: np.ndarray, hull_points: np.ndarray) -> np.ndarray:
    """(M,) distance [m] of points (M, 3) from the convex hull of hull_points (N, 3);
    0 inside. Exact: the nearest of the hull's triangles (face or edge)."""
    hull = ConvexHull(hull_points)
    inside = np.all(points @ hull.equations[:, :3].T + hull.equations[:, 3] <= 1e-12, axis=1)
    tri = hull_points[hull.simplices]  # (T, 3, 3)
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    rel = points[:, None, :] - v0[None]  # (M, T, 3)
    h = np.einsum("mtk,tk->mt", rel, n)
    proj = rel - h[..., None] * n[None]
    # barycentric coordinates of the projection in the triangle
    d00, d01, d11 = np.sum(e1 * e1, 1), np.sum(e1 * e2, 1), np.sum(e2 * e2, 1)
    p1, p2 = np.einsum("mtk,tk->mt", proj, e1), np.einsum("mtk,tk->mt", proj, e2)
    det = d00 * d11 - d01 * d01
    beta = (d11 * p1 - d01 * p2) / det
    gamma = (d00 * p2 - d01 * p1) / det
    in_face = (beta >= 0.0) & (gamma >= 0.0) & (beta + gamma <= 1.0)
    best = np.where(in_face, np.abs(h), np.inf)
    corners = [tri[:, 0], tri[:, 1], tri[:, 2]]
    for i in range(3):
        a, b = corners[i][None], corners[(i + 1) % 3][None]
        ab = b - a
        t = np.clip(np.sum((points[:, None] - a) * ab, -1) / np.sum(ab * ab, -1), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=-1))
    return np.where(inside, 0.0, best.min(axis=1))
