"""The robot's collision geometry as capsules, plus the exact paddle disc.

Every part of the robot except the paddle disc is a capsule (segment a-b and
radius, in the frame of the joint that moves it) fitted to its collision mesh
or boxes by :mod:`paddlecatch.robot.capsule_fit`: the smallest capsule (by
volume) that contains every vertex - hence the mesh's convex hull, what MuJoCo
collides with, and the mesh itself, what Coal collides with. The hand is two
capsules, one each side of a plane, which together contain its hull. The
fitted numbers live in the generated :mod:`paddlecatch.robot.collision_table`;
the handle's capsule follows from its box in closed form; the disc is the exact
cylinder of :class:`PaddleGeometry`.

Parts are indexed 0..C-1 (capsules, order of :attr:`CollisionModel.names`); C
is the disc. Joint frame 0 is the world (the robot base), frame i the frame
of joint i (Pinocchio ``data.oMi[i]``).

Self-collision pairs: the paddle side against the arm (``self_pairs``,
:data:`PADDLE_SIDE` x :data:`ARM_LINKS`: the hand, fingers, handle and disc
against panda_link0..5), and the forearm against the base links
(``arm_pairs``, :data:`FOREARM_LINKS` x :data:`BASE_LINKS`: panda_link5..7
against panda_link0..2; kept apart because the planner asks a clearance of the
fast paddle side, only no overlap of the arm's capsules). Excluded, and why:

* link7 - the paddle side: one rigid body with the hand (touching by construction).
* link6 - the paddle side: adjacent in the chain (joint 7 joins them), so their
  relative pose depends on q7 alone and the clearance cannot change much:
  measured over q7's whole range, the capsules stay 12.0-15.6 mm apart
  (hand base), 47 mm (palm), 87 mm (fingers), 110 mm (handle), 210 mm (disc),
  and Coal's meshes 29.7 mm (hand) and more. The pairs can never collide, and
  with a safety margin above 6 mm (``with_margin``) link6-hand would be a
  permanent false alarm.
* the other arm - arm pairs (link i - link j, j >= i + 2, not in the lists
  above): their capsules cannot meet anywhere in the joint range (measured over
  20,000 uniform configurations: link0-4 33 mm, link2-4 41 mm, link3-5 19 mm
  and more, closest), except link5 - link7, whose capsules overlap in 31 % of
  the range (the wrist folds them together by construction, joined by link6)
  while their meshes are apart: a permanent false alarm.
* the forearm (link5..7) against link0..2 is checked: there the capsules
  overlap in 0.2-2 % of the range (link5 in link2 by up to 57 mm), and MuJoCo's
  meshes with them (an elbow folded onto the shoulder).

No pair overlaps at the ready pose (smallest clearance 41.6 mm, hand base -
link5; the forearm 105 mm from the base links, link2 - link5 131 mm);
``tests/test_collision.py`` measures it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np

from paddlecatch.robot import collision_table
from paddlecatch.robot.capsule_fit import box_capsule
from paddlecatch.robot.limits import read_only as _ro
from paddlecatch.robot.model import RobotModel
from paddlecatch.robot.paddle import PaddleGeometry
from paddlecatch.robot.proximity import (
    disc_lowest_z,
    segment_disc_distance,
    segment_segment_distance,
)
from paddlecatch.robot.urdf import TIP_FRAME

DISC_NAME = "paddle_disc"
HANDLE_NAME = "paddle_handle"
#: Parts on the paddle side of the self-collision pairs (the disc included).
PADDLE_SIDE: tuple[str, ...] = ("panda_hand_base", "panda_hand_palm", "panda_leftfinger",
                                "panda_rightfinger", HANDLE_NAME, DISC_NAME)
#: Arm links checked against the paddle side (see the module docstring for link6, link7).
ARM_LINKS: tuple[str, ...] = tuple(f"panda_link{i}" for i in range(6))
#: The forearm's links, checked against :data:`BASE_LINKS` (see the module docstring).
FOREARM_LINKS: tuple[str, ...] = tuple(f"panda_link{i}" for i in (5, 6, 7))
#: The links near the base the forearm can fold onto.
BASE_LINKS: tuple[str, ...] = tuple(f"panda_link{i}" for i in (0, 1, 2))
#: The capsule that stands on the floor, so not in the ground check.
FLOOR_LINK = "panda_link0"


@dataclass(frozen=True)
class CollisionModel:
    """Capsules of the robot and the paddle disc, with the pairs to check.

    Attributes:
        names: (C,) capsule names.
        frame: (C,) int64 joint frame of each capsule (0 = world, i = joint i).
        a_local, b_local: (C, 3) segment endpoints in their joint frames [m].
        radius: (C,) capsule radii [m].
        R_frame7_disc: (3, 3) disc frame in joint frame 7 (z the disc axis, the
            front face's normal; the tip frame ``paddle_tip``).
        p_frame7_disc: (3,) disc centre in joint frame 7 [m].
        disc_radius, disc_thickness: [m].
        self_pairs: (P, 2) int64 part indices (index C = the disc): the paddle
            side against the arm, paddle side first.
        arm_pairs: (A, 2) int64 capsule indices: the forearm against the base
            links, forearm first.
        ground_parts: (G,) int64 capsules that must stay above z = 0 (all but
            link0); the disc is always checked too.
        R_parent_joint, p_parent_joint: (7, 3, 3), (7, 3) the chain's joint
            placements at q = 0 [m] (as in :class:`BatchKinematics`).
    """

    names: tuple[str, ...]
    frame: np.ndarray
    a_local: np.ndarray
    b_local: np.ndarray
    radius: np.ndarray
    R_frame7_disc: np.ndarray
    p_frame7_disc: np.ndarray
    disc_radius: float
    disc_thickness: float
    self_pairs: np.ndarray
    arm_pairs: np.ndarray
    ground_parts: np.ndarray
    R_parent_joint: np.ndarray
    p_parent_joint: np.ndarray

    @classmethod
    def from_robot(cls, robot: RobotModel) -> CollisionModel:
        """The model of ``robot`` (cached per paddle geometry; reads the table, no fit)."""
        return _from_paddle(robot.paddle)

    @property
    def disc_index(self) -> int:
        """Part index of the disc (C)."""
        return len(self.names)

    @property
    def part_names(self) -> tuple[str, ...]:
        """Names of the C + 1 parts: the capsules, then the disc."""
        return (*self.names, DISC_NAME)

    def index(self, name: str) -> int:
        """Part index of ``name`` (a capsule or ``paddle_disc``)."""
        try:
            return self.part_names.index(name)
        except ValueError:
            raise KeyError(f"no part {name!r}; valid: {', '.join(self.part_names)}") from None

    def pair_names(self) -> list[tuple[str, str]]:
        """The paddle side's self-collision pairs by name."""
        names = self.part_names
        return [(names[i], names[j]) for i, j in self.self_pairs]

    def arm_pair_names(self) -> list[tuple[str, str]]:
        """The forearm - base pairs by name."""
        return [(self.names[i], self.names[j]) for i, j in self.arm_pairs]

    def kernel_args(self) -> tuple:
        """(Rp, pp, frame, a_local, b_local, R_frame7_disc, p_frame7_disc): the
        constant arguments of :func:`collision_kernels.capsules_into`."""
        return (self.R_parent_joint, self.p_parent_joint, self.frame, self.a_local,
                self.b_local, self.R_frame7_disc, self.p_frame7_disc)

    def with_margin(self, margin: float) -> CollisionModel:
        """The same model with every capsule radius grown by ``margin`` [m] (the disc unchanged)."""
        return replace(self, radius=_ro(self.radius + margin))


@functools.lru_cache(maxsize=8)
def _from_paddle(paddle: PaddleGeometry) -> CollisionModel:
    from paddlecatch.robot.kinematics import BatchKinematics

    robot = RobotModel(paddle=paddle)
    model = robot.pin_model
    names, frames, a_local, b_local, radii = [], [], [], [], []

    def add(name: str, link: str, a_link, b_link, r: float) -> None:
        placement = model.frames[model.getFrameId(link)]
        M = placement.placement
        names.append(name)
        frames.append(placement.parentJoint)
        a_local.append(M.rotation @ np.asarray(a_link) + M.translation)
        b_local.append(M.rotation @ np.asarray(b_link) + M.translation)
        radii.append(r)

    for name, link, a, b, r in collision_table.CAPSULES:
        add(name, link, a, b, r)
    handle = box_capsule(np.array([paddle.handle_width, paddle.handle_thickness,
                                   paddle.handle_length]) / 2)
    centre = np.array([0.0, 0.0, paddle.handle_start + 0.5 * paddle.handle_length])
    add(HANDLE_NAME, HANDLE_NAME, handle.a_F + centre, handle.b_F + centre, handle.radius)
    disc = model.frames[model.getFrameId(TIP_FRAME)]
    if disc.parentJoint != 7:
        raise ValueError("the paddle disc must hang on joint 7")
    part_names = (*names, DISC_NAME)
    pairs = [(part_names.index(p), part_names.index(a)) for p in PADDLE_SIDE for a in ARM_LINKS]
    arm_pairs = [(names.index(f), names.index(b)) for f in FOREARM_LINKS for b in BASE_LINKS]
    kin = BatchKinematics.from_model(robot)
    return CollisionModel(
        names=tuple(names),
        frame=_ro(frames, np.int64),
        a_local=_ro(a_local),
        b_local=_ro(b_local),
        radius=_ro(radii),
        R_frame7_disc=_ro(disc.placement.rotation),
        p_frame7_disc=_ro(disc.placement.translation),
        disc_radius=float(paddle.radius),
        disc_thickness=float(paddle.thickness),
        self_pairs=_ro(pairs, np.int64),
        arm_pairs=_ro(arm_pairs, np.int64),
        ground_parts=_ro([k for k, n in enumerate(names) if n != FLOOR_LINK], np.int64),
        R_parent_joint=_ro(kin.R_parent_joint),
        p_parent_joint=_ro(kin.p_parent_joint),
    )


def joint_frames(model: CollisionModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World frames of joint 0 (the base) to 7 for a batch of configurations.

    Args:
        q: (B, 7) joint positions [rad].

    Returns:
        R_world_joint (B, 8, 3, 3) and p_world_joint (B, 8, 3) [m]; joint i's
        frame is the product over k <= i of [Rp_k, pp_k] Rz(q_k).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    batch = q.shape[0]
    R_out = np.empty((batch, 8, 3, 3))
    p_out = np.empty((batch, 8, 3))
    R_out[:, 0], p_out[:, 0] = np.eye(3), 0.0
    cos, sin = np.cos(q), np.sin(q)
    for i in range(7):
        R = R_out[:, i]
        p_out[:, i + 1] = p_out[:, i] + R @ model.p_parent_joint[i]
        R = R @ model.R_parent_joint[i]
        c, s = cos[:, i, None], sin[:, i, None]
        x, y = R[:, :, 0], R[:, :, 1]
        R_out[:, i + 1] = np.stack([c * x + s * y, c * y - s * x, R[:, :, 2]], axis=2)
    return R_out, p_out


def capsules_world(model: CollisionModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World endpoints a_world, b_world (B, C, 3) [m] of the capsules at q (B, 7) [rad]."""
    R, p = joint_frames(model, q)
    Rf, pf = R[:, model.frame], p[:, model.frame]
    a = pf + np.einsum("bcij,cj->bci", Rf, model.a_local)
    b = pf + np.einsum("bcij,cj->bci", Rf, model.b_local)
    return a, b


def disc_world(model: CollisionModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The disc's frame R_world_disc (B, 3, 3) (z its axis) and centre p_world_disc
    (B, 3) [m] at q (B, 7) [rad]."""
    R, p = joint_frames(model, q)
    return R[:, 7] @ model.R_frame7_disc, p[:, 7] + R[:, 7] @ model.p_frame7_disc


def self_clearances(model: CollisionModel, q: np.ndarray) -> np.ndarray:
    """(B, P) clearance [m] of every self-collision pair at q (B, 7) [rad]
    (surface distance; negative when the pair overlaps)."""
    a, b = capsules_world(model, q)
    R_disc, p_disc = disc_world(model, q)
    out = np.empty((a.shape[0], len(model.self_pairs)))
    for k, (i, j) in enumerate(model.self_pairs):
        if i == model.disc_index:
            d, _ = segment_disc_distance(a[:, j], b[:, j], p_disc, R_disc, model.disc_radius,
                                         model.disc_thickness)
            out[:, k] = d - model.radius[j]
        else:
            d, _, _ = segment_segment_distance(a[:, i], b[:, i], a[:, j], b[:, j])
            out[:, k] = d - model.radius[i] - model.radius[j]
    return out


def arm_clearances(model: CollisionModel, q: np.ndarray) -> np.ndarray:
    """(B, A) clearance [m] of every forearm - base pair at q (B, 7) [rad]
    (capsule surface distance; negative when the pair overlaps)."""
    a, b = capsules_world(model, q)
    i, j = model.arm_pairs[:, 0], model.arm_pairs[:, 1]
    d, _, _ = segment_segment_distance(a[:, i], b[:, i], a[:, j], b[:, j])
    return d - model.radius[i] - model.radius[j]


def ground_clearances(model: CollisionModel, q: np.ndarray) -> np.ndarray:
    """(B, G + 1) lowest height [m] of each ground part, then of the disc, at q (B, 7)."""
    a, b = capsules_world(model, q)
    R_disc, p_disc = disc_world(model, q)
    parts = model.ground_parts
    z = np.minimum(a[:, parts, 2], b[:, parts, 2]) - model.radius[parts]
    disc = disc_lowest_z(p_disc, R_disc, model.disc_radius, model.disc_thickness)
    return np.concatenate([z, disc[:, None]], axis=1)


__all__ = [
    "ARM_LINKS",
    "BASE_LINKS",
    "DISC_NAME",
    "FOREARM_LINKS",
    "PADDLE_SIDE",
    "CollisionModel",
    "arm_clearances",
    "capsules_world",
    "disc_world",
    "ground_clearances",
    "joint_frames",
    "self_clearances",
]
