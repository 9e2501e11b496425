"""Compiled (numba) collision kernels: capsule kinematics, distances, clearances.

Each function mirrors numpy code - :mod:`paddlecatch.robot.collision` and
:mod:`paddlecatch.robot.proximity` are the reference - and
``tests/test_collision.py`` checks that they agree to 1e-9. In the style of
:mod:`paddlecatch.control.kernels`: the ``*_into`` functions write into buffers
the caller owns and nothing allocates, so they can run inside a numba rollout.

Conventions: vectors (3,) float64 in the world frame, lengths [m]. Capsules
are indexed 0..C-1; index C in a pair stands for the paddle disc (a solid
cylinder: radius, thickness, axis the disc frame's z). Arrays for the
arguments come from :class:`paddlecatch.robot.collision.CollisionModel`
(``kernel_args``), the scratch buffers from :func:`new_collision_work`.
Distances are exact: segment-segment in closed form, segment-disc by
golden-section search on a convex function (not a bound).

Use in a rollout (C = ``len(cm.names)``)::

    Rp, pp, frame, a_local, b_local, R7_disc, p7_disc = cm.kernel_args()
    R_joint, p_joint = new_collision_work()
    a, b = np.empty((C, 3)), np.empty((C, 3))
    R_disc, p_disc = np.empty((3, 3)), np.empty(3)
    # per tick, inside numba:
    capsules_into(q, Rp, pp, frame, a_local, b_local, R7_disc, p7_disc,
                  R_joint, p_joint, a, b, R_disc, p_disc)
    clearance, row = self_collision_clearance(a, b, cm.radius, cm.self_pairs, p_disc,
                                              R_disc, cm.disc_radius, cm.disc_thickness)
    z_min, part = ground_clearance(a, b, cm.radius, cm.ground_parts, p_disc, R_disc,
                                   cm.disc_radius, cm.disc_thickness)
"""

from __future__ import annotations

import numpy as np
from numba import njit

JIT = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": True}

GOLDEN_ITERATIONS = 36  #: as in :mod:`paddlecatch.robot.proximity`
_EPS = 1e-300
PARALLEL = 1e-12
_BIG = 1e300  # "no pair yet": fastmath assumes no infinities, so not np.inf


@njit(**JIT)
def new_collision_work():
    """Scratch buffers of :func:`capsules_into`: the 8 joint frames (frame 0 the
    world) as R_world_joint (8, 3, 3) and p_world_joint (8, 3) [m]."""
    return np.empty((8, 3, 3)), np.empty((8, 3))


@njit(**JIT)
def capsules_into(q, Rp, pp, frame, a_local, b_local, R_frame7_disc, p_frame7_disc,
                  R_joint, p_joint, a_world, b_world, R_disc, p_disc):
    """World endpoints of every capsule and the disc's pose at configuration q.

    Args:
        q: (7,) joint positions [rad].
        Rp, pp: (7, 3, 3), (7, 3) joint placements in their parents at q = 0 [m].
        frame: (C,) int64 joint frame (0 = world/base, i = joint i) of each capsule.
        a_local, b_local: (C, 3) endpoints in their joint frames [m].
        R_frame7_disc, p_frame7_disc: (3, 3), (3,) disc pose in joint frame 7 [m].
        R_joint, p_joint: (8, 3, 3), (8, 3) scratch; hold the joint frames in
            the world on return (``R_world_joint[i]``, ``p_world_joint[i]`` [m]).
        a_world, b_world: (C, 3) out [m]. R_disc (3, 3), p_disc (3,) out [m].
    """
    for r in range(3):
        p_joint[0, r] = 0.0
        for c in range(3):
            R_joint[0, r, c] = 1.0 if r == c else 0.0
    for i in range(7):
        for r in range(3):
            p_joint[i + 1, r] = (p_joint[i, r] + R_joint[i, r, 0] * pp[i, 0]
                                 + R_joint[i, r, 1] * pp[i, 1] + R_joint[i, r, 2] * pp[i, 2])
        cq, sq = np.cos(q[i]), np.sin(q[i])
        for r in range(3):
            m0, m1, m2 = R_joint[i, r, 0], R_joint[i, r, 1], R_joint[i, r, 2]
            x = m0 * Rp[i, 0, 0] + m1 * Rp[i, 1, 0] + m2 * Rp[i, 2, 0]
            y = m0 * Rp[i, 0, 1] + m1 * Rp[i, 1, 1] + m2 * Rp[i, 2, 1]
            z = m0 * Rp[i, 0, 2] + m1 * Rp[i, 1, 2] + m2 * Rp[i, 2, 2]
            # (R Rp) Rz(q_i): columns x' = c x + s y, y' = -s x + c y, z' = z
            R_joint[i + 1, r, 0] = cq * x + sq * y
            R_joint[i + 1, r, 1] = cq * y - sq * x
            R_joint[i + 1, r, 2] = z
    for k in range(frame.shape[0]):
        f = frame[k]
        for r in range(3):
            a_world[k, r] = (p_joint[f, r] + R_joint[f, r, 0] * a_local[k, 0]
                             + R_joint[f, r, 1] * a_local[k, 1] + R_joint[f, r, 2] * a_local[k, 2])
            b_world[k, r] = (p_joint[f, r] + R_joint[f, r, 0] * b_local[k, 0]
                             + R_joint[f, r, 1] * b_local[k, 1] + R_joint[f, r, 2] * b_local[k, 2])
    for r in range(3):
        p_disc[r] = (p_joint[7, r] + R_joint[7, r, 0] * p_frame7_disc[0]
                     + R_joint[7, r, 1] * p_frame7_disc[1] + R_joint[7, r, 2] * p_frame7_disc[2])
        for c in range(3):
            R_disc[r, c] = (R_joint[7, r, 0] * R_frame7_disc[0, c]
                            + R_joint[7, r, 1] * R_frame7_disc[1, c]
                            + R_joint[7, r, 2] * R_frame7_disc[2, c])


@njit(**JIT)
def point_segment_closest(p, a, b):
    """(t, distance [m]): the closest point of segment a-b to p is a + t (b - a), t in [0, 1]."""
    d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    denom = d0 * d0 + d1 * d1 + d2 * d2
    t = 0.0
    if denom > _EPS:
        t = ((p[0] - a[0]) * d0 + (p[1] - a[1]) * d1 + (p[2] - a[2]) * d2) / denom
        t = min(max(t, 0.0), 1.0)
    x0, x1, x2 = p[0] - a[0] - t * d0, p[1] - a[1] - t * d1, p[2] - a[2] - t * d2
    return t, np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@njit(**JIT)
def _point_segment_distance(p0, p1, p2, a, b):
    """Distance [m] from the point (p0, p1, p2) to segment a-b (as
    :func:`point_segment_closest`, without an array for the point)."""
    d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    denom = d0 * d0 + d1 * d1 + d2 * d2
    t = 0.0
    if denom > _EPS:
        t = ((p0 - a[0]) * d0 + (p1 - a[1]) * d1 + (p2 - a[2]) * d2) / denom
        t = min(max(t, 0.0), 1.0)
    x0, x1, x2 = p0 - a[0] - t * d0, p1 - a[1] - t * d1, p2 - a[2] - t * d2
    return np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@njit(**JIT)
def segment_segment_distance(a0, b0, a1, b1):
    """(distance [m], s, t) between segments a0-b0 and a1-b1; the closest points are
    a0 + s (b0 - a0) and a1 + t (b1 - a1). Ericson 5.1.9; parallel segments take s = 0."""
    u0, u1, u2 = b0[0] - a0[0], b0[1] - a0[1], b0[2] - a0[2]
    v0, v1, v2 = b1[0] - a1[0], b1[1] - a1[1], b1[2] - a1[2]
    r0, r1, r2 = a0[0] - a1[0], a0[1] - a1[1], a0[2] - a1[2]
    aa = u0 * u0 + u1 * u1 + u2 * u2
    ee = v0 * v0 + v1 * v1 + v2 * v2
    f = v0 * r0 + v1 * r1 + v2 * r2
    if aa <= _EPS and ee <= _EPS:
        s, t = 0.0, 0.0
    elif aa <= _EPS:
        s, t = 0.0, min(max(f / ee, 0.0), 1.0)
    else:
        c = u0 * r0 + u1 * r1 + u2 * r2
        if ee <= _EPS:
            s, t = min(max(-c / aa, 0.0), 1.0), 0.0
        else:
            bb = u0 * v0 + u1 * v1 + u2 * v2
            denom = aa * ee - bb * bb
            s = 0.0
            if denom > PARALLEL * aa * ee:
                s = min(max((bb * f - c * ee) / denom, 0.0), 1.0)
            t = (bb * s + f) / ee
            if t < 0.0:
                t, s = 0.0, min(max(-c / aa, 0.0), 1.0)
            elif t > 1.0:
                t, s = 1.0, min(max((bb - c) / aa, 0.0), 1.0)
    g0 = r0 + s * u0 - t * v0
    g1 = r1 + s * u1 - t * v1
    g2 = r2 + s * u2 - t * v2
    return np.sqrt(g0 * g0 + g1 * g1 + g2 * g2), s, t


@njit(**JIT)
def _disc_sd(x0, x1, x2, p_disc, R_disc, radius, half):
    """Signed distance [m] of the point (x0, x1, x2) from the solid disc."""
    y0, y1, y2 = x0 - p_disc[0], x1 - p_disc[1], x2 - p_disc[2]
    l0 = R_disc[0, 0] * y0 + R_disc[1, 0] * y1 + R_disc[2, 0] * y2
    l1 = R_disc[0, 1] * y0 + R_disc[1, 1] * y1 + R_disc[2, 1] * y2
    l2 = R_disc[0, 2] * y0 + R_disc[1, 2] * y1 + R_disc[2, 2] * y2
    radial = np.sqrt(l0 * l0 + l1 * l1) - radius
    axial = abs(l2) - half
    if radial > 0.0 or axial > 0.0:
        e0, e1 = max(radial, 0.0), max(axial, 0.0)
        return np.sqrt(e0 * e0 + e1 * e1)
    return max(radial, axial)


@njit(**JIT)
def point_disc_distance(p, p_disc, R_disc, radius, thickness):
    """Signed distance [m] of p from the solid disc (centre p_disc, frame R_disc with
    z the axis, radius and thickness [m]): negative inside, minus the depth."""
    return _disc_sd(p[0], p[1], p[2], p_disc, R_disc, radius, 0.5 * thickness)


@njit(**JIT)
def segment_disc_distance(a, b, p_disc, R_disc, radius, thickness):
    """(signed distance [m], t) between segment a-b and the solid disc: exact (the
    signed distance along the segment is convex in t; golden-section search)."""
    half = 0.5 * thickness
    d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    lo, hi = 0.0, 1.0
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1 = _disc_sd(a[0] + x1 * d0, a[1] + x1 * d1, a[2] + x1 * d2, p_disc, R_disc, radius, half)
    f2 = _disc_sd(a[0] + x2 * d0, a[1] + x2 * d1, a[2] + x2 * d2, p_disc, R_disc, radius, half)
    for _ in range(GOLDEN_ITERATIONS):
        left = f1 < f2  # the minimum lies in [lo, x2]: drop (x2, hi]
        if left:
            hi, x2, f2 = x2, x1, f1
            x = x1 = hi - g * (hi - lo)
        else:
            lo, x1, f1 = x1, x2, f2
            x = x2 = lo + g * (hi - lo)
        fx = _disc_sd(a[0] + x * d0, a[1] + x * d1, a[2] + x * d2, p_disc, R_disc, radius, half)
        if left:
            f1 = fx
        else:
            f2 = fx
    best, t = _disc_sd(a[0], a[1], a[2], p_disc, R_disc, radius, half), 0.0
    fb = _disc_sd(b[0], b[1], b[2], p_disc, R_disc, radius, half)
    if fb < best:
        best, t = fb, 1.0
    if f1 < best:
        best, t = f1, x1
    if f2 < best:
        best, t = f2, x2
    return best, t


@njit(**JIT)
def pair_clearance(i, j, a_world, b_world, radius, p_disc, R_disc, disc_radius, disc_thickness):
    """Clearance [m] between parts i and j (index C = the disc; at most one of them):
    surface distance, negative when they overlap."""
    C = radius.shape[0]
    if j == C:
        i, j = j, i
    if i == C:
        d, _ = segment_disc_distance(a_world[j], b_world[j], p_disc, R_disc, disc_radius,
                                     disc_thickness)
        return d - radius[j]
    d, _, _ = segment_segment_distance(a_world[i], b_world[i], a_world[j], b_world[j])
    return d - radius[i] - radius[j]


@njit(**JIT)
def pair_clearances_into(a_world, b_world, radius, pairs, p_disc, R_disc, disc_radius,
                         disc_thickness, out):
    """out (P,): the clearance [m] of every pair (P, 2) of part indices."""
    for k in range(pairs.shape[0]):
        out[k] = pair_clearance(pairs[k, 0], pairs[k, 1], a_world, b_world, radius, p_disc,
                                R_disc, disc_radius, disc_thickness)


@njit(**JIT)
def self_collision_clearance(a_world, b_world, radius, pairs, p_disc, R_disc, disc_radius,
                             disc_thickness):
    """(smallest clearance [m] over the pairs (P, 2), the row of that pair); the
    robot is free of self-collision when the clearance is positive.

    A disc pair whose lower bound (segment to disc centre, less the disc's
    bounding radius and the capsule's) cannot beat the smallest clearance so
    far skips the exact search: the result is the same, faster."""
    C = radius.shape[0]
    bound = np.sqrt(disc_radius * disc_radius + 0.25 * disc_thickness * disc_thickness)
    worst, row = _BIG, -1
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        if i == C or j == C:
            m = j if i == C else i
            _, d_centre = point_segment_closest(p_disc, a_world[m], b_world[m])
            if d_centre - bound - radius[m] >= worst:
                continue
        c = pair_clearance(i, j, a_world, b_world, radius, p_disc, R_disc, disc_radius,
                           disc_thickness)
        if c < worst:
            worst, row = c, k
    return worst, row


@njit(**JIT)
def ground_clearance(a_world, b_world, radius, ground_parts, p_disc, R_disc, disc_radius,
                     disc_thickness):
    """(lowest height [m] of the capsules ``ground_parts`` (G,) and the disc, the part
    index there (C = the disc)); negative when a part reaches below the floor z = 0.

    Capsule: ``min(a_z, b_z) - r``; disc: ``p_z - R sqrt(1 - n_z^2) - h/2 |n_z|``."""
    n_z = R_disc[2, 2]
    lowest = (p_disc[2] - disc_radius * np.sqrt(max(1.0 - n_z * n_z, 0.0))
              - 0.5 * disc_thickness * abs(n_z))
    part = radius.shape[0]
    for g in range(ground_parts.shape[0]):
        k = ground_parts[g]
        z = min(a_world[k, 2], b_world[k, 2]) - radius[k]
        if z < lowest:
            lowest, part = z, k
    return lowest, part


@njit(**JIT)
def point_capsules_clearance(p, a_world, b_world, radius):
    """Smallest distance [m] from point p to the surface of any capsule (negative
    inside one)."""
    worst = _BIG
    for k in range(radius.shape[0]):
        _, d = point_segment_closest(p, a_world[k], b_world[k])
        worst = min(worst, d - radius[k])
    return worst


@njit(**JIT)
def self_collision_clearance_capped(a_world, b_world, radius, pairs, p_disc, R_disc,
                                    disc_radius, disc_thickness, cap):
    """min(:func:`self_collision_clearance`, ``cap``) [m]: pairs whose cheap lower bound
    (capsules: the distance of their segments' midpoints less both half-lengths and
    radii; the disc: as there) reaches the smallest clearance so far - ``cap`` to
    begin with - are skipped, so a planner that only asks whether the clearance
    falls below a threshold under ``cap`` pays for the near pairs alone. The result
    does not depend on what is skipped: only pairs that cannot lower it are."""
    C = radius.shape[0]
    bound = np.sqrt(disc_radius * disc_radius + 0.25 * disc_thickness * disc_thickness)
    # each part once (one buffer: a few allocations cost as much as the work): columns
    # 0-2 its midpoint, 3 its extent about it (half-length and radius), 4 / 5 whether
    # it is on the pairs' first / second side, 6 whether it is far (below)
    part = np.zeros((C + 1, 7))
    for k in range(pairs.shape[0]):
        part[pairs[k, 0], 4] = 1.0
        part[pairs[k, 1], 5] = 1.0
    for i in range(C + 1):
        if part[i, 4] == 0.0 and part[i, 5] == 0.0:
            continue
        if i == C:
            part[i, 0], part[i, 1], part[i, 2] = p_disc[0], p_disc[1], p_disc[2]
            part[i, 3] = bound
        else:
            half = 0.0
            for r in range(3):
                part[i, r] = 0.5 * (a_world[i, r] + b_world[i, r])
                half += (b_world[i, r] - a_world[i, r]) ** 2
            part[i, 3] = 0.5 * np.sqrt(half) + radius[i]
    # one sphere around the parts on the pairs' first side (the paddle side, the
    # forearm): a part on the second side farther than the cap from it is skipped with
    # all its pairs
    c0, c1, c2, n_first = 0.0, 0.0, 0.0, 0
    for i in range(C + 1):
        if part[i, 4] != 0.0:
            c0, c1, c2, n_first = c0 + part[i, 0], c1 + part[i, 1], c2 + part[i, 2], n_first + 1
    c0, c1, c2 = c0 / n_first, c1 / n_first, c2 / n_first
    reach = 0.0
    for i in range(C + 1):
        if part[i, 4] != 0.0:
            reach = max(reach, np.sqrt((part[i, 0] - c0) ** 2 + (part[i, 1] - c1) ** 2
                                       + (part[i, 2] - c2) ** 2) + part[i, 3])
    for j in range(C):
        if part[j, 5] != 0.0:
            d_link = _point_segment_distance(c0, c1, c2, a_world[j], b_world[j])
            if d_link - radius[j] - reach >= cap:
                part[j, 6] = 1.0
    worst = cap
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        if part[j, 6] != 0.0:
            continue
        if i == C or j == C:
            m = j if i == C else i
            _, d_centre = point_segment_closest(p_disc, a_world[m], b_world[m])
            if d_centre - bound - radius[m] >= worst:
                continue
        else:
            gap = np.sqrt((part[i, 0] - part[j, 0]) ** 2 + (part[i, 1] - part[j, 1]) ** 2
                          + (part[i, 2] - part[j, 2]) ** 2)
            if gap - part[i, 3] - part[j, 3] >= worst:
                continue
        c = pair_clearance(i, j, a_world, b_world, radius, p_disc, R_disc, disc_radius,
                           disc_thickness)
        worst = min(worst, c)
    return worst


class BodyClearance:
    """The robot's clearance from itself at one configuration, compiled: the smallest
    of the paddle side's pairs and the forearm's (``cm.self_pairs``, ``cm.arm_pairs``)
    [m], capped at ``cap`` (farther counts as ``cap``). For a controller that checks
    each command (:class:`paddlecatch.control.catcher.Catcher`): the buffers are its
    own, so one instance serves one caller at a time.
    """

    def __init__(self, cm, cap: float = 0.05):
        self.cm, self.cap = cm, float(cap)
        self._args = cm.kernel_args()
        C = len(cm.names)
        self._work = new_collision_work()
        self._a, self._b = np.empty((C, 3)), np.empty((C, 3))
        self._R_disc, self._p_disc = np.empty((3, 3)), np.empty(3)

    def __call__(self, q: np.ndarray) -> float:
        """min(clearance at q (7,) [rad], cap) [m] (< 0: two parts overlap)."""
        cm, a, b = self.cm, self._a, self._b
        capsules_into(np.ascontiguousarray(q, dtype=float), *self._args, *self._work, a, b,
                      self._R_disc, self._p_disc)
        paddle = self_collision_clearance_capped(a, b, cm.radius, cm.self_pairs, self._p_disc,
                                                 self._R_disc, cm.disc_radius,
                                                 cm.disc_thickness, self.cap)
        arm = self_collision_clearance_capped(a, b, cm.radius, cm.arm_pairs, self._p_disc,
                                              self._R_disc, cm.disc_radius, cm.disc_thickness,
                                              self.cap)
        return min(paddle, arm)

    def lowest(self, q: np.ndarray) -> tuple[float, int]:
        """(lowest height [m] of the robot at q (7,) [rad] - its ground parts' capsules and
        the disc, < 0 below the floor - and that part's index, C = the disc)."""
        cm, a, b = self.cm, self._a, self._b
        capsules_into(np.ascontiguousarray(q, dtype=float), *self._args, *self._work, a, b,
                      self._R_disc, self._p_disc)
        z, part = ground_clearance(a, b, cm.radius, cm.ground_parts, self._p_disc, self._R_disc,
                                   cm.disc_radius, cm.disc_thickness)
        return float(z), int(part)
