"""How the catcher senses the ball: the mode and, for the camera, its camera, its
estimator and when it plans."""

from __future__ import annotations

from dataclasses import dataclass, field

from paddlecatch.exceptions import ConfigError, check_ranges
from paddlecatch.sensing.camera import CameraConfig
from paddlecatch.sensing.estimator import EstimatorConfig


@dataclass(frozen=True)
class ReplanConfig:
    """When the camera's catcher plans (the first plan: once the estimator is
    ready, :meth:`~paddlecatch.sensing.estimator.BallFilter.ready`).

    Attributes:
        tol_position_m: a new plan when the ball's predicted position at the plan's
            intercept time moves by more than this [m] ...
        tol_velocity_mps: ... or its predicted velocity there by more than this [m/s]
            (the paddle must meet the ball within the stickiness, 0.1 m/s).
        min_lead_s: no new plan later than this before stage 1 ends [s] (the planned
            intercept, or the closing window's start; the last plan stands).
        intercept_lead_s: a plan from the waiting arm meets the ball this long after
            it is made at the earliest [s] (None: the planner's ``min_lead_time``, 0.1 s,
            perfect sensing's), so that the estimate converges and the closing window
            has room before the touch. Ideal arm, gentle lobs, drag on, 3 mm, seeds
            0-199: caught 185 -> 193 (MuJoCo confirming 167 -> 174). For a profile that
            catches over bounces (``panda``: partial matches, which need every
            millisecond of stage 1) the planner's own.
        separation_m: once the paddle has felt the ball, it is believed to ride on the
            face until a measurement shows it this far off it [m].
        blend_s: after a retarget of the moving ideal arm, its command blends from the
            old plan's to the new one's over this [s].
        while_moving: new plans once the arm moves too (else only while it waits).
        offset_tau_s: between plans stage 1's end follows the estimate's predicted
            intercept, smoothed with this time constant [s].
        window_s: how long before the intercept the closing window opens [s]
            (:mod:`paddlecatch.control.window`; it closes a quarter of that after the
            intercept; 0: no window, stage 1 ends tangent to the ball's path).
        closing_speed_mps: the paddle's speed toward the ball along the normal in the
            window [m/s]: the relative speed of the contact, well below the 0.1 m/s
            stickiness; the window absorbs a normal error from
            ``-closing_speed_mps * window_s / 2`` to ``+0.75 closing_speed_mps * window_s``.
        window_tau_s: in the window the paddle keeps following the estimate, smoothed
            with this time constant [s].
        bounces_ready_sigma_p_m: for a profile that catches over bounces
            (``recover_bounces``, ``panda``: partial matches, the ball settled on the
            face after 5-12 bounces, the estimate following it through each) the
            first plan is made once the position's largest standard deviation is
            below this [m] ...
        bounces_ready_sigma_v_mps: ... and the velocity's below this [m/s] (the
            estimator's own ``ready_sigma_*`` otherwise). The gentle lobs are met
            0.25-0.33 s after release, and Franka's limits leave stage 1 no time to
            lose: planned from the true ball, 48 of seeds 0-49 have a plan at release,
            41 at 40 ms (the camera's first estimate: three frames and the latency),
            24 at 80 ms (when the default criterion is met). A partial match does not
            need the closing window's millimetres; 0.4 m/s and 12 mm: at the first
            estimate.
    """

    tol_position_m: float = 0.004
    tol_velocity_mps: float = 0.03
    min_lead_s: float = 0.08
    intercept_lead_s: float | None = 0.2
    separation_m: float = 0.015
    blend_s: float = 0.03
    while_moving: bool = True
    offset_tau_s: float = 0.015
    window_s: float = 0.14
    closing_speed_mps: float = 0.075
    window_tau_s: float = 0.05
    bounces_ready_sigma_p_m: float = 0.012
    bounces_ready_sigma_v_mps: float = 0.4

    def __post_init__(self) -> None:
        checks = {"tol_position_m": (self.tol_position_m, 0.0, 1.0),
                  "tol_velocity_mps": (self.tol_velocity_mps, 0.0, 10.0),
                  "min_lead_s": (self.min_lead_s, 0.02, 1.0),
                  "separation_m": (self.separation_m, 0.0, 0.5),
                  "blend_s": (self.blend_s, 0.001, 0.2),
                  "offset_tau_s": (self.offset_tau_s, 0.001, 1.0),
                  "window_s": (self.window_s, 0.0, 0.5),
                  "closing_speed_mps": (self.closing_speed_mps, 0.0, 1.0),
                  "window_tau_s": (self.window_tau_s, 0.001, 1.0),
                  "bounces_ready_sigma_p_m": (self.bounces_ready_sigma_p_m, 1e-5, 1.0),
                  "bounces_ready_sigma_v_mps": (self.bounces_ready_sigma_v_mps, 1e-4, 10.0)}
        if self.intercept_lead_s is not None:
            checks["intercept_lead_s"] = (self.intercept_lead_s, 0.02, 1.0)
        check_ranges("replan", checks)


@dataclass(frozen=True)
class SensingConfig:
    """The sensing of an episode.

    Attributes:
        mode: ``perfect`` (the true ball, at once: the default) or ``camera``.
        camera: the simulated camera (``camera`` only).
        estimator: the filter and the drag it assumes (``camera`` only).
        replan: when the catcher plans (``camera`` only).
    """

    mode: str = "perfect"
    camera: CameraConfig = field(default_factory=CameraConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    replan: ReplanConfig = field(default_factory=ReplanConfig)

    def __post_init__(self) -> None:
        from paddlecatch.sensing import check_sensing

        check_sensing(self.mode)


def sensing_config(mode: str = "perfect", tables: dict | None = None,
                   rate_hz: float | None = None, latency_s: float | None = None,
                   noise_m: float | None = None, seed: int = 0,
                   world_drag: bool | None = None) -> SensingConfig:
    """The :class:`SensingConfig` of ``mode`` from a scenario file's ``[camera]`` and
    ``[estimator]`` tables (``tables``: {"camera": {...}, "estimator": {...}}) and the
    command line's values, which win (None: not given). ``seed``: the camera's;
    ``world_drag``: whether the world has drag - the estimator assumes the same unless
    its table says otherwise (its coefficient: the table's, or C_d 0.507).

    Raises:
        ConfigError: naming the field and its valid range.
    """
    tables = tables or {}
    camera = dict(tables.get("camera", {}))
    camera.setdefault("seed", seed)
    for key, value in (("rate_hz", rate_hz), ("latency_s", latency_s), ("noise_m", noise_m)):
        if value is not None:
            camera[key] = value
    if "placement" in camera:
        camera["placement"] = tuple(camera["placement"])
    estimator = dict(tables.get("estimator", {}))
    if world_drag is not None:
        estimator.setdefault("drag", world_drag)
    return SensingConfig(mode, camera=CameraConfig(**camera),
                         estimator=EstimatorConfig(**estimator))


def world_drag(mode: str, drag: str | None, physics_table: dict | None = None) -> bool:
    """Whether the world's ball feels drag: ``drag`` (``on`` / ``off``) when given, else
    the scenario file's ``[physics] drag``, else on with the camera and off with perfect
    sensing (today's episodes)."""
    if drag is not None:
        if drag not in ("on", "off"):
            raise ConfigError("drag", f"got {drag!r}", "on, off")
        return drag == "on"
    if physics_table and "drag" in physics_table:
        return bool(physics_table["drag"])
    return mode == "camera"


__all__ = ["ReplanConfig", "SensingConfig", "sensing_config", "world_drag"]
