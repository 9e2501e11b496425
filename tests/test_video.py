"""episode.mp4: one frame per 1/(fps * slow_motion) s of the episode, and the picture moves."""

from __future__ import annotations

import numpy as np
import pytest

from paddlecatch.exceptions import ConfigError

FPS = 30
SIZE = (640, 480)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.configure import build_system
    from paddlecatch.episode import run_episode
    from paddlecatch.outcome import summarize
    from paddlecatch.recording import save_episode

    out = tmp_path_factory.mktemp("run")
    episode = run_episode(build_system(), get_scenario("drop-down"), max_duration=0.6)
    save_episode(episode, summarize(episode), out)
    return out


@pytest.fixture(scope="module")
def video(run_dir):
    # Skips only without an offscreen GL; a missing mujoco / imageio-ffmpeg fails the test.
    from paddlecatch.viz.video import RenderingUnavailable, render_video

    try:
        return render_video(run_dir, fps=FPS, size=SIZE, slow_motion=1.5)
    except RenderingUnavailable as exc:
        pytest.skip(f"no offscreen OpenGL: {exc}")


def _frames(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in reader]
    return meta, frames


def test_video_frame_count_size_and_motion(video, run_dir):
    from paddlecatch.recording import load_episode
    from paddlecatch.viz.video import frame_times

    data, _ = load_episode(run_dir)
    meta, frames = _frames(video)
    duration = data["t"][-1] - data["t"][0]
    expected = len(frame_times(data["t"][0], data["t"][-1], FPS, 1.5))
    assert expected == int(np.floor(duration * FPS * 1.5 + 1e-9)) + 1
    assert len(frames) == expected
    assert meta["fps"] == pytest.approx(FPS)
    assert tuple(meta["size"]) == SIZE
    first, middle, last = (frames[i].astype(int) for i in (0, len(frames) // 2, -1))
    assert first.std() > 10, "the first frame is blank"
    for a, b in ((first, middle), (middle, last)):
        assert (np.abs(a - b).sum(axis=2) > 40).mean() > 0.002, "consecutive views do not differ"


def test_video_rejects_bad_options(run_dir):
    from paddlecatch.viz.video import render_video

    with pytest.raises(ConfigError, match="size"):
        render_video(run_dir, size=(641, 480))
    with pytest.raises(ConfigError, match="fps"):
        render_video(run_dir, fps=0)
    with pytest.raises(ConfigError, match="slow_motion"):
        render_video(run_dir, slow_motion=float("nan"))


def test_missing_gl_names_the_debian_packages(monkeypatch):
    from paddlecatch.viz import video

    monkeypatch.setattr(video, "_probe", lambda backend: f"{backend} not found")
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delitem(__import__("sys").modules, "mujoco", raising=False)
    with pytest.raises(video.RenderingUnavailable) as info:
        video.select_gl_backend()
    message = str(info.value)
    for package in ("libegl1", "libegl-mesa0", "libgl1-mesa-dri", "libosmesa6"):
        assert package in message
    assert set(info.value.errors) == {"egl", "osmesa"}
