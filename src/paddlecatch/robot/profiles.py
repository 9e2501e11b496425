"""Robot profiles: which limits the planner and controller enforce.

* ``ideal``: the seed report's arm - limits are not enforced, only reported.
* ``panda``: Franka's published limits (position, velocity, acceleration,
  jerk) hold for the whole motion, in planning and in control: every joint
  command passes :mod:`paddlecatch.control.limiter`.
"""

from __future__ import annotations

from dataclasses import dataclass

from paddlecatch.exceptions import ConfigError
from paddlecatch.robot.limits import FRANKA_PANDA_LIMITS, JointLimits


@dataclass(frozen=True)
class RobotProfile:
    """A named set of enforced limits.

    Attributes:
        name: profile name.
        enforce_limits: whether planning and control keep within ``limits``.
        limits: the limits every run is compared against (Franka's table).
        description: one line for ``--help`` and the summary.
        recover_bounces: after an unplanned separation, replan from the ball's
            state and, while nothing is reachable, let the ball settle on the
            face (``panda``). The ``ideal`` arm matches the ball's velocity, so
            it keeps to the report's method: no replans.
    """

    name: str
    enforce_limits: bool
    limits: JointLimits
    description: str
    recover_bounces: bool = False


PROFILES: dict[str, RobotProfile] = {
    "ideal": RobotProfile(
        "ideal", False, FRANKA_PANDA_LIMITS,
        "the seed report's arm: Franka's limits are reported, not enforced",
    ),
    "panda": RobotProfile(
        "panda", True, FRANKA_PANDA_LIMITS,
        "a real Panda: Franka's position, velocity, acceleration and jerk limits enforced",
        recover_bounces=True,
    ),
}

PLANNED_PROFILES: dict[str, str] = {}


def get_profile(name: str) -> RobotProfile:
    """The profile called ``name``; raises :class:`ConfigError` listing the valid ones."""
    if name in PROFILES:
        return PROFILES[name]
    if name in PLANNED_PROFILES:
        raise ConfigError("robot", f"profile {name!r} is not available yet", ", ".join(PROFILES))
    raise ConfigError("robot", f"unknown profile {name!r}", ", ".join(PROFILES))
