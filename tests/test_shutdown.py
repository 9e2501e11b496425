"""SIGTERM and SIGINT, for real: ``eval`` and ``run`` in a subprocess stop promptly, end
every worker within 5 s and leave no temporary files; an old output folder survives."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import paddlecatch
from paddlecatch.output_folder import STAGE_PREFIX

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self") or sys.platform == "win32",
                                reason="needs POSIX signals and /proc")
SRC = str(Path(paddlecatch.__file__).resolve().parents[1])
WORKERS_GONE_S = 5.0


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a live process, None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text.rsplit(")", 1)[1].split()
    return fields[0], int(fields[1])


def _alive(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[0] not in ("Z", "X")  # a zombie is dead, awaiting its reaper


def _descendants(pid: int) -> set[int]:
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None:
                parents[int(entry)] = st[1]
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


class _Command:
    """The CLI in a subprocess of its own process group (as a shell starts it), its stderr
    read as it comes."""

    def __init__(self, argv, cwd) -> None:
        env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.proc = subprocess.Popen([sys.executable, "-m", "paddlecatch.cli", *argv], cwd=cwd,
                                     env=env, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True, start_new_session=True)
        self.pid = self.proc.pid
        self._err: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for chunk in iter(lambda: self.proc.stderr.read(64), ""):
            self._err.append(chunk)

    def err(self) -> str:
        return "".join(self._err)

    def poll(self):
        return self.proc.poll()

    def kill(self) -> None:
        self.proc.kill()

    def finish(self, timeout_s: float = 30.0) -> tuple[int, str]:
        code = self.proc.wait(timeout_s)
        self._reader.join(timeout_s)
        return code, self.err()


def _wait_for(condition, timeout_s: float, proc) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"exited early ({proc.poll()}): {proc.err()[-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("timed out waiting for the command to get going")
        time.sleep(0.05)


def _stages(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(STAGE_PREFIX)]


def _interrupt_eval(tmp_path, send, expected_code, after_throws: bool):
    """Start an evaluation, interrupt it with ``send`` once its workers are up (and, when
    ``after_throws``, once throws are done), check what it leaves."""
    out = tmp_path / "eval"
    proc = _Command(["eval", "--n", "400", "--jobs", "2", "--out", str(out)], tmp_path)
    workers = set()

    def started():  # both workers (and multiprocessing's helper) are up
        workers.update(_descendants(proc.pid))
        return len(workers) >= 2 and (not after_throws or "/400" in proc.err())

    _wait_for(started, 180, proc)
    time.sleep(0.5)
    workers |= _descendants(proc.pid)
    t0 = time.monotonic()
    send(proc)
    code, err = proc.finish()
    assert code == expected_code, err[-2000:]
    while any(_alive(p) for p in workers) and time.monotonic() - t0 < WORKERS_GONE_S:
        time.sleep(0.05)
    assert not [p for p in workers if _alive(p)], "workers left behind"
    assert "Traceback" not in err, err[-3000:]
    assert err.rstrip().splitlines()[-1].startswith("interrupted"), err[-500:]
    assert not _stages(tmp_path)
    assert out.exists() == after_throws, err[-2000:]
    if after_throws:  # a partial report: the throws done, marked so
        assert sorted(os.listdir(out)) == ["report.html", "report.json", "throws.csv"]
        report = json.loads((out / "report.json").read_text())
        assert report["partial"] is True and report["n_requested"] == 400
        assert 1 <= report["n"] < 400 and len(report["per_throw"]) == report["n"]
        assert [t["seed"] for t in report["per_throw"]] == list(range(report["n"]))
        assert "interrupted: a partial report" in err


def test_sigterm_ends_eval_and_every_worker_and_keeps_the_throws_done(tmp_path):
    _interrupt_eval(tmp_path, lambda p: os.kill(p.pid, signal.SIGTERM), 128 + signal.SIGTERM,
                    after_throws=True)


def test_ctrl_c_to_the_process_group_ends_eval_at_its_start_and_writes_nothing(tmp_path):
    _interrupt_eval(tmp_path, lambda p: os.killpg(p.pid, signal.SIGINT), 128 + signal.SIGINT,
                    after_throws=False)


def test_sigterm_during_run_leaves_no_temporary_folder_and_the_old_run(tmp_path):
    out = tmp_path / "D"
    out.mkdir()
    old = {"summary.json": b'{"outcome": "caught"}', "episode.npz": b"old", "ball.png": b"old"}
    for name, data in old.items():
        (out / name).write_bytes(data)
    proc = _Command(["run", "side", "--out", str(out)], tmp_path)
    _wait_for(lambda: bool(_stages(tmp_path)), 60, proc)
    time.sleep(0.5)
    os.kill(proc.pid, signal.SIGTERM)
    code, err = proc.finish()
    assert code == 128 + signal.SIGTERM, err[-2000:]
    assert "Traceback" not in err and err.rstrip().endswith("interrupted"), err[-2000:]
    assert not _stages(tmp_path)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old
