"""Distances between points, segments and the paddle disc, in numpy (batched).

The numpy reference of the compiled kernels in
:mod:`paddlecatch.robot.collision_kernels` (``tests/test_collision.py`` checks
that they agree to 1e-9). All lengths in metres, every vector in one common
frame (the world, in practice). Leading batch dimensions broadcast.

The disc is a solid cylinder (radius R, thickness h, axis the disc frame's z).
Its signed distance ``sd(p)`` (negative inside: minus the depth to the nearest
face or the rim) is convex in ``p``, so along a segment ``sd(a + t (b - a))`` is
a convex function of ``t`` and golden-section search finds its minimum: the
segment-disc distance is exact to the search's resolution (t to 1e-13 of the
segment, 64 iterations), not a bound.
"""

from __future__ import annotations

import numpy as np

from paddlecatch.ball.physics import Disc, closest_point_on_disc

GOLDEN_ITERATIONS = 36  #: golden-section steps of the segment-disc search (0.618^36 ~ 3e-8 of the segment)
_EPS = 1e-300  # a squared length below this is a point
PARALLEL = 1e-12  #: sin^2 of the angle below which two segments count as parallel


def point_segment_closest(p: np.ndarray, a: np.ndarray, b: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of the segment a-b to p.

    Args:
        p, a, b: (..., 3) [m].

    Returns:
        t (...,) in [0, 1], the closest point being ``a + t (b - a)``, and the
        distance (...,) [m].
    """
    ab = b - a
    denom = np.sum(ab * ab, axis=-1)
    num = np.sum((p - a) * ab, axis=-1)
    t = np.where(denom > _EPS, np.clip(num / np.where(denom > _EPS, denom, 1.0), 0.0, 1.0), 0.0)
    return t, np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def segment_segment_distance(a0: np.ndarray, b0: np.ndarray, a1: np.ndarray, b1: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance between the segments a0-b0 and a1-b1 (Ericson, *Real-Time
    Collision Detection*, 5.1.9: clamp s, solve t, re-clamp s).

    Parallel segments (the normal equations singular) take s = 0 and the
    t that goes with it, which is a closest pair of an overlapping pair too.

    Args:
        a0, b0, a1, b1: (..., 3) [m].

    Returns:
        distance (...,) [m] and the parameters s, t (...,) in [0, 1] of the
        closest points ``a0 + s (b0 - a0)``, ``a1 + t (b1 - a1)``.
    """
    d0, d1, r = b0 - a0, b1 - a1, a0 - a1
    aa, ee = np.sum(d0 * d0, axis=-1), np.sum(d1 * d1, axis=-1)
    f, c, bb = np.sum(d1 * r, axis=-1), np.sum(d0 * r, axis=-1), np.sum(d0 * d1, axis=-1)
    point0, point1 = aa <= _EPS, ee <= _EPS
    safe_a, safe_e = np.where(point0, 1.0, aa), np.where(point1, 1.0, ee)
    denom = aa * ee - bb * bb
    skew = denom > PARALLEL * aa * ee
    s = np.where(skew, np.clip((bb * f - c * ee) / np.where(skew, denom, 1.0), 0.0, 1.0), 0.0)
    t = (bb * s + f) / safe_e
    s = np.where(t < 0.0, np.clip(-c / safe_a, 0.0, 1.0),
                 np.where(t > 1.0, np.clip((bb - c) / safe_a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    # degenerate segments: a point against a segment (or a point)
    s = np.where(point1, np.clip(-c / safe_a, 0.0, 1.0), s)
    t = np.where(point1, 0.0, t)
    s = np.where(point0, 0.0, s)
    t = np.where(point0, np.where(point1, 0.0, np.clip(f / safe_e, 0.0, 1.0)), t)
    gap = (a0 + s[..., None] * d0) - (a1 + t[..., None] * d1)
    return np.linalg.norm(gap, axis=-1), s, t


def point_disc_distance(p_world: np.ndarray, disc: Disc) -> float:
    """Signed distance [m] of the point p_world (3,) from the solid disc: the
    Euclidean distance outside, minus the depth to the nearest face or rim inside.

    Outside it is :func:`paddlecatch.ball.physics.closest_point_on_disc`'s
    distance; inside, that function reports the depth below the nearer face
    only, and the rim's depth ``R - rho`` is taken into account here.
    """
    _, _, distance = closest_point_on_disc(np.asarray(p_world, dtype=float), disc)
    if distance >= 0.0:
        return float(distance)
    local = disc.R_world.T @ (p_world - disc.p_world)
    return float(max(distance, np.hypot(local[0], local[1]) - disc.radius))


def point_disc_signed_distance(p: np.ndarray, p_disc: np.ndarray, R_disc: np.ndarray,
                               radius: float, thickness: float) -> np.ndarray:
    """Batched signed distance [m] of points p (..., 3) from the solid disc at
    p_disc (..., 3) [m] with frame R_disc (..., 3, 3) (z the axis)."""
    local = np.einsum("...ji,...j->...i", R_disc, p - p_disc)
    rho = np.hypot(local[..., 0], local[..., 1])
    radial = rho - radius
    axial = np.abs(local[..., 2]) - 0.5 * thickness
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    return np.where((radial > 0.0) | (axial > 0.0), outside, np.maximum(radial, axial))


def segment_disc_distance(a: np.ndarray, b: np.ndarray, p_disc: np.ndarray, R_disc: np.ndarray,
                          radius: float, thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance [m] between the segment a-b (..., 3) and the solid disc
    (golden-section search on the convex ``sd(a + t (b - a))``).

    Returns:
        distance (...,) [m] (negative when the segment enters the disc: minus the
        largest depth) and the parameter t (...,) of the closest point.
    """
    a, b = np.broadcast_arrays(a, b)
    shape = a.shape[:-1]
    g = 0.5 * (np.sqrt(5.0) - 1.0)

    def f(t: np.ndarray) -> np.ndarray:
        return point_disc_signed_distance(a + t[..., None] * (b - a), p_disc, R_disc,
                                          radius, thickness)

    lo, hi = np.zeros(shape), np.ones(shape)
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(GOLDEN_ITERATIONS):
        left = f1 < f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x_new = np.where(left, hi - g * (hi - lo), lo + g * (hi - lo))
        f_new = f(x_new)
        x1, x2, f1, f2 = (np.where(left, x_new, x2), np.where(left, x1, x_new),
                          np.where(left, f_new, f2), np.where(left, f1, f_new))
    ends = [np.zeros(shape), np.ones(shape), x1, x2]
    values = np.stack([f(ends[0]), f(ends[1]), f1, f2])
    k = np.argmin(values, axis=0)
    t = np.choose(k, ends)
    return np.take_along_axis(values, k[None], axis=0)[0], t


def disc_lowest_z(p_disc: np.ndarray, R_disc: np.ndarray, radius: float, thickness: float
                  ) -> np.ndarray:
    """Height [m] of the lowest point of the solid disc (rim or face edge): with
    n_z the z component of the disc axis, ``p_z - R sqrt(1 - n_z^2) - h/2 |n_z|``."""
    n_z = R_disc[..., 2, 2]
    return (p_disc[..., 2] - radius * np.sqrt(np.maximum(1.0 - n_z * n_z, 0.0))
            - 0.5 * thickness * np.abs(n_z))
