"""The capsule collision model: containment, tightness, kinematics against
Pinocchio, compiled kernels against numpy, and Coal's meshes as the referee."""

import dataclasses

import coal
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from paddlecatch.ball.physics import Disc, closest_point_on_disc
from paddlecatch.robot import collision_kernels as CK
from paddlecatch.robot import collision_table
from paddlecatch.robot.capsule_fit import (
    Capsule,
    box_capsule,
    box_corners,
    capsule_surface_points,
    clip_hull,
    distance_to_hull,
    fit_capsule,
    point_segment_distances,
)
from paddlecatch.robot.collision import (
    ARM_LINKS,
    BASE_LINKS,
    DISC_NAME,
    FOREARM_LINKS,
    PADDLE_SIDE,
    CollisionModel,
    arm_clearances,
    capsules_world,
    disc_world,
    ground_clearances,
    self_clearances,
)
from paddlecatch.robot.collision_fit import SPLIT_PARTS, collision_geometry, fit_table, link_points
from paddlecatch.robot.limits import FRANKA_PANDA_LIMITS, READY_POSE
from paddlecatch.robot.model import RobotModel
from paddlecatch.robot.paddle import PaddleGeometry
from paddlecatch.robot.proximity import (
    point_disc_distance,
    point_segment_closest,
    segment_disc_distance,
    segment_segment_distance,
)

PADDLE_UP = np.array([0.992, 0.231, -0.244, -1.867, -1.102, 0.968, 1.433])
FOLDED = np.array([0.0, -np.pi / 4, 0.0, -3.0, 0.0, 0.0, np.pi / 4])  # elbow shut, wrist folded
BELOW_FLOOR = np.array([0.0, 1.4, 0.0, -0.5, 0.0, np.pi / 2, np.pi / 4])  # reaching down, forward

# Measured (collision_table of example-robot-data 6.0.0): capsule volume / hull volume
# and the largest distance [m] from the capsule's surface to the hull, with headroom.
TIGHTNESS = {  # name: (volume ratio bound, surface-to-hull bound [m])  measured
    "panda_link0": (2.40, 0.091),        # 2.359, 89.2 mm (flat base: the cap pokes below)
    "panda_link1": (1.58, 0.026),        # 1.542, 23.8 mm
    "panda_link2": (1.58, 0.026),        # 1.539, 23.8 mm
    "panda_link3": (1.42, 0.030),        # 1.389, 28.0 mm
    "panda_link4": (1.42, 0.030),        # 1.378, 28.3 mm
    "panda_link5": (1.46, 0.051),        # 1.423, 49.2 mm
    "panda_link6": (2.06, 0.041),        # 2.025, 39.4 mm
    "panda_link7": (2.09, 0.030),        # 2.052, 27.9 mm
    "panda_hand_base": (1.82, 0.020),    # 1.789, 18.0 mm
    "panda_hand_palm": (1.86, 0.018),    # 1.821, 15.6 mm
    "panda_leftfinger": (2.35, 0.013),   # 2.310, 11.3 mm
    "panda_rightfinger": (2.35, 0.013),  # 2.310, 11.3 mm
    "paddle_handle": (2.14, 0.0165),     # 2.105, 15.5 mm (the caps beyond the end faces)
}


@pytest.fixture(scope="module")
def robot():
    return RobotModel()


@pytest.fixture(scope="module")
def cm(robot):
    return CollisionModel.from_robot(robot)


@pytest.fixture(scope="module")
def geom(robot):
    return collision_geometry(robot)


def _random_q(rng, n, shrink=1.0):
    lo, hi = FRANKA_PANDA_LIMITS.q_min, FRANKA_PANDA_LIMITS.q_max
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * shrink
    return mid + rng.uniform(-1.0, 1.0, size=(n, 7)) * half


def _capsules_of_object(name):
    """Capsule names that together contain geometry object ``name``."""
    link = name.rsplit("_", 1)[0]
    return list(SPLIT_PARTS.get(link, (link,)))


def _points_in_joint(obj):
    g = obj.geometry
    if hasattr(g, "vertices"):
        pts = np.asarray(g.vertices())
    else:
        pts = box_corners(np.asarray(g.halfSide))
    return pts @ obj.placement.rotation.T + obj.placement.translation


def _kernel_state(cm, q):
    C = len(cm.names)
    out = (np.empty((C, 3)), np.empty((C, 3)), np.empty((3, 3)), np.empty(3))
    R_joint, p_joint = CK.new_collision_work()
    CK.capsules_into(q, *cm.kernel_args(), R_joint, p_joint, *out)
    return out


# --- the model ----------------------------------------------------------------

def test_model_layout(cm):
    assert cm.names[:8] == tuple(f"panda_link{i}" for i in range(8))
    assert set(PADDLE_SIDE) - {DISC_NAME} <= set(cm.names)
    C = len(cm.names)
    assert cm.frame.dtype == np.int64 and cm.frame.shape == (C,)
    assert np.array_equal(cm.frame[:8], np.arange(8)) and np.all(cm.frame[8:] == 7)
    assert cm.a_local.shape == cm.b_local.shape == (C, 3) and np.all(cm.radius > 0.01)
    for array in (cm.frame, cm.a_local, cm.b_local, cm.radius, cm.self_pairs, cm.arm_pairs,
                  cm.ground_parts,
                  cm.R_frame7_disc, cm.p_frame7_disc):
        assert not array.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        cm.disc_radius = 1.0
    assert CollisionModel.from_robot(RobotModel()) is cm  # cached per paddle


def test_pairs_and_ground_parts(cm):
    names = cm.pair_names()
    assert len(names) == len(PADDLE_SIDE) * len(ARM_LINKS) == len(cm.self_pairs)
    assert {n for n, _ in names} == set(PADDLE_SIDE) and {n for _, n in names} == set(ARM_LINKS)
    assert not any(n in ("panda_link6", "panda_link7") for pair in names for n in pair)
    arm = cm.arm_pair_names()
    assert len(arm) == len(FOREARM_LINKS) * len(BASE_LINKS) == len(cm.arm_pairs)
    assert set(arm) == {(f, b) for f in FOREARM_LINKS for b in BASE_LINKS}
    assert cm.arm_pairs.dtype == np.int64 and cm.arm_pairs.max() < cm.disc_index
    assert cm.self_pairs.dtype == np.int64 and cm.self_pairs.max() == cm.disc_index
    assert [cm.names[k] for k in cm.ground_parts] == list(cm.names[1:])
    with pytest.raises(KeyError, match="valid: panda_link0"):
        cm.index("panda_link9")


def test_disc_is_the_paddle_cylinder(robot, cm, geom):
    frame = robot.pin_model.frames[robot.tip_frame_id]
    assert np.allclose(cm.R_frame7_disc, frame.placement.rotation, atol=1e-15)
    assert np.allclose(cm.p_frame7_disc, frame.placement.translation, atol=1e-15)
    disc = geom.geometryObjects[geom.getGeometryId("paddle_tip_0")].geometry
    assert cm.disc_radius == pytest.approx(disc.radius, abs=1e-15) == robot.paddle.radius
    assert cm.disc_thickness == pytest.approx(2 * disc.halfLength, abs=1e-15)


def test_with_margin(cm):
    grown = cm.with_margin(0.01)
    assert np.allclose(grown.radius - cm.radius, 0.01, atol=1e-15)
    assert grown.disc_radius == cm.disc_radius
    c0, c1 = self_clearances(cm, READY_POSE[None]), self_clearances(grown, READY_POSE[None])
    disc = cm.self_pairs[:, 0] == cm.disc_index
    assert np.allclose((c0 - c1)[0], np.where(disc, 0.01, 0.02), atol=1e-12)


# --- fitting: containment, tightness, the table --------------------------------

@pytest.mark.parametrize("paddle", [PaddleGeometry(), PaddleGeometry(
    radius=0.12, handle_thickness=0.03, handle_length=0.12, handle_width=0.04)])
def test_every_vertex_and_corner_inside(paddle):
    """Every mesh vertex / box corner, in its joint frame, lies in its capsule
    (for the split hand: in the union; each half of its hull: next test), for
    the default paddle and one with a thicker handle (the fingers open wider)."""
    robot = RobotModel(paddle=paddle)
    cm, geom = CollisionModel.from_robot(robot), collision_geometry(robot)
    for obj in geom.geometryObjects:
        if obj.name == "paddle_tip_0":
            continue
        pts = _points_in_joint(obj)
        ks = [cm.index(n) for n in _capsules_of_object(obj.name)]
        assert all(cm.frame[k] == obj.parentJoint for k in ks)
        dist = np.min([point_segment_distances(pts, cm.a_local[k], cm.b_local[k]) - cm.radius[k]
                       for k in ks], axis=0)
        assert dist.max() <= 1e-12, obj.name


def test_split_halves_cover_the_hull(robot, geom, cm):
    for link, names in SPLIT_PARTS.items():
        pts = link_points(robot, geom, link)
        normal, offset = collision_table.SPLITS[link]
        halves = clip_hull(pts, np.array(normal), offset)
        total = sum(ConvexHull(h).volume for h in halves)
        assert total == pytest.approx(ConvexHull(pts).volume, rel=1e-9)
        for name, half in zip(names, halves):
            row = [r for r in collision_table.CAPSULES if r[0] == name][0]
            d = point_segment_distances(half, np.array(row[2]), np.array(row[3]))
            assert d.max() <= row[4] + 1e-12


def _table_points(robot, geom, name, link):
    pts = link_points(robot, geom, link)
    if link in collision_table.SPLITS:
        normal, offset = collision_table.SPLITS[link]
        return clip_hull(pts, np.array(normal), offset)[SPLIT_PARTS[link].index(name)]
    return pts


def test_tightness(robot, geom, cm):
    """Volume over hull volume and the largest surface-to-hull distance, per capsule."""
    rows = [(n, lk, np.array(a), np.array(b), r) for n, lk, a, b, r in collision_table.CAPSULES]
    p = robot.paddle
    half = np.array([p.handle_width, p.handle_thickness, p.handle_length]) / 2
    handle = box_capsule(half)
    rows.append(("paddle_handle", None, handle.a_F, handle.b_F, handle.radius))
    assert {r[0] for r in rows} == set(cm.names) == set(TIGHTNESS)
    for name, link, a, b, r in rows:
        pts = box_corners(half) if link is None else _table_points(robot, geom, name, link)
        cap = Capsule(a, b, r)
        ratio = cap.volume / ConvexHull(pts).volume
        gap = distance_to_hull(capsule_surface_points(cap), pts).max()
        ratio_max, gap_max = TIGHTNESS[name]
        assert 1.0 < ratio <= ratio_max, (name, ratio)
        assert gap <= gap_max, (name, gap)


def test_table_is_current(robot):
    """Refitting the meshes (with the table's split planes) reproduces the table to 1 mm."""
    entries, planes = fit_table(robot, splits=collision_table.SPLITS)
    assert planes == collision_table.SPLITS
    assert [e.name for e in entries] == [row[0] for row in collision_table.CAPSULES]
    for e, (name, link, a, b, r) in zip(entries, collision_table.CAPSULES):
        assert e.link == link
        ends = np.array([e.a_link, e.b_link])
        error = min(np.abs(ends - [a, b]).max(), np.abs(ends - [b, a]).max())  # either way round
        assert error <= 1e-3, name
        assert e.radius == pytest.approx(r, abs=1e-3), name


def test_fit_recovers_a_capsule_and_a_sphere():
    rng = np.random.default_rng(3)
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    truth = Capsule(np.array([0.1, -0.2, 0.05]), np.array([0.1, -0.2, 0.05]) + R[:, 0] * 0.3, 0.07)
    cap = fit_capsule(capsule_surface_points(truth))
    assert cap.radius == pytest.approx(0.07, abs=5e-4)
    assert np.linalg.norm(cap.b_F - cap.a_F) == pytest.approx(0.3, abs=2e-3)
    sphere = rng.normal(size=(400, 3))
    sphere = 0.05 * sphere / np.linalg.norm(sphere, axis=1, keepdims=True)
    ball = fit_capsule(sphere)
    assert ball.radius == pytest.approx(0.05, abs=5e-4)
    assert np.linalg.norm(ball.b_F - ball.a_F) <= 2e-3


def test_box_capsule_is_the_optimum():
    half = np.array([0.015, 0.01, 0.045])
    closed, fitted = box_capsule(half), fit_capsule(box_corners(half))
    assert closed.volume <= fitted.volume * (1 + 1e-6)
    assert point_segment_distances(box_corners(half), closed.a_F, closed.b_F).max() <= closed.radius


# --- kinematics ---------------------------------------------------------------

def test_capsules_match_pinocchio(robot, cm, geom):
    model = robot.pin_model
    data, gdata = model.createData(), pin.GeometryData(geom)
    q = _random_q(np.random.default_rng(11), 12)
    a, b = capsules_world(cm, q)
    R_disc, p_disc = disc_world(cm, q)
    ids = {o.name: i for i, o in enumerate(geom.geometryObjects)}
    for n in range(len(q)):
        pin.updateGeometryPlacements(model, data, geom, gdata, q[n])
        for k, name in enumerate(cm.names):
            gid = ids[f"{'panda_hand' if name.startswith('panda_hand') else name}_0"]
            M_joint_obj = geom.geometryObjects[gid].placement
            for local, world in ((cm.a_local[k], a[n, k]), (cm.b_local[k], b[n, k])):
                in_obj = M_joint_obj.actInv(local)
                assert np.allclose(gdata.oMg[gid].act(in_obj), world, atol=1e-9)
        disc = gdata.oMg[ids["paddle_tip_0"]]
        assert np.allclose(disc.rotation, R_disc[n], atol=1e-9)
        assert np.allclose(disc.translation, p_disc[n], atol=1e-9)


def test_kernels_match_numpy(cm):
    q = _random_q(np.random.default_rng(12), 25)
    a, b = capsules_world(cm, q)
    R_disc, p_disc = disc_world(cm, q)
    clear = self_clearances(cm, q)
    ground = ground_clearances(cm, q)
    out = np.empty(len(cm.self_pairs))
    for n in range(len(q)):
        ak, bk, Rk, pk = _kernel_state(cm, q[n])
        assert np.allclose(ak, a[n], atol=1e-12) and np.allclose(bk, b[n], atol=1e-12)
        assert np.allclose(Rk, R_disc[n], atol=1e-12) and np.allclose(pk, p_disc[n], atol=1e-12)
        args = (ak, bk, cm.radius, cm.self_pairs, pk, Rk, cm.disc_radius, cm.disc_thickness)
        CK.pair_clearances_into(*args, out)
        assert np.allclose(out, clear[n], atol=1e-9)
        worst, row = CK.self_collision_clearance(*args)
        assert worst == pytest.approx(clear[n].min(), abs=1e-9) and row == np.argmin(out)
        z, part = CK.ground_clearance(ak, bk, cm.radius, cm.ground_parts, pk, Rk,
                                      cm.disc_radius, cm.disc_thickness)
        assert z == pytest.approx(ground[n].min(), abs=1e-9)
        parts = [*cm.ground_parts, cm.disc_index]
        assert part == parts[int(np.argmin(ground[n]))]


def test_capped_clearance_is_the_exact_minimum_under_the_cap(cm):
    """The planner's culled clearance equals min(cap, every pair's clearance) for the
    paddle side's and the forearm's pairs, on random configurations (many of them
    in collision or near it) and caps from 0 to beyond every gap: what it skips
    never lowers the minimum."""
    rng = np.random.default_rng(5)
    q = np.concatenate([_random_q(rng, 150), _random_q(rng, 150, shrink=0.3)])
    out_self, out_arm = np.empty(len(cm.self_pairs)), np.empty(len(cm.arm_pairs))
    below = 0
    for n in range(len(q)):
        ak, bk, Rk, pk = _kernel_state(cm, q[n])
        for pairs, out in ((cm.self_pairs, out_self), (cm.arm_pairs, out_arm)):
            args = (ak, bk, cm.radius, pairs, pk, Rk, cm.disc_radius, cm.disc_thickness)
            CK.pair_clearances_into(*args, out)
            for cap in (0.0, 0.01, 0.05, 0.3, 10.0):
                assert CK.self_collision_clearance_capped(*args, cap) == min(cap, out.min())
            below += out.min() < 0.05
    assert 50 < below < 2 * len(q)  # near pairs were there to find, and far ones to skip


# --- distance primitives -------------------------------------------------------

def _segment_cases(rng):
    cases = [rng.normal(size=(4, 3)) * 0.2 for _ in range(30)]
    d = rng.normal(size=3)
    base = rng.normal(size=3)
    cases.append(np.array([base, base + d, base + [0.05, 0, 0], base + [0.05, 0, 0] + 0.5 * d]))
    cases.append(np.array([base, base + d, base + 1.5 * d, base + 2.5 * d]))  # collinear apart
    cases.append(np.array([base, base + d, base + 0.3 * d, base + 0.6 * d]))  # collinear overlap
    cases.append(np.array([base, base + d, base - 0.3 * d + [0, 0.1, 0], base - d]))  # antiparallel
    cases.append(np.array([base, base, base + [0.1, 0.2, 0], base + d]))  # a point and a segment
    cases.append(np.array([base, base + d, base + [0.3, 0, 0], base + [0.3, 0, 0]]))
    cases.append(np.array([base, base, base + [0.3, 0, 0], base + [0.3, 0, 0]]))  # two points
    return cases


def test_segment_segment_distance_vs_dense_sampling():
    rng = np.random.default_rng(5)
    u = np.linspace(0.0, 1.0, 401)
    for a0, b0, a1, b1 in _segment_cases(rng):
        p0 = a0 + u[:, None] * (b0 - a0)
        p1 = a1 + u[:, None] * (b1 - a1)
        brute = np.min(np.linalg.norm(p0[:, None] - p1[None], axis=-1))
        spacing = (np.linalg.norm(b0 - a0) + np.linalg.norm(b1 - a1)) / 800  # half a step each
        d, s, t = segment_segment_distance(a0, b0, a1, b1)
        dk, sk, tk = CK.segment_segment_distance(a0, b0, a1, b1)
        assert d <= brute + 1e-12 and brute <= d + spacing
        assert dk == pytest.approx(float(d), abs=1e-12)
        gap = np.linalg.norm(a0 + sk * (b0 - a0) - a1 - tk * (b1 - a1))
        assert gap == pytest.approx(dk, abs=1e-12) and 0.0 <= sk <= 1.0 and 0.0 <= tk <= 1.0


def test_point_segment_closest_vs_dense_sampling():
    rng = np.random.default_rng(6)
    u = np.linspace(0.0, 1.0, 20001)
    for _ in range(20):
        p, a, b = rng.normal(size=(3, 3))
        brute = np.linalg.norm(a + u[:, None] * (b - a) - p, axis=1)
        t, d = point_segment_closest(p, a, b)
        tk, dk = CK.point_segment_closest(p, a, b)
        assert d == pytest.approx(brute.min(), abs=1e-8)
        assert dk == pytest.approx(float(d), abs=1e-12)
        assert tk == pytest.approx(float(t), abs=1e-12)
        assert abs(t - u[np.argmin(brute)]) <= 1e-3


def _disc(rng, radius=0.09, thickness=0.015):
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    zero = np.zeros(3)
    return Disc(rng.normal(size=3) * 0.1, R, zero, zero, radius, thickness, 0.7, 0.0)


def test_point_disc_distance():
    rng = np.random.default_rng(7)
    for _ in range(10):
        disc = _disc(rng)
        for p in disc.p_world + rng.normal(size=(30, 3)) * 0.08:
            d = point_disc_distance(p, disc)
            dk = CK.point_disc_distance(p, disc.p_world, disc.R_world, disc.radius, disc.thickness)
            assert dk == pytest.approx(d, abs=1e-12)
            ref = closest_point_on_disc(p, disc)[2]
            assert (d == pytest.approx(ref, abs=1e-12)) if ref >= 0 else (ref <= d <= 0.0)


def test_segment_disc_distance_vs_sampling_and_coal():
    rng = np.random.default_rng(8)
    u = np.linspace(0.0, 1.0, 1001)
    for _ in range(30):
        disc = _disc(rng)
        a, b = disc.p_world + rng.normal(size=(2, 3)) * 0.12
        d, t = segment_disc_distance(a, b, disc.p_world, disc.R_world, disc.radius, disc.thickness)
        dk, tk = CK.segment_disc_distance(a, b, disc.p_world, disc.R_world, disc.radius,
                                          disc.thickness)
        assert dk == pytest.approx(float(d), abs=1e-9)
        brute = min(point_disc_distance(a + s * (b - a), disc) for s in u)
        assert d <= brute + 1e-12 and brute <= d + np.linalg.norm(b - a) / 2000
        if d > 1e-4:  # Coal: a capsule of radius 1 mm around the segment against the cylinder
            R_seg = _frame_with_z((b - a) / np.linalg.norm(b - a))
            res = coal.DistanceResult()
            coal.distance(coal.Capsule(1e-3, float(np.linalg.norm(b - a))),
                          coal.Transform3s(R_seg, 0.5 * (a + b)),
                          coal.Cylinder(disc.radius, disc.thickness),
                          coal.Transform3s(disc.R_world, disc.p_world),
                          coal.DistanceRequest(), res)
            assert res.min_distance == pytest.approx(d - 1e-3, abs=1e-6)


def _frame_with_z(z):
    """A rotation whose third column is the unit vector z."""
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


# --- against Coal's meshes and the named poses ---------------------------------

def _coal_pairs(cm, geom):
    """Geometry pairs (paddle-side object, arm-link object) with their capsule pairs."""
    paddle = [o.name for o in geom.geometryObjects
              if o.name.startswith(("panda_hand", "panda_leftfinger", "panda_rightfinger",
                                    "paddle_"))]
    arm = [f"{n}_0" for n in ARM_LINKS]
    gmodel = geom.copy()
    gmodel.removeAllCollisionPairs()
    capsule_pairs = []
    for p in paddle:
        caps = ([cm.disc_index] if p == "paddle_tip_0"
                else [cm.index(n) for n in _capsules_of_object(p)])
        for a in arm:
            gmodel.addCollisionPair(pin.CollisionPair(geom.getGeometryId(p), geom.getGeometryId(a)))
            capsule_pairs.append([k for k, (i, j) in enumerate(cm.self_pairs)
                                  if i in caps and j == cm.index(a[:-2])])
    return gmodel, capsule_pairs


def test_capsules_collide_whenever_the_meshes_do(robot, cm, geom):
    """Containment means capsule clearance <= mesh distance for every pair apart,
    and a Coal collision is always a capsule collision. Random configurations, half of them with
    the elbow shut and the wrist folded so that collisions happen."""
    rng = np.random.default_rng(13)
    q = _random_q(rng, 160)
    q[::2, 3] = rng.uniform(-3.07, -2.4, size=80)
    q[::2, 5] = rng.uniform(-0.02, 0.6, size=80)
    clear = self_clearances(cm, q)
    gmodel, capsule_pairs = _coal_pairs(cm, geom)
    model, data, gdata = robot.pin_model, robot.pin_model.createData(), pin.GeometryData(gmodel)
    collisions = near = 0
    for n in range(len(q)):
        pin.computeDistances(model, data, gmodel, gdata, q[n])
        for rows, result in zip(capsule_pairs, gdata.distanceResults):
            capsule = clear[n, rows].min()
            assert capsule <= max(result.min_distance, 0.0) + 1e-6
            collisions += result.min_distance <= 0.0
            near += 0.0 < result.min_distance < 0.02
    assert collisions >= 20 and near >= 20  # the test saw real mesh collisions and near misses


def test_forearm_capsules_collide_whenever_its_meshes_do(robot, cm, geom):
    """The forearm-base pairs (link5..7 against link0..2): capsule clearance <= Coal's
    mesh distance, on configurations drawn where the forearm folds onto the base
    (the near ones among 20,000 uniform draws), so real mesh collisions happen."""
    rng = np.random.default_rng(21)
    q = _random_q(rng, 20000)
    clear = arm_clearances(cm, q)
    q, clear = q[clear.min(axis=1) < 0.02][:120], clear[clear.min(axis=1) < 0.02][:120]
    assert len(q) == 120
    gmodel = geom.copy()
    gmodel.removeAllCollisionPairs()
    for i, j in cm.arm_pairs:
        gmodel.addCollisionPair(pin.CollisionPair(geom.getGeometryId(f"{cm.names[i]}_0"),
                                                  geom.getGeometryId(f"{cm.names[j]}_0")))
    model, data, gdata = robot.pin_model, robot.pin_model.createData(), pin.GeometryData(gmodel)
    collisions = 0
    for n in range(len(q)):
        pin.computeDistances(model, data, gmodel, gdata, q[n])
        for k, result in enumerate(gdata.distanceResults):
            assert clear[n, k] <= max(result.min_distance, 0.0) + 1e-6
            collisions += result.min_distance <= 0.0
    assert collisions >= 20  # the forearm's meshes really met the base links'


def test_capsules_contain_mujocos_hulls(cm):
    """MuJoCo collides the meshes' convex hulls: a capsule clearance is never above
    MuJoCo's hull distance (so a MuJoCo contact is always a capsule collision)."""
    mujoco = pytest.importorskip("mujoco")
    from paddlecatch.viz.mujoco_scene import mujoco_urdf

    model = mujoco.MjModel.from_xml_string(mujoco_urdf(RobotModel().paddle))
    data = mujoco.MjData(model)
    body = [model.body(model.geom_bodyid[g]).name for g in range(model.ngeom)]
    paddle = [g for g in range(model.ngeom) if body[g] not in (*ARM_LINKS, "panda_link6",
                                                               "panda_link7")]
    arm = [body.index(n) for n in ARM_LINKS]
    rows = {}
    for g in paddle:
        caps = ([cm.disc_index] if body[g] == "paddle_tip"
                else [cm.index(n) for n in _capsules_of_object(body[g] + "_0")])
        for h in arm:
            rows[g, h] = [k for k, (i, j) in enumerate(cm.self_pairs)
                          if i in caps and j == cm.index(body[h])]
    rng = np.random.default_rng(15)
    q = _random_q(rng, 60)
    q[::2, 3] = rng.uniform(-3.07, -2.4, size=30)
    q[::2, 5] = rng.uniform(-0.02, 0.6, size=30)
    clear = self_clearances(cm, q)
    contacts, fromto = 0, np.zeros(6)
    for n in range(len(q)):
        data.qpos[:] = q[n]
        mujoco.mj_kinematics(model, data)
        for (g, h), k in rows.items():
            d = mujoco.mj_geomDistance(model, data, g, h, 10.0, fromto)
            # distance when apart; when they touch, a capsule collision (a union of
            # capsules - the hand - may be penetrated deeper than either capsule)
            assert clear[n, k].min() <= max(d, 0.0) + 1e-6
            contacts += d <= 0.0
    assert contacts >= 10


def test_named_poses_are_free(cm):
    for q in (READY_POSE, PADDLE_UP):
        assert self_clearances(cm, q[None]).min() > 0.03  # measured 41.6 and 57.8 mm
        assert arm_clearances(cm, q[None]).min() > 0.09  # the forearm: 105 mm (ready)
        worst, _ = CK.self_collision_clearance(*_clearance_args(cm, q))
        assert worst > 0.03


def _clearance_args(cm, q):
    a, b, R, p = _kernel_state(cm, q)
    return a, b, cm.radius, cm.self_pairs, p, R, cm.disc_radius, cm.disc_thickness


def test_folded_pose_collides(robot, cm, geom):
    worst, row = CK.self_collision_clearance(*_clearance_args(cm, FOLDED))
    assert worst < -0.05  # measured -71.7 mm: the disc in link3
    assert cm.pair_names()[row] == (DISC_NAME, "panda_link3")
    gmodel, _ = _coal_pairs(cm, geom)
    gdata = pin.GeometryData(gmodel)
    model = robot.pin_model
    pin.computeCollisions(model, model.createData(), gmodel, gdata, FOLDED, False)
    assert any(r.isCollision() for r in gdata.collisionResults)  # the meshes collide too


def test_forearm_folded_onto_the_base_collides(robot, cm, geom):
    """Leaning forward with the elbow shut: link6's capsule in link0's, and the meshes too."""
    q = np.array([0.0, 1.5, 0.0, -3.0, 0.0, np.pi / 2, np.pi / 4])
    clear = arm_clearances(cm, q[None])[0]
    assert clear.min() < -0.05  # measured -107 mm
    assert cm.arm_pair_names()[int(clear.argmin())] == ("panda_link6", "panda_link0")
    gmodel = geom.copy()
    gmodel.removeAllCollisionPairs()
    gmodel.addCollisionPair(pin.CollisionPair(geom.getGeometryId("panda_link6_0"),
                                              geom.getGeometryId("panda_link0_0")))
    gdata = pin.GeometryData(gmodel)
    model = robot.pin_model
    pin.computeCollisions(model, model.createData(), gmodel, gdata, q, False)
    assert gdata.collisionResults[0].isCollision()


def test_ground_clearance(robot, cm, geom):
    ready = ground_clearances(cm, READY_POSE[None])[0]
    assert ready.min() > 0.1  # measured 117 mm (link1)
    z, part = CK.ground_clearance(*_ground_args(cm, BELOW_FLOOR))
    assert z < -0.15 and cm.part_names[part] == DISC_NAME  # measured -206 mm, the disc rim
    # containment: no mesh vertex of a ground part is lower than its capsule's lowest point
    model, data = robot.pin_model, robot.pin_model.createData()
    q = _random_q(np.random.default_rng(14), 10)
    lows = ground_clearances(cm, q)
    for n in range(len(q)):
        pin.forwardKinematics(model, data, q[n])
        for obj in geom.geometryObjects:
            if obj.name.startswith(("panda_link0", "paddle_tip")):
                continue
            M_world_joint = data.oMi[obj.parentJoint]
            pts = _points_in_joint(obj) @ M_world_joint.rotation.T + M_world_joint.translation
            z_mesh = pts[:, 2]
            ks = [cm.index(c) for c in _capsules_of_object(obj.name)]
            low = min(lows[n, list(cm.ground_parts).index(k)] for k in ks)
            assert low <= z_mesh.min() + 1e-12
        rim = _disc_rim_z(cm, q[n])
        assert lows[n, -1] == pytest.approx(rim, abs=1e-6)


def _ground_args(cm, q):
    a, b, R, p = _kernel_state(cm, q)
    return a, b, cm.radius, cm.ground_parts, p, R, cm.disc_radius, cm.disc_thickness


def _disc_rim_z(cm, q):
    """Lowest z [m] of the disc by sampling its two rim circles."""
    R, p = disc_world(cm, q[None])
    phi = np.linspace(0.0, 2 * np.pi, 20001)
    ring = cm.disc_radius * (np.cos(phi)[:, None] * R[0][:, 0] + np.sin(phi)[:, None] * R[0][:, 1])
    h = 0.5 * cm.disc_thickness * R[0][:, 2]
    return min((p[0] + ring + h)[:, 2].min(), (p[0] + ring - h)[:, 2].min())
