"""``paddlecatch/Catch-v0``: catch a thrown tennis ball with the Panda's paddle (Gymnasium).

Physics at 1 kHz (:class:`~paddlecatch.simulator.Simulator`: the command line's
world step), ``action_repeat`` ticks per step (default 10: a 100 Hz policy).
Every tick the action becomes a joint velocity command - as given
(``joint_velocity``), or through the task solver from a tip twist
(``tip_twist``, :mod:`paddlecatch.envs.twist`), plus the built-in catcher's
command with ``base_controller="planner"`` - and passes the profile's
:class:`~paddlecatch.controller.CommandFilter`, the command line's own (the
``panda`` profile: Franka's limits).

``reset(seed=, options=)`` draws a throw: a family from ``config.throws`` and a
seed, then the throw ``paddlecatch run random --throws F --seed S`` would run.
``options`` may fix them: ``{"throws": "gentle", "throw_seed": 3}``, or give
``{"scenario": "drop-down"}`` (a name or a
:class:`~paddlecatch.ball.scenarios.Scenario`).

Observation and action spaces: :mod:`paddlecatch.envs.spaces`; reward:
:mod:`paddlecatch.envs.reward`; ``terminated`` / ``info["outcome"]``:
:mod:`paddlecatch.envs.judge` (caught, dropped, blocked, missed, collided; ``truncated``
at ``max_time_s``, outcome ``timeout``).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import gymnasium as gym
import numpy as np

from paddlecatch.ball.scenarios import NAMED_SCENARIOS, THROW_DISTRIBUTIONS, Scenario
from paddlecatch.controller import CommandFilter
from paddlecatch.envs.config import CatchEnvConfig
from paddlecatch.envs.judge import OutcomeJudge
from paddlecatch.envs.render import SceneRenderer
from paddlecatch.envs.reward import step_reward
from paddlecatch.envs.spaces import action_space, observation_space, observe
from paddlecatch.envs.twist import TwistSolver
from paddlecatch.exceptions import ConfigError, ScenarioError
from paddlecatch.planner_controller import PlannerController
from paddlecatch.sensing import make_sensor
from paddlecatch.simulation import system_for
from paddlecatch.simulator import Simulator

RESET_OPTIONS = ("scenario", "throws", "throw_seed")
MAX_THROW_SEED = 2**31 - 1


class CatchEnv(gym.Env):
    """The catching task (see the module docstring).

    Args:
        config: a :class:`CatchEnvConfig`; or its fields as keywords
            (``gym.make("paddlecatch/Catch-v0", robot="panda", action_repeat=1)``).
        render_mode: None or ``"rgb_array"``.

    Attributes:
        config; sim: the :class:`Simulator` of the current throw (None before ``reset``);
        scenario: the current throw; throws: its family (None for a named scenario);
        throw_seed: its seed.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, config: CatchEnvConfig | None = None, render_mode: str | None = None,
                 **fields) -> None:
        valid = [f.name for f in dataclasses.fields(CatchEnvConfig)]
        unknown = sorted(set(fields) - set(valid))
        if unknown:
            raise ConfigError(unknown[0], "unknown environment option", ", ".join(valid))
        config = CatchEnvConfig() if config is None else config
        self.config = dataclasses.replace(config, **fields) if fields else config
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError("render_mode", f"got {render_mode!r}", "None or 'rgb_array'")
        self.render_mode = render_mode
        self.system = system_for(self.config.robot, {})
        self.dt = self.system.physics.dt
        self.metadata = {**self.metadata, "render_fps": 1.0 / (self.config.action_repeat * self.dt)}
        self.observation_space = observation_space(self.system, self.config)
        self.action_space = action_space(self.system, self.config)
        self._max_ticks = round(self.config.max_time_s / self.dt)
        self.sim: Simulator | None = None
        self.scenario: Scenario | None = None
        self.throws: str | None = None
        self.throw_seed: int | None = None
        self._renderer: SceneRenderer | None = None
        self._truncated = False

    # -- reset ----------------------------------------------------------------------------

    def _choose(self, options: dict) -> tuple[Scenario, str | None, int | None]:
        """The throw of this episode: from ``options``, else drawn with ``np_random``."""
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ConfigError(f"options.{unknown[0]}", "unknown reset option",
                              ", ".join(RESET_OPTIONS))
        if "scenario" in options:
            scenario = options["scenario"]
            if isinstance(scenario, str):
                if scenario not in NAMED_SCENARIOS:
                    raise ScenarioError("options.scenario", f"unknown scenario {scenario!r}",
                                        ", ".join(NAMED_SCENARIOS) + " or a Scenario")
                scenario = NAMED_SCENARIOS[scenario]
            if not isinstance(scenario, Scenario):
                raise ScenarioError("options.scenario", f"got {type(scenario).__name__}",
                                    "a scenario name or a Scenario")
            return scenario, None, scenario.seed
        families = self.config.throws
        family = options.get("throws")
        if family is None:
            family = families[int(self.np_random.integers(len(families)))]
        elif family not in THROW_DISTRIBUTIONS:
            raise ConfigError("options.throws", f"got {family!r}", ", ".join(THROW_DISTRIBUTIONS))
        seed = options.get("throw_seed")
        if seed is None:
            seed = int(self.np_random.integers(0, MAX_THROW_SEED))
        return THROW_DISTRIBUTIONS[family]().sample(seed), family, int(seed)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.scenario, self.throws, self.throw_seed = self._choose(dict(options or {}))
        self.sim = Simulator(self.system, self.scenario)
        system = self.sim.system
        self._filter = CommandFilter(system)
        self._sensor = make_sensor(self.config.sensing)
        self._judge = OutcomeJudge(system, self.config.rest_hold_s, self.config.arm_rest_speed)
        self._base = PlannerController(system) if self.config.base_controller else None
        self._twist = TwistSolver(system) if self.config.control_mode == "tip_twist" else None
        self._truncated = False
        return self._observation(), self._info()

    # -- step -----------------------------------------------------------------------------

    def _action(self, action) -> np.ndarray:
        a = np.array(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ConfigError("action", f"got shape {a.shape}: {np.array2string(a, precision=3)}",
                              f"{self.action_space.shape[0]} finite values "
                              f"({self.config.control_mode})")
        if self._twist is not None:
            a = np.clip(a, self.action_space.low, self.action_space.high)
        return a

    def _command(self, a: np.ndarray) -> np.ndarray:
        """This tick's joint velocity command [rad/s] for the action ``a``."""
        sim = self.sim
        dq = a if self._twist is None else self._twist(sim.q, sim.arm, a[:3], a[3:])
        if self._base is not None:
            sensed = self._sensor.observe(sim.t, sim.ball.p_world, sim.ball.v_world)
            base = self._base.tick(sim.t, sim.q, sim.arm, sensed.p_world, sensed.v_world)
            dq = base + dq if np.any(dq) else base
        return self._filter(dq, sim.q)

    def step(self, action):
        if self.sim is None or self._judge.ended or self._truncated:
            raise gym.error.ResetNeeded("call reset() before step() (and after an episode ends)")
        a = self._action(action)
        sim, judge = self.sim, self._judge
        ticks = 0
        while ticks < self.config.action_repeat and sim.k < self._max_ticks:
            step = sim.step(self._command(a))
            ticks += 1
            if judge.update(sim, step):
                break
        terminated = judge.ended
        self._truncated = not terminated and sim.k >= self._max_ticks
        if self._truncated:
            judge.time_out(sim.t)
        reward = step_reward(self.config.reward, sim, sim.system.standoff, ticks * self.dt,
                             judge.outcome)
        return self._observation(), reward, terminated, self._truncated, self._info()

    def _observation(self) -> dict[str, np.ndarray]:
        sim = self.sim
        sensed = self._sensor.observe(sim.t, sim.ball.p_world, sim.ball.v_world)
        return observe(sim, sensed, self.observation_space)

    def _info(self) -> dict:
        info = self._judge.info(self.sim.t)
        info.update(scenario=self.scenario.name, throws=self.throws, throw_seed=self.throw_seed)
        return info

    # -- rendering ------------------------------------------------------------------------

    def render(self):
        """The current state as a (height, width, 3) uint8 image (``rgb_array``), else None."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: make the env with "
                            "render_mode='rgb_array'")
            return None
        if self.sim is None:
            raise gym.error.ResetNeeded("call reset() before render()")
        if self._renderer is None:
            self._renderer = SceneRenderer(self.system, self.config.render_size)
        last = self.sim.last
        contact = last is not None and last.paddle_gap_raw <= self.system.physics.contact_tolerance
        return self._renderer.frame(self.sim.q, self.sim.ball.p_world, contact)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


__all__ = ["RESET_OPTIONS", "CatchEnv"]
