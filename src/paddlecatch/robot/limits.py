"""Franka Emika Panda joint limits, in one place.

Source: Franka Control Interface (FCI) documentation, "Robot and interface
specifications", table ``control-parameters-joint-panda.csv`` (github
frankaemika/docs). Cartesian limits from the same docs' ``control_parameters.rst``.
Every other module reads limits from here; none retypes them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

JOINT_NAMES: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))


def read_only(values, dtype: type = float) -> np.ndarray:
    """A contiguous read-only array of ``values`` (model constants are never written)."""
    array = np.ascontiguousarray(values, dtype=dtype)
    array.setflags(write=False)
    return array




@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits of a 7-DOF arm (SI units, joint order panda_joint1..7).

    Attributes:
        q_min, q_max: position bounds [rad].
        dq_max: velocity bound [rad/s].
        ddq_max: acceleration bound [rad/s^2].
        dddq_max: jerk bound [rad/s^3].
        tau_max: torque bound [N m].
        dtau_max: torque-rate bound [N m/s].
    """

    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray
    ddq_max: np.ndarray
    dddq_max: np.ndarray
    tau_max: np.ndarray
    dtau_max: np.ndarray

    def kinds(self) -> dict[str, np.ndarray]:
        """Symmetric bounds by kind, for motion checks: velocity, acceleration, jerk."""
        return {"velocity": self.dq_max, "acceleration": self.ddq_max, "jerk": self.dddq_max}


# FCI control-parameters-joint-panda.csv (Franka Emika Panda, FER).
FRANKA_PANDA_LIMITS = JointLimits(
    q_min=read_only([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]),
    q_max=read_only([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]),
    dq_max=read_only([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]),
    ddq_max=read_only([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]),
    dddq_max=read_only([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]),
    tau_max=read_only([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]),
    dtau_max=read_only([1000.0] * 7),
)


@dataclass(frozen=True)
class CartesianLimits:
    """Franka's Cartesian end-effector limits (FCI ``control_parameters.rst``).

    Attributes:
        v_trans: translational speed [m/s]; a_trans [m/s^2]; j_trans [m/s^3].
        v_rot: rotational speed [rad/s]; a_rot [rad/s^2]; j_rot [rad/s^3].
    """

    v_trans: float = 1.7
    a_trans: float = 13.0
    j_trans: float = 6500.0
    v_rot: float = 2.5
    a_rot: float = 25.0
    j_rot: float = 12500.0


FRANKA_CARTESIAN_LIMITS = CartesianLimits()

# The MoveIt "ready" pose (panda_moveit_config) [rad].
READY_POSE: np.ndarray = read_only(
    [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])


@dataclass(frozen=True)
class LimitUsage:
    """Worst joint and its ratio to the limit, for one kind of limit.

    Attributes:
        kind: ``position``, ``velocity``, ``acceleration`` or ``jerk``.
        joint: name of the worst joint.
        ratio: peak |value| / limit (for position: how far into the range
            from its centre, 1.0 = at a bound, > 1 outside).
        peak: the peak value in SI units.
        limit: the limit in SI units.
    """

    kind: str
    joint: str
    ratio: float
    peak: float
    limit: float

    def as_dict(self) -> dict[str, float | str]:
        return {"joint": self.joint, "ratio": self.ratio, "peak": self.peak, "limit": self.limit}


def motion_limit_usage(
    q: np.ndarray, dt: float, limits: JointLimits = FRANKA_PANDA_LIMITS
) -> dict[str, LimitUsage]:
    """Compare a recorded joint motion with the limits, by finite differences.

    Position: ratio = |q - c| / h with c, h the centre and half-width of the
    joint range (1.0 at a bound). Velocity, acceleration and jerk: first, second
    and third backward differences of ``q`` divided by ``dt``, ``dt^2``, ``dt^3``.

    Args:
        q: joint positions, shape (N, 7) [rad], sampled every ``dt``.
        dt: sample period [s].
        limits: the limits to compare against.

    Returns:
        One :class:`LimitUsage` per kind: position, velocity, acceleration, jerk.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    centre = 0.5 * (limits.q_max + limits.q_min)
    half = 0.5 * (limits.q_max - limits.q_min)
    out = {"position": _position_usage(q, centre, half, limits)}
    derivative = q
    for kind, bound in limits.kinds().items():
        derivative = np.diff(derivative, axis=0) / dt
        if len(derivative) == 0:
            derivative = np.zeros((1, q.shape[1]))
        out[kind] = _worst(kind, np.abs(derivative) / bound, derivative, bound)
    return out


def _position_usage(
    q: np.ndarray, centre: np.ndarray, half: np.ndarray, limits: JointLimits
) -> LimitUsage:
    usage = _worst("position", np.abs(q - centre) / half, q, limits.q_max)
    joint = JOINT_NAMES.index(usage.joint)
    bound = limits.q_max[joint] if usage.peak >= centre[joint] else limits.q_min[joint]
    return LimitUsage("position", usage.joint, usage.ratio, usage.peak, float(bound))


def _worst(kind: str, ratio: np.ndarray, values: np.ndarray, bound: np.ndarray) -> LimitUsage:
    row, joint = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return LimitUsage(
        kind, JOINT_NAMES[joint], float(ratio[row, joint]), float(values[row, joint]),
        float(bound[joint]),
    )


__all__ = [
    "FRANKA_CARTESIAN_LIMITS",
    "FRANKA_PANDA_LIMITS",
    "JOINT_NAMES",
    "READY_POSE",
    "CartesianLimits",
    "JointLimits",
    "LimitUsage",
    "motion_limit_usage",
]
