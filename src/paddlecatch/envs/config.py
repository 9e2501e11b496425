"""The Gymnasium environment's configuration: frozen, validated, every default documented."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from paddlecatch.ball.scenarios import THROW_DISTRIBUTIONS
from paddlecatch.exceptions import ConfigError
from paddlecatch.robot.profiles import get_profile
from paddlecatch.sensing import check_sensing

CONTROL_MODES = ("joint_velocity", "tip_twist")
BASE_CONTROLLERS = ("planner",)
MAX_ACTION_REPEAT = 1000


def _real(name: str, value, low: float, high: float, low_open: bool = False) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value > high or value < low or (low_open and value == low):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
        raise ConfigError(name, f"got {value!r}", f"a number in {interval}")


@dataclass(frozen=True)
class RewardConfig:
    """The shaped reward of one environment step (``paddlecatch.envs.reward``).

    Each step pays ``-(distance_weight * d + speed_weight * u) * T`` with d the
    ball's distance from resting on the disc centre [m], u its speed relative to
    the disc centre [m/s] and T the step's duration [s] (so the sum over an
    episode does not depend on the action repeat), plus ``success_bonus`` on
    the step that ends in a catch and minus ``failure_penalty`` on one that ends
    dropped, blocked or missed.

    Attributes:
        distance_weight: per metre and second [1/(m s)] (default 1).
        speed_weight: per m/s and second [1/m] (default 0.1).
        success_bonus: on a catch [-] (default 10).
        failure_penalty: on a drop, block or miss [-] (default 0).
    """

    distance_weight: float = 1.0
    speed_weight: float = 0.1
    success_bonus: float = 10.0
    failure_penalty: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _real(f"reward.{f.name}", getattr(self, f.name), 0.0, 1e6)


@dataclass(frozen=True)
class CatchEnvConfig:
    """The environment ``paddlecatch/Catch-v0``.

    Attributes:
        robot: profile, ``ideal`` (default) or ``panda`` (Franka's limits: every 1 ms
            command passes the command line's jerk-limited filter).
        sensing: how the observation sees the ball (:mod:`paddlecatch.sensing`):
            ``perfect`` (default; the only mode yet).
        control_mode: ``joint_velocity`` (default: the action is the seven joint
            velocities [rad/s]) or ``tip_twist`` (the disc centre's linear [m/s] and
            angular [rad/s] velocity in the world, turned into joint velocities every
            1 ms by the task solver; rotation about the face normal is free).
        action_repeat: physics ticks (1 ms each) per step (default 10: a 100 Hz policy).
        throws: the throw families ``reset`` draws from, uniformly (default all three:
            ``human``, ``gentle``, ``toss``; see ``paddlecatch scenarios``).
        base_controller: None (default), or ``planner``: the built-in planner and
            catcher run at 1 kHz inside the action repeat and the action (joint
            velocities) is added to their command - a residual; a zero action is the
            built-in catcher itself (``joint_velocity`` mode only).
        max_time_s: the episode is truncated at this time [s] (default 5).
        rest_hold_s: a catch: the ball resting on the paddle and the arm still for this
            long [s] (default 0.5, as the command line's outcome asks).
        arm_rest_speed: the arm counts as still while no joint command is faster [rad/s]
            (default 1e-3).
        render_size: (width, height) of ``render()`` [px] (default 640 x 480).
        reward: :class:`RewardConfig`.
    """

    robot: str = "ideal"
    sensing: str = "perfect"
    control_mode: str = "joint_velocity"
    action_repeat: int = 10
    throws: tuple[str, ...] = tuple(THROW_DISTRIBUTIONS)
    base_controller: str | None = None
    max_time_s: float = 5.0
    rest_hold_s: float = 0.5
    arm_rest_speed: float = 1e-3
    render_size: tuple[int, int] = (640, 480)
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        get_profile(self.robot)
        check_sensing(self.sensing)
        if self.sensing != "perfect":  # its observation would be NaN until the first frames
            raise ConfigError("sensing", f"{self.sensing!r} sensing is not available in the "
                              "environment yet", "perfect")
        if self.control_mode not in CONTROL_MODES:
            raise ConfigError("control_mode", f"got {self.control_mode!r}", ", ".join(CONTROL_MODES))
        repeat = self.action_repeat
        if isinstance(repeat, bool) or not isinstance(repeat, int) or not (
                1 <= repeat <= MAX_ACTION_REPEAT):
            raise ConfigError("action_repeat", f"got {repeat!r}",
                              f"an integer in [1, {MAX_ACTION_REPEAT}]")
        throws = (self.throws,) if isinstance(self.throws, str) else tuple(self.throws)
        bad = [t for t in throws if t not in THROW_DISTRIBUTIONS]
        if not throws or bad:
            raise ConfigError("throws", f"got {self.throws!r}",
                              "one or more of " + ", ".join(THROW_DISTRIBUTIONS))
        object.__setattr__(self, "throws", throws)
        if self.base_controller is not None:
            if self.base_controller not in BASE_CONTROLLERS:
                raise ConfigError("base_controller", f"got {self.base_controller!r}",
                                  "None or " + ", ".join(BASE_CONTROLLERS))
            if self.control_mode != "joint_velocity":
                raise ConfigError("base_controller", "adds the action to joint velocities",
                                  "control_mode 'joint_velocity' with a base controller")
        _real("max_time_s", self.max_time_s, 0.0, 60.0, low_open=True)
        _real("rest_hold_s", self.rest_hold_s, 0.0, 10.0, low_open=True)
        _real("arm_rest_speed", self.arm_rest_speed, 0.0, 1.0)
        try:
            width, height = (int(v) for v in self.render_size)
        except (TypeError, ValueError):
            raise ConfigError("render_size", f"got {self.render_size!r}",
                              "(width, height) in pixels") from None
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            raise ConfigError("render_size", f"got {width}x{height}", "each in [16, 4096] px")
        object.__setattr__(self, "render_size", (width, height))
        if not isinstance(self.reward, RewardConfig):
            raise ConfigError("reward", f"got {type(self.reward).__name__}", "a RewardConfig")


__all__ = ["BASE_CONTROLLERS", "CONTROL_MODES", "CatchEnvConfig", "RewardConfig"]
