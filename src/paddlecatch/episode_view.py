"""``Episode``: one simulated throw as the public API hands it out.

A thin view of the record :class:`paddlecatch.episode.Episode` (``.record``)
with what the command line does with it: the summary
(:func:`paddlecatch.outcome.summarize`), the files
(:func:`paddlecatch.recording.save_episode`), the plots
(:func:`paddlecatch.viz.plots.plot_episode`), ``replay.html``
(:func:`paddlecatch.viz.replay.write_replay`) and the video
(:func:`paddlecatch.viz.video.render_video`). Arrays come read-only, one row per
1 ms step, SI units, world = robot base frame, z up.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from paddlecatch.episode import Episode as EpisodeRecord


class Episode:
    """One simulated throw.

    Args:
        record: the recorded episode (:func:`paddlecatch.episode.run_episode`).
    """

    def __init__(self, record: EpisodeRecord) -> None:
        self.record = record
        self._summary: dict | None = None

    # -- what happened ------------------------------------------------------------------

    def summary(self) -> dict:
        """The ``summary.json`` contents (a fresh copy each call): outcome, reason,
        intercept, contacts, limits... (README, *Outputs*)."""
        if self._summary is None:
            from paddlecatch.outcome import summarize

            self._summary = summarize(self.record)
        return copy.deepcopy(self._summary)

    @property
    def outcome(self) -> str:
        """``caught``, ``dropped``, ``blocked``, ``missed``, ``unreachable``, ``infeasible``
        or ``released`` (:mod:`paddlecatch.outcome`)."""
        return self.summary()["outcome"]

    @property
    def reason(self) -> str:
        """Why, in words ("" for a catch)."""
        return self.summary()["reason"]

    @property
    def scenario(self):
        """The throw (:class:`~paddlecatch.ball.scenarios.Scenario`)."""
        return self.record.scenario

    @property
    def robot(self) -> str:
        """The robot profile's name."""
        return self.record.system.profile.name

    # -- arrays (N rows, one per 1 ms) --------------------------------------------------

    @property
    def t_s(self) -> np.ndarray:
        """(N,) time [s]."""
        return self.record.t

    @property
    def q_rad(self) -> np.ndarray:
        """(N, 7) panda_joint1..7 [rad]."""
        return self.record.q

    @property
    def dq_rad_s(self) -> np.ndarray:
        """(N, 7) joint velocity commands [rad/s] (row k moved row k-1 to row k)."""
        return self.record.dq

    @property
    def p_tip_world(self) -> np.ndarray:
        """(N, 3) disc centre [m]."""
        return self.record.tip_pos

    @property
    def v_tip_world(self) -> np.ndarray:
        """(N, 3) disc centre velocity [m/s]."""
        return self.record.tip_vel

    @property
    def R_world_face(self) -> np.ndarray:
        """(N, 3, 3) catching face frame, z its normal."""
        return self.record.tip_rot

    @property
    def p_ball_world(self) -> np.ndarray:
        """(N, 3) ball centre [m]."""
        return self.record.ball_pos

    @property
    def v_ball_world(self) -> np.ndarray:
        """(N, 3) ball velocity [m/s]."""
        return self.record.ball_vel

    @property
    def contact(self) -> np.ndarray:
        """(N,) the ball touches the paddle."""
        return self.record.contact

    @property
    def phase(self) -> np.ndarray:
        """(N,) the controller's :class:`~paddlecatch.control.phases.Phase`."""
        return self.record.phase

    @property
    def duration_s(self) -> float:
        """Length of the recording [s]."""
        return float(self.record.t[-1])

    def __len__(self) -> int:
        return len(self.record)

    def __repr__(self) -> str:
        name = self.scenario.name + ("" if self.scenario.seed is None else f" {self.scenario.seed}")
        return (f"<Episode {name}, robot {self.robot}: {self.outcome}, "
                f"{self.duration_s:.3f} s>")

    # -- files ----------------------------------------------------------------------------

    def save(self, out_dir: str | Path) -> list[Path]:
        """Write ``episode.npz``, ``episode.csv`` and ``summary.json`` into ``out_dir``."""
        from paddlecatch.recording import save_episode

        return save_episode(self.record, self.summary(), out_dir)

    def plot(self, out_dir: str | Path) -> list[Path]:
        """Write ``ball.png``, ``velocity.png`` and ``joints.png`` into ``out_dir``."""
        from paddlecatch.recording import episode_arrays
        from paddlecatch.viz.plots import plot_episode

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        plan = self.record.plan.plan
        return plot_episode(episode_arrays(self.record), out, self.summary()["first_contact_t"],
                            plan.match if plan is not None else 1.0)

    def replay(self, out_dir: str | Path) -> Path:
        """Write the episode files and ``replay.html`` (one self-contained page) into
        ``out_dir``; returns the page's path.

        Raises:
            MissingDependency: the ``viz`` extra is not installed.
        """
        from paddlecatch.viz.replay import write_replay

        self.save(out_dir)
        return write_replay(out_dir)

    def video(self, out_dir: str | Path, fps: float = 30.0, size: tuple[int, int] = (640, 480),
              slow_motion: float = 1.0) -> Path:
        """Write the episode files and ``episode.mp4`` (MuJoCo, offscreen) into ``out_dir``.

        Raises:
            ConfigError: a bad fps, size or slow_motion; RenderingUnavailable: no offscreen
            OpenGL; MissingDependency: the ``viz`` extra is not installed.
        """
        from paddlecatch.viz.video import render_video

        self.save(out_dir)
        return render_video(out_dir, fps=fps, size=size, slow_motion=slow_motion)


__all__ = ["Episode"]
