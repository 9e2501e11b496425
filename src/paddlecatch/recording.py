"""Save and load episode files (versioned): ``episode.npz``, ``episode.csv``, ``summary.json``.

Files are written to temporary names and renamed when complete, so a failed
run never leaves a half-written file behind.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from paddlecatch.episode import Episode

NPZ_NAME, CSV_NAME, SUMMARY_NAME = "episode.npz", "episode.csv", "summary.json"


def episode_arrays(ep: Episode) -> dict[str, np.ndarray]:
    """The arrays of ``episode.npz``: the recorded rows plus the plan's geometry."""
    data = {name: np.asarray(getattr(ep, name)) for name in Episode.ARRAYS}
    data["predicted_ball_pos"] = ep.plan.path[:, :3].copy()
    plan = ep.plan.plan
    data["intercept_p"] = plan.p_ball.copy() if plan else np.full(3, np.nan)
    data["intercept_tip"] = plan.p_tip.copy() if plan else np.full(3, np.nan)
    data["intercept_normal"] = plan.n_c.copy() if plan else np.full(3, np.nan)
    data["intercept_t"] = np.array(plan.t_c if plan else np.nan)
    return data


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def csv_table(data: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    """Header and (N, M) table of the per-step arrays, one row per ms."""
    cols, names = [], []
    for key in ("t", "q", "dq", "tip_pos", "tip_vel", "tip_rot", "ball_pos", "ball_vel",
                "phase", "contact"):
        value = np.asarray(data[key], dtype=float).reshape(len(data["t"]), -1)
        cols.append(value)
        if value.shape[1] == 1:
            names.append(key)
        elif key in ("q", "dq"):
            names += [f"{key}{i + 1}" for i in range(value.shape[1])]
        elif key == "tip_rot":
            names += [f"tip_rot_{i}{j}" for i in range(3) for j in range(3)]
        else:
            names += [f"{key}_{c}" for c in "xyz"]
    return names, np.hstack(cols)


def save_episode(ep: Episode, summary: dict, out_dir: str | Path) -> list[Path]:
    """Write ``episode.npz``, ``episode.csv`` and ``summary.json`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = episode_arrays(ep)
    paths = [out / NPZ_NAME, out / CSV_NAME, out / SUMMARY_NAME]

    def write_npz(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **data)

    def write_csv(tmp: Path) -> None:
        names, table = csv_table(data)
        np.savetxt(tmp, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")

    def write_summary(tmp: Path) -> None:
        tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")

    for path, write in zip(paths, (write_npz, write_csv, write_summary)):
        _atomic_write(path, write)
    return paths


def load_episode(out_dir: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """Arrays of ``episode.npz`` and the ``summary.json`` dict from a run folder."""
    out = Path(out_dir)
    with np.load(out / NPZ_NAME) as npz:
        data = {k: npz[k] for k in npz.files}
    summary = json.loads((out / SUMMARY_NAME).read_text())
    return data, summary
