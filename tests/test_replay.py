"""replay.html in headless Chromium, network blocked: robot drawn, scrubbing changes the picture.

The browser is driven over the Chrome DevTools protocol (a websocket, with the
``websockets`` package viser depends on). Needs Debian's ``chromium``; on a CPU
WebGL runs on SwiftShader (``--enable-unsafe-swiftshader``).
"""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
WIDTH, HEIGHT = 800, 600
LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:", "chrome", "devtools:")


def _chromium() -> str | None:
    env = os.environ.get("PADDLECATCH_CHROMIUM")
    if env:
        return env
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


class DevTools:
    """A minimal Chrome DevTools protocol client for one page."""

    def __init__(self, ws_url: str) -> None:
        from websockets.sync.client import connect

        self.ws = connect(ws_url, max_size=None, open_timeout=20)
        self.next_id = 0
        self.events: list[dict] = []

    def call(self, method: str, timeout: float = 60.0, **params) -> dict:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(0.1, deadline - time.monotonic())))
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def evaluate(self, expression: str, timeout: float = 60.0):
        result = self.call("Runtime.evaluate", timeout=timeout, expression=expression,
                           awaitPromise=True, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while not self.evaluate(expression):
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out waiting for {expression}")
            time.sleep(0.1)

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)

    def close(self) -> None:
        self.ws.close()


class Browser:
    """Headless Chromium with remote debugging; by default every non-file request fails."""

    def __init__(self, executable: str, profile_dir: Path, block_network: bool = True) -> None:
        offline = ["--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=http://127.0.0.1:9"]
        args = [
            executable, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
            "--no-first-run", "--disable-background-networking", "--disable-component-update",
            "--disable-sync", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
            f"--user-data-dir={profile_dir}", "--remote-debugging-port=0",
            *(offline if block_network else []), f"--window-size={WIDTH},{HEIGHT}", "about:blank",
        ]
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = profile_dir / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (port_file.exists() and len(port_file.read_text().split()) >= 2):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise RuntimeError("chromium did not start its DevTools server")
            time.sleep(0.1)
        self.port = int(port_file.read_text().split()[0])

    def page(self) -> DevTools:
        with urllib.request.urlopen(f"http://127.0.0.1:{self.port}/json/list", timeout=10) as r:
            targets = json.load(r)
        page = next(t for t in targets if t["type"] == "page")
        return DevTools(page["webSocketDebuggerUrl"])

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def open_replay(page: DevTools, html: Path, t: float) -> None:
    """Load ``html`` at episode time ``t`` with the network blocked."""
    page.call("Network.enable")
    page.call("Network.setBlockedURLs", urls=["http://*", "https://*", "ws://*", "wss://*"])
    page.call("Page.enable")
    page.call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT,
              deviceScaleFactor=1, mobile=False)
    page.call("Page.navigate", url=f"{html.resolve().as_uri()}#t={t}")
    page.wait_for(f"window.paddlecatchReplay && window.paddlecatchReplay.seekedTo === {t}")
    # Close viser's "software WebGL" notice: it would cover part of the picture.
    page.evaluate("document.querySelectorAll('.mantine-Notification-closeButton')"
                  ".forEach(b => b.click()); true")


def settle(page: DevTools, frames: int = 30) -> None:
    """Let the renderer draw ``frames`` animation frames."""
    page.evaluate(
        f"new Promise(r => {{ let n = {frames}; (function f() {{ --n > 0 ? "
        "requestAnimationFrame(f) : r(true); })(); })")


def seek(page: DevTools, t: float) -> None:
    page.evaluate(f"location.hash = 't={t}'; true")
    page.wait_for(f"window.paddlecatchReplay.seekedTo === {t}")
    settle(page)


def canvas_rect(page: DevTools) -> tuple[float, float, float, float]:
    """(left, top, width, height) of the 3-D view's canvas [CSS px] (the largest canvas)."""
    return tuple(page.evaluate(
        "(() => { const r = [...document.querySelectorAll('canvas')]"
        ".map(c => c.getBoundingClientRect()).sort((a, b) => b.width * b.height - a.width "
        "* a.height)[0]; return [r.left, r.top, r.width, r.height]; })()"))


def project(camera: dict, p_world: np.ndarray, rect: tuple) -> tuple[int, int]:
    """Pixel (column, row) of world point ``p_world`` for a look-at camera, z up.

    ``rect``: (left, top, width, height) of the canvas [px]; ``camera["fov"]`` is vertical.
    """
    left, top, width, height = rect
    eye, target = np.asarray(camera["position"]), np.asarray(camera["look_at"])
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = np.asarray(p_world) - eye
    x, y, z = d @ right, d @ up, d @ forward
    f = 0.5 * height / np.tan(0.5 * camera["fov"])
    return (round(float(left + 0.5 * width + f * x / z)),
            round(float(top + 0.5 * height - f * y / z)))


def non_local_requests(page: DevTools) -> list[str]:
    urls = [e["params"]["request"]["url"] for e in page.events
            if e.get("method") == "Network.requestWillBeSent"]
    return [u for u in urls if not u.startswith(LOCAL_SCHEMES)]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.configure import build_system
    from paddlecatch.episode import run_episode
    from paddlecatch.outcome import summarize
    from paddlecatch.recording import save_episode

    out = tmp_path_factory.mktemp("run")
    system = build_system()
    episode = run_episode(system, get_scenario("drop-down"), max_duration=0.6)
    save_episode(episode, summarize(episode), out)
    return out


@pytest.fixture(scope="module")
def replay(run_dir) -> Path:
    from paddlecatch.viz.replay import write_replay

    return write_replay(run_dir)


def test_replay_is_self_contained(replay):
    text = replay.read_text(encoding="utf-8")
    assert 0.5e6 < len(text) < 8e6
    assert "window.__VISER_EMBED_DATA__" in text and "paddlecatchReplay" in text
    for attr in ("src=\"http", "href=\"http", "src='http", "href='http"):
        assert attr not in text


def test_browser_draws_robot_and_scrubbing_changes_picture(replay, run_dir, tmp_path):
    chromium = _chromium()
    if chromium is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium)")
    from paddlecatch.recording import load_episode

    data, _ = load_episode(run_dir)
    t_a, t_b = 0.05, 0.45
    browser = Browser(chromium, tmp_path / "profile")
    try:
        page = browser.page()
        open_replay(page, replay, t_a)
        settle(page)
        shot_a = page.screenshot()
        camera = page.evaluate("window.paddlecatchReplay.camera")
        rect = canvas_rect(page)
        seek(page, t_b)
        shot_b = page.screenshot()
        blocked = non_local_requests(page)
        page.close()
    finally:
        browser.close()
    if os.environ.get("PADDLECATCH_SHOTS"):
        from PIL import Image

        folder = Path(os.environ["PADDLECATCH_SHOTS"])
        folder.mkdir(parents=True, exist_ok=True)
        for name, shot in (("replay_t_a.png", shot_a), ("replay_t_b.png", shot_b)):
            Image.fromarray(shot.astype(np.uint8)).save(folder / name)

    assert blocked == [], f"replay.html tried to reach the network: {blocked}"
    h, w, _ = shot_a.shape
    background = np.median(np.vstack([shot_a[:8, :8].reshape(-1, 3),
                                      shot_a[:8, -8:].reshape(-1, 3)]), axis=0)
    # The robot's column (links 0-3 stand on the base whatever q is) must be drawn.
    for z in (0.1, 0.25):
        col, row = project(camera, np.array([0.0, 0.0, z]), rect)
        assert 5 <= col < w - 5 and 5 <= row < h - 5, "the robot's base is outside the picture"
        patch = shot_a[row - 4:row + 5, col - 4:col + 5].reshape(-1, 3)
        assert np.abs(patch - background).sum(axis=1).mean() > 30, (
            f"nothing drawn at the robot's base (pixel {col}, {row})")
    # The ball (yellow) is drawn where it is at t_a.
    k = int(np.searchsorted(data["t"], t_a))
    col, row = project(camera, data["ball_pos"][k], rect)
    patch = shot_a[row - 2:row + 3, col - 2:col + 3].reshape(-1, 3).mean(axis=0)
    assert patch[0] > 120 and patch[1] > 120 and patch[2] < 110, f"no ball at {col}, {row}"
    # The paddle's disc (red) is drawn where the tip is at t_a.
    col, row = project(camera, data["tip_pos"][k], rect)
    red = np.median(shot_a[row - 4:row + 5, col - 4:col + 5].reshape(-1, 3), axis=0)
    assert red[0] > red[1] + 60 and red[0] > red[2] + 60, f"no paddle at {col}, {row}: {red}"
    # The predicted path (blue) passes where the ball will be later.
    path = data["predicted_ball_pos"]
    for p_world in path[[len(path) // 12, len(path) // 8]]:
        col, row = project(camera, p_world, rect)
        patch = shot_a[row - 3:row + 4, col - 3:col + 4].reshape(-1, 3)
        assert (patch[:, 2] > patch[:, 0] + 60).any(), f"no predicted path at {col}, {row}"
    # Scrubbing to t_b moves the robot and the ball: the pictures differ.
    changed = np.abs(shot_a - shot_b).sum(axis=2) > 30
    assert changed.mean() > 0.002, f"only {changed.mean():.4%} of pixels changed"


def test_viewer_slider_moves_the_scene(run_dir):
    from paddlecatch.recording import load_episode
    from paddlecatch.viz.replay import quiet_server
    from paddlecatch.viz.viewer import TimelineViewer

    data, _ = load_episode(run_dir)
    server = quiet_server()
    try:
        viewer = TimelineViewer(server, run_dir)
        for t in (0.0, 0.3):
            viewer.slider.value = t
            k = int(np.searchsorted(data["t"], t - 5e-4))
            assert np.allclose(viewer.scene.ball.position, data["ball_pos"][k], atol=1e-6)
            assert np.allclose(viewer.scene.tip.position, data["tip_pos"][k], atol=1e-6)
        viewer.playing.value = True
        viewer.tick(0.4)  # 0.4 s of wall time at the default 0.25x: 0.1 s of episode time
        assert viewer.slider.value == pytest.approx(0.4, abs=1e-3)
    finally:
        server.stop()
