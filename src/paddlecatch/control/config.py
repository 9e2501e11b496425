"""Configuration of the catching controller (stages 1-3 and the stop)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from paddlecatch.control.solve import SolverGains
from paddlecatch.exceptions import ConfigError

AFTER_REST_BEHAVIOURS = ("hold", "drop", "roll", "toss")


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and timings of the catch.

    Attributes:
        gains: task-space tracker gains.
        ball_kp: stage-2 feedback on the ball's position error [1/s^2].
        ball_kd: stage-2 feedback on the ball's velocity error [1/s].
        force_floor: below this needed force per unit mass the normal is held
            near the planned contact normal [m/s^2].
        feedback_ramp: the ball feedback fades in over this time after
            contact, while the planned force (along the contact normal) is
            still small, so feedback cannot swing the normal [s].
        max_normal_rate: the stage-2 normal command turns at most this fast [rad/s].
        slowdown: slowdown time T_s [s]; ``None`` lets the planner choose the
            longest of ``slowdown_choices`` whose stopping path stays in the
            workspace and above the ground.
        slowdown_choices: candidate T_s for the automatic choice [s].
        after: what happens once the ball is at rest: ``hold`` (level the
            paddle and balance it), ``drop`` (stop at once at the end of the
            slowdown, tilted, letting the ball go), ``roll`` (tilt the paddle
            and let it roll off onto the ground), ``toss`` (flick it up and to
            the side).
        level_speed: ball speed below which it counts as at rest [m/s].
        level_tilt: paddle tilt from horizontal below which it counts as level [rad]:
            0.01 deg, so a ball on the frictionless face creeps at most
            g sin(0.01 deg) = 1.7 mm/s^2 once the arm has stopped.
        level_hold: how long both must hold before the arm stops [s].
        level_timeout: the arm stops at the latest this long after T_s [s].
        stop_duration: time over which the joint velocities ramp to zero [s].
        record_after_stop: recording continues this long after the arm stops [s].
        roll_tilt: paddle tilt for ``roll`` [rad]; toss_speed: ball speed
            given by ``toss`` [m/s].
    """

    gains: SolverGains = field(default_factory=SolverGains)
    ball_kp: float = 100.0
    ball_kd: float = 20.0
    force_floor: float = 1.0
    feedback_ramp: float = 0.05
    max_normal_rate: float = 30.0
    slowdown: float | None = None
    slowdown_choices: tuple[float, ...] = (0.8, 0.65, 0.5, 0.4, 0.33, 0.27, 0.22, 0.18, 0.15)
    after: str = "hold"
    level_speed: float = 0.01
    level_tilt: float = np.deg2rad(0.01)
    level_hold: float = 0.05
    level_timeout: float = 1.5
    stop_duration: float = 0.2
    record_after_stop: float = 0.6
    roll_tilt: float = np.deg2rad(20.0)
    toss_speed: float = 1.5

    def __post_init__(self) -> None:
        if self.slowdown is not None and not (
            np.isfinite(self.slowdown) and 0.05 <= self.slowdown <= 5.0
        ):
            raise ConfigError("slowdown", f"got {self.slowdown!r}", "a time in [0.05, 5.0] s")
        if self.after not in AFTER_REST_BEHAVIOURS:
            raise ConfigError("after", f"got {self.after!r}", ", ".join(AFTER_REST_BEHAVIOURS))
        for name in ("ball_kp", "ball_kd", "force_floor", "level_hold", "stop_duration"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0.0 <= value <= 1e4):
                raise ConfigError(f"controller.{name}", f"got {value!r}", "[0, 1e4]")

    def feedback_weight(self, tau: np.ndarray | float) -> np.ndarray:
        """Weight in [0, 1] of the ball feedback ``tau`` [s] after contact."""
        s = np.clip(np.asarray(tau, dtype=float) / max(self.feedback_ramp, 1e-9), 0.0, 1.0)
        return s**3 * (10 - 15 * s + 6 * s**2)

    @property
    def slowdowns(self) -> tuple[float, ...]:
        """The T_s values the planner may choose from, longest first [s]."""
        return (self.slowdown,) if self.slowdown is not None else tuple(
            sorted(self.slowdown_choices, reverse=True)
        )
