"""The report's plots of an episode (matplotlib, headless Agg backend).

* ``ball.png``: ball position and velocity vs time;
* ``velocity.png``: ball vs tip velocity, per axis;
* ``joints.png``: joint velocities;

each with the stage boundaries (phase changes), the first contact and the first time the
ball strikes the robot's body (a link, the hand, a finger) marked.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from paddlecatch.control.phases import Phase

PHASE_NAMES = {
    Phase.WAITING: "waiting", Phase.INTERCEPT: "intercept", Phase.DECELERATE: "decelerate",
    Phase.LEVEL_AND_HOLD: "level & hold", Phase.FROZEN: "frozen", Phase.SETTLE: "settle",
}
AXES = "xyz"


def _marks(ax, t, phase, first_contact_t, body_t=None) -> None:
    changes = np.flatnonzero(np.diff(phase)) + 1
    gap = 0.02 * (t[-1] - t[0]) if len(t) > 1 else 0.0  # labels closer than this would overlap
    for k, i in enumerate(changes):
        ax.axvline(t[i], color="0.6", lw=0.8, ls="--")
        if k + 1 < len(changes) and t[changes[k + 1]] - t[i] < gap:
            continue  # a phase too short to label: the next label says where it went
        ax.text(t[i], 1.0, f" {PHASE_NAMES.get(int(phase[i]), str(phase[i]))}",
                transform=ax.get_xaxis_transform(),
                fontsize=7, color="0.4", va="top", rotation=90)
    if first_contact_t is not None:
        ax.axvline(first_contact_t, color="tab:red", lw=1.0, label="first contact")
    if body_t is not None:
        ax.axvline(body_t, color="m", lw=1.2, ls=":", label="ball strikes the robot")


def plot_episode(data: dict, out_dir: str | Path, first_contact_t: float | None,
                 match: float = 1.0) -> list[Path]:
    """Write the three PNG plots of an episode's arrays; returns their paths.

    Args:
        data: the ``episode.npz`` arrays (t, ball_pos, ball_vel, tip_vel, dq, phase).
        first_contact_t: time of first contact [s] or None.
        match: the plan's share of the ball's velocity at contact (1: full match;
            less: a partial match within the robot's limits), for the title.
    """
    out_dir = Path(out_dir)
    t, phase = data["t"], data["phase"]
    paths = []
    struck = np.flatnonzero(np.asarray(data.get("body_gap", np.full(len(t), np.inf))) <= 0.0)
    body_t = float(t[struck[0]]) if len(struck) else None  # the ball's first touch of the body

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, c in enumerate(AXES):
        axes[0].plot(t, data["ball_pos"][:, i], label=f"p_{c}")
        axes[1].plot(t, data["ball_vel"][:, i], label=f"v_{c}")
    axes[0].set_ylabel("ball position [m]")
    axes[1].set_ylabel("ball velocity [m/s]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        _marks(ax, t, phase, first_contact_t, body_t)
        ax.legend(fontsize=8, loc="best")
        ax.grid(alpha=0.3)
    fig.suptitle("Ball kinematics")
    paths.append(_save(fig, out_dir / "ball.png"))

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, c in enumerate(AXES):
        axes[i].plot(t, data["ball_vel"][:, i], label="ball", lw=1.5)
        axes[i].plot(t, data["tip_vel"][:, i], label="paddle tip", lw=1.0, ls="--")
        axes[i].set_ylabel(f"v_{c} [m/s]")
        _marks(axes[i], t, phase, first_contact_t, body_t)
        axes[i].grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Ball vs paddle-tip velocity " + (
        "(equal at first contact)" if match >= 1.0 else
        f"(planned: the paddle at {100 * match:.0f} % of the ball's velocity at first contact)"))
    paths.append(_save(fig, out_dir / "velocity.png"))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for j in range(data["dq"].shape[1]):
        ax.plot(t, data["dq"][:, j], label=f"joint {j + 1}", lw=1.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint velocity [rad/s]")
    _marks(ax, t, phase, first_contact_t, body_t)
    ax.legend(fontsize=7, ncol=4)
    ax.grid(alpha=0.3)
    fig.suptitle("Joint velocities")
    paths.append(_save(fig, out_dir / "joints.png"))
    return paths


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
