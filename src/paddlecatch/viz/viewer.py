"""``paddlecatch view DIR``: a live viser viewer of a run with a time slider.

The scene is the one of ``replay.html`` (:class:`~paddlecatch.viz.replay.ReplayScene`);
the side panel has a time slider [s], play/pause, a playback speed and the
phase and contact at the shown time. Serves on 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from paddlecatch.exceptions import ConfigError
from paddlecatch.recording import load_episode
from paddlecatch.viz.replay import (
    ReplayScene,
    frame_indices,
    phase_name,
    require_viser,
    set_camera,
)

SPEEDS = ("0.1x", "0.25x", "0.5x", "1x", "2x")
TICK_S = 1.0 / 30.0  # wall-clock period of the playback loop [s]


class TimelineViewer:
    """A run on a viser server, driven by a time slider.

    Args:
        server: a ``viser.ViserServer``.
        run_dir: the run folder.
    """

    def __init__(self, server, run_dir: str | Path) -> None:
        data, summary = load_episode(run_dir)
        self.t = data["t"]
        self.data = data
        self.scene = ReplayScene(server, data, summary, frame_indices(self.t))
        set_camera(server, self.scene.framing)
        self._lock = threading.Lock()
        gui = server.gui
        gui.add_markdown(f"**{summary.get('scenario', 'run')}** - {summary.get('outcome', '')}")
        self.slider = gui.add_slider("time [s]", min=float(self.t[0]), max=float(self.t[-1]),
                                     step=0.001, initial_value=float(self.t[0]))
        self.playing = gui.add_checkbox("play", initial_value=False)
        self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="0.25x")
        self.status = gui.add_text("phase", initial_value="", disabled=True)
        self.slider.on_update(lambda _event: self.show_time(self.slider.value))
        self.show_time(float(self.t[0]))

    def show_time(self, t: float) -> None:
        """Show the recording row nearest to episode time ``t`` [s]."""
        row = int(np.clip(np.searchsorted(self.t, t - 5e-4), 0, len(self.t) - 1))
        with self._lock:
            self.scene.show(row)
            phase = phase_name(self.data["phase"][row])
            self.status.value = phase + (" - contact" if self.data["contact"][row] else "")

    def tick(self, dt_wall: float) -> None:
        """Advance the slider by ``dt_wall`` [s] of wall time when playing (loops)."""
        if not self.playing.value:
            return
        t = self.slider.value + dt_wall * float(self.speed.value.rstrip("x"))
        if t > self.t[-1]:
            t = float(self.t[0])
        self.slider.value = round(t, 3)


def serve(run_dir: str | Path, host: str = "127.0.0.1", port: int = 8080) -> None:
    """Serve the run in ``run_dir`` at http://host:port until Ctrl-C.

    Args:
        run_dir: a run folder (as written by ``paddlecatch run``).
        host: interface to listen on (127.0.0.1: this machine only).
        port: TCP port (viser moves to the next free one if it is taken).

    Raises:
        ConfigError: a port outside [1, 65535].
        MissingDependency: viser / yourdfpy not installed.
    """
    if not 1 <= int(port) <= 65535:
        raise ConfigError("port", f"got {port!r}", "an integer in [1, 65535]")
    viser = require_viser()
    server = viser.ViserServer(host=host, port=int(port))
    try:
        viewer = TimelineViewer(server, run_dir)
        last = time.monotonic()
        while True:
            time.sleep(TICK_S)
            now = time.monotonic()
            viewer.tick(now - last)
            last = now
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
