"""Configuration of stage 0, the intercept planner."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paddlecatch.exceptions import ConfigError
from paddlecatch.planner_priority import DEFAULT_PRIORITY, MAX_PRIORITY

STAGE1_MODES = ("cartesian", "joint")  # PlannerConfig.stage1


@dataclass(frozen=True)
class PlannerConfig:
    """What the planner searches and what it accepts.

    Attributes:
        workspace_radius: radius of the workspace hemisphere about the base [m]
            (the Panda's reach, 855 mm).
        min_ball_height: lowest ball centre height for a candidate intercept [m]
            (keeps the disc, 0.09 m radius, above the ground).
        min_lead_time: earliest intercept after the plan starts [s].
        horizon: how far ahead the ball's path is predicted [s].
        stage2_min_height: lowest ball height on the planned stopping path [m]
            (disc radius + standoff + margin: the disc clears the ground at any tilt).
        hold_time: the rollout goes on this long past the end of the slowdown [s].
        max_track_error: largest tip position error allowed anywhere on the
            rolled-out path [m]; max_normal_error: the same for the normal [rad].
        contact_position_error: tip position error allowed at the intercept [m].
        contact_velocity_error: tip velocity error allowed at the intercept [m/s].
        contact_normal_error: normal error allowed at the intercept [rad].
        min_disc_clearance: lowest point of the disc above the ground [m].
        approach_time_factor: stage 1 lasts k D / |v_c| (D the tip's travel,
            v_c the ball's velocity at the intercept), which a spline from
            rest covers without swinging backward (k ~ 2-2.5); the arm waits
            until then. Capped by the time available [-].
        min_approach_time: shortest stage 1 [s].
        normal_speed_margin: in stage 2 the tip's realised normal velocity may
            differ from the commanded one by at most this fraction of the
            stickiness, or the ball would bounce off [-].
        limit_margin: (``panda`` profile) a candidate's rolled-out joint speed,
            acceleration and jerk must stay below this fraction of Franka's
            limits - below the joint-limit filter's own margin, so the filter
            does not act on a planned motion [-].
        max_partial_mismatch: (``panda`` profile) a partial match may leave at
            most this relative speed at contact [m/s]: the ball rebounds at
            about e(v) times it (the face's restitution at that speed,
            :mod:`paddlecatch.ball.restitution`), slow enough to be caught again after a replan;
            beyond it the throw is ``infeasible``.
        min_joint_margin: every joint stays at least this far inside Franka's
            position range over the whole motion, in both profiles: the range
            is the Panda's kinematics, not a dynamic limit [rad].
        max_speed_ratio: no joint of an accepted motion is faster than this
            times Franka's velocity limit, in both profiles: the ``ideal`` arm
            has unlimited speed in the report's sense (its demos need about
            5x), but a whip through a singularity is not a catch [-].
        collision_dt: a rollout checks the robot's body against itself, the
            ground and the ball's path every this long [s] (and at the
            intercept): the paddle moves at most a few cm in between, less than
            the clearances below plus the capsules' own margin over the meshes.
        ball_clearance: no part of the robot but the disc comes closer than
            this to the ball on its predicted path before the intercept, or on
            its stopping path after it [m].
        self_clearance: the paddle side (hand, fingers, handle, disc) stays
            this far from the arm's links [m].
        arm_clearance: the forearm's capsules (link5..7) stay this far from
            those of the links near the base (link0..2) [m]. The capsules
            contain the meshes, so their meshes are apart then; 2 mm is the
            screen's slack (it samples the same motion at 5 ms), so a screen at
            0 never rejects what the exact rollout allows.
        min_robot_height: every part of the robot but its base stays this far
            above the ground [m].
        contact_lag: how long a real ball's contact force lags behind the
            motion of the face [s]: the ball deforms, and its contact lasts a few
            ms (MuJoCo's soft contact, tuned to the ball's restitution, rests
            ~1.5 mm deep and answers in ~2.5 ms). A face that turns while it
            decelerates the ball then pushes slightly off its planned normal, and
            on a frictionless face the sideways velocity this leaves is never
            taken away: about ``contact_lag * turning_deceleration`` (measured
            against MuJoCo on the ideal arm's human-like catches: it predicts
            the ball's final sideways speed there within ~30 %).
        max_compliance_slip: the most sideways speed that lag may leave [m/s]:
            half the 0.02 m/s at which a ball counts as at rest, for the
            estimate's error (on underhand tosses MuJoCo's ball slid at 2.2-2.5
            cm/s where the estimate said under 1.5).
        rollout_threads: threads of the planner's compiled rollouts; 0 (the
            default): the cores no other task is running on at the start of
            each plan (:mod:`paddlecatch.planner_threads`), n > 0: n [-].
        realtime_priority: each plan runs at ``SCHED_FIFO`` at this priority
            (1-99) on the thread that plans and numba's rollout threads, where the
            process is allowed to (:mod:`paddlecatch.planner_priority`,
            :mod:`paddlecatch.planner_threads`), else at the normal priority;
            0: always the normal priority [-].
        max_replans: after an unplanned separation (a bounce, a ball rolling
            off the rim) the catcher replans from the ball's state at most this
            many times per episode (0: never) [-].
        stage1: (``panda`` profile) how stage 1 reaches the intercept:
            ``cartesian`` - the tip's septic spline tracked by resolved rates,
            checked against Franka's limits by its rollout; ``joint`` - Ruckig's
            time-optimal jerk-limited joint motion
            (:mod:`paddlecatch.planning.joint_motion`): a candidate is reachable
            iff that motion's duration fits into the time until the ball
            arrives, and the arm moves to receive at once. The ``ideal``
            profile always uses ``cartesian`` (it has no limits to plan within).
    """

    workspace_radius: float = 0.855
    min_ball_height: float = 0.15
    min_lead_time: float = 0.1
    horizon: float = 3.0
    stage2_min_height: float = 0.16
    hold_time: float = 0.15
    max_track_error: float = 0.01
    max_normal_error: float = np.deg2rad(5.0)
    contact_position_error: float = 0.002
    contact_velocity_error: float = 0.02
    contact_normal_error: float = np.deg2rad(2.0)
    min_disc_clearance: float = 0.01
    normal_speed_margin: float = 0.5
    approach_time_factor: float = 2.5
    min_approach_time: float = 0.15
    max_replans: int = 4
    limit_margin: float = 0.9
    max_partial_mismatch: float = 1.5
    min_joint_margin: float = 0.0
    max_speed_ratio: float = 10.0
    collision_dt: float = 0.004
    ball_clearance: float = 0.005
    self_clearance: float = 0.01
    arm_clearance: float = 0.002
    min_robot_height: float = 0.005
    contact_lag: float = 0.0025
    max_compliance_slip: float = 0.010
    rollout_threads: int = 0
    realtime_priority: int = DEFAULT_PRIORITY
    stage1: str = "cartesian"

    def __post_init__(self) -> None:
        if self.stage1 not in STAGE1_MODES:
            raise ConfigError("planner.stage1", f"got {self.stage1!r}", ", ".join(STAGE1_MODES))
        for name, value in self.__dict__.items():
            if name == "stage1":
                continue
            if not (np.isfinite(value) and value >= 0.0):
                raise ConfigError(f"planner.{name}", f"got {value!r}", "a finite number >= 0")
        if not 0.1 <= self.horizon <= 20.0:
            raise ConfigError("planner.horizon", f"got {self.horizon!r}", "[0.1, 20] s")
        if self.rollout_threads != int(self.rollout_threads) or not 0 <= self.rollout_threads <= 64:
            raise ConfigError("planner.rollout_threads", f"got {self.rollout_threads!r}",
                              "an integer in [0, 64] (0: the free cores)")
        if (self.realtime_priority != int(self.realtime_priority)
                or not 0 <= self.realtime_priority <= MAX_PRIORITY):
            raise ConfigError("planner.realtime_priority", f"got {self.realtime_priority!r}",
                              f"an integer in [0, {MAX_PRIORITY}] (0: normal scheduling)")
