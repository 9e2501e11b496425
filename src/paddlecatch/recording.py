"""Save and load episode files (versioned): ``episode.npz``, ``episode.csv``, ``summary.json``.

Files are written to temporary names and renamed when complete, so a failed
run never leaves a half-written file behind.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

from paddlecatch.episode import Episode
from paddlecatch.exceptions import RecordingError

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
    if ep.sensing is not None:  # camera sensing: its frames, estimates and plans
        for name in SENSING_ARRAYS:
            data[f"sensing_{name}"] = np.asarray(getattr(ep.sensing, name))
    return data


SENSING_ARRAYS = ("frame_t", "frame_t_capture", "frame_p", "frame_accepted", "estimate",
                  "covariance", "true_p", "true_v", "plan_t", "plan_adopted",
                  "plan_intercept_t", "plan_intercept_p", "plan_intercept_v", "plan_ms")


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


#: arrays every reader of a run folder needs, with their shapes (None: the row count)
REQUIRED_ARRAYS = {
    "t": (None,), "q": (None, 7), "dq": (None, 7), "tip_pos": (None, 3), "tip_vel": (None, 3),
    "tip_rot": (None, 3, 3), "ball_pos": (None, 3), "ball_vel": (None, 3),
    "ball_spin": (None, 3), "phase": (None,), "contact": (None,),
}
#: summary.json fields every reader needs
REQUIRED_SUMMARY = ("outcome", "ball_radius", "paddle_radius", "paddle_thickness")
_NUMBER = (int, float)
#: what reading a truncated, empty or foreign .npz raises
DAMAGED_ZIP = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error)


def _load_arrays(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: np.asarray(npz[k]) for k in npz.files}
    except FileNotFoundError:
        raise RecordingError(path.parent, f"holds no {NPZ_NAME} (a folder written by "
                             "paddlecatch run)") from None
    except DAMAGED_ZIP as exc:
        raise RecordingError(path, "damaged, not a complete episode file "
                             f"({exc or type(exc).__name__})") from None
    if not isinstance(data, dict) or not data:
        raise RecordingError(path, "damaged, holds no arrays")
    missing = [k for k in REQUIRED_ARRAYS if k not in data]
    if missing:
        raise RecordingError(path, f"lacks {', '.join(missing)} (not written by paddlecatch run)")
    n = len(data["t"]) if data["t"].ndim == 1 else -1
    if n < 2:
        raise RecordingError(path, f"t has shape {data['t'].shape}, not (N,) with N >= 2")
    for key, shape in REQUIRED_ARRAYS.items():
        want = tuple(n if s is None else s for s in shape)
        if data[key].shape != want:
            raise RecordingError(path, f"{key} has shape {data[key].shape}, not {want}")
        if key != "contact" and not np.issubdtype(data[key].dtype, np.number):
            raise RecordingError(path, f"{key} holds {data[key].dtype}, not numbers")
    if "predicted_ball_pos" in data:
        pred = data["predicted_ball_pos"]
        if pred.ndim != 2 or pred.shape[1:] != (3,):
            raise RecordingError(path, f"predicted_ball_pos has shape {pred.shape}, not (M, 3)")
    else:
        data["predicted_ball_pos"] = np.zeros((0, 3))
    return data


def _load_summary(path: Path) -> dict:
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecordingError(path.parent, f"holds no {SUMMARY_NAME} (a folder written by "
                             "paddlecatch run)") from None
    except (OSError, ValueError) as exc:  # UnicodeDecodeError is a ValueError
        raise RecordingError(path, f"damaged, not JSON ({exc})") from None
    if not isinstance(summary, dict):
        raise RecordingError(path, "holds no JSON object (not written by paddlecatch run)")
    missing = [k for k in REQUIRED_SUMMARY if k not in summary]
    if missing:
        raise RecordingError(path, f"lacks {', '.join(missing)} (not written by paddlecatch run)")
    if not isinstance(summary["outcome"], str):
        raise RecordingError(path, f"outcome is {summary['outcome']!r}, not a name")
    for key in REQUIRED_SUMMARY[1:]:
        value = summary[key]
        if isinstance(value, bool) or not isinstance(value, _NUMBER) or not value > 0:
            raise RecordingError(path, f"{key} is {value!r}, not a positive number [m]")
    return summary


def load_episode(out_dir: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """Arrays of ``episode.npz`` and the ``summary.json`` dict from a run folder, checked.

    Raises:
        RecordingError: the folder is missing, not a run folder, or its files are
            damaged (naming the file and what is wrong).
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise RecordingError(out, "no such run folder" if not out.exists() else
                             "not a folder (a run folder written by paddlecatch run)")
    data = _load_arrays(out / NPZ_NAME)
    summary = _load_summary(out / SUMMARY_NAME)
    return data, summary
