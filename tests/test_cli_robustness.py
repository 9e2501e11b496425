"""The command line on bad output paths, damaged run folders and odd arguments: exit 2 with
a one-line message naming the path or field, no traceback, nothing written where it should
not be; a reused output folder holds one run."""

import json
import os
import re
import sys

import numpy as np
import pytest

from paddlecatch import compile_notice
from paddlecatch.cli import main
from paddlecatch.output_folder import STAGE_PREFIX

HAS_PROC = os.path.isdir("/proc/self")


def _exits_2(argv, capsys, *words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 or err.startswith("usage:"), err
    for word in words:
        assert word in err, (word, err)
    return err


def _no_stage(folder):
    return not [p.name for p in folder.iterdir() if p.name.startswith(STAGE_PREFIX)]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A complete run folder (drop-down, no plots or replay)."""
    out = tmp_path_factory.mktemp("run") / "drop"
    assert main(["run", "--out", str(out), "--no-plots", "--no-replay"]) == 0
    return out


@pytest.fixture
def cache_home(tmp_path, monkeypatch):
    """A fresh user cache: the next run is a first run for the compile notice."""
    monkeypatch.setattr(compile_notice, "user_cache_dir", lambda: tmp_path / "cache" / "pc")
    return tmp_path / "cache" / "pc"


# --- output paths, checked before any work ------------------------------------------------

def test_run_out_a_regular_file(tmp_path, capsys):
    path = tmp_path / "notes.txt"
    path.write_text("mine")
    _exits_2(["run", "--out", str(path)], capsys, "--out", str(path), "not a folder")
    assert path.read_text() == "mine" and _no_stage(tmp_path)


@pytest.mark.skipif(not HAS_PROC, reason="needs /proc")
@pytest.mark.parametrize("argv", [["run", "--out", "/proc/paddlecatch-run"],
                                  ["eval", "--n", "2", "--out", "/proc/paddlecatch-eval"],
                                  ["urdf", "--out", "/proc/x.urdf"]])
def test_out_under_proc(argv, capsys):
    _exits_2(argv, capsys, "--out", "cannot write into /proc")


def test_eval_out_a_regular_file_fails_before_any_throw(tmp_path, capsys, monkeypatch):
    import importlib

    # the module (the package's own ``paddlecatch.evaluate`` is the API's function)
    monkeypatch.setattr(importlib.import_module("paddlecatch.evaluate"), "evaluate",
                        lambda *a, **k: pytest.fail("the throws ran before --out was checked"))
    path = tmp_path / "report"
    path.write_text("mine")
    _exits_2(["eval", "--n", "2", "--out", str(path)], capsys, str(path), "not a folder")
    assert path.read_text() == "mine"


def test_urdf_out_a_regular_file_that_is_no_urdf(tmp_path, capsys):
    """``urdf --out DIR`` writes a folder (URDF + meshes); a file of yours there is refused."""
    path = tmp_path / "notes"
    path.write_text("mine")
    _exits_2(["urdf", "--out", str(path)], capsys, str(path), "is a file, not a folder")
    assert path.read_text() == "mine"


def test_run_refuses_to_replace_a_users_folder(tmp_path, capsys):
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    _exits_2(["run", "--out", str(home), "--no-plots", "--no-replay"], capsys,
             str(home), "did not write (thesis.tex)")
    assert os.listdir(home) == ["thesis.tex"] and _no_stage(tmp_path)


# --- one run per folder ---------------------------------------------------------------------

def test_a_reused_folder_holds_the_second_run_only_and_the_notice_is_said_once(
        run_dir, tmp_path, capsys, cache_home):
    out = tmp_path / "D"
    out.mkdir()
    for name in ("episode.npz", "summary.json", "ball.png", "replay.html"):  # an older run
        (out / name).write_bytes((run_dir / name).read_bytes() if name != "ball.png"
                                 and name != "replay.html" else b"old")
    argv = ["run", "side", "--out", str(out), "--no-plots", "--no-replay"]
    assert main(argv) == 0
    assert compile_notice.MESSAGE in capsys.readouterr().err
    assert sorted(os.listdir(out)) == ["episode.csv", "episode.npz", "summary.json"]
    assert json.loads((out / "summary.json").read_text())["scenario"] == "side"
    assert main(argv) == 0
    assert compile_notice.MESSAGE not in capsys.readouterr().err
    assert _no_stage(tmp_path)


def test_a_run_that_fails_late_leaves_the_old_folder(run_dir, tmp_path, capsys, monkeypatch):
    import paddlecatch.recording

    out = tmp_path / "D"
    out.mkdir()
    before = {}
    for name in ("episode.npz", "summary.json"):
        before[name] = (run_dir / name).read_bytes()
        (out / name).write_bytes(before[name])

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(paddlecatch.recording, "save_episode", disk_full)
    with pytest.raises(OSError):
        main(["run", "side", "--out", str(out), "--no-plots", "--no-replay"])
    assert {n: (out / n).read_bytes() for n in os.listdir(out)} == before
    assert _no_stage(tmp_path)


# --- scenario names ---------------------------------------------------------------------------

@pytest.mark.parametrize("name, words", [
    ("../../evil", "is a path"), ("/tmp/evil", "is a path"), ("a\\\\b", "is a path"),
    ("", "is empty"), (".hidden", "starts with a dot"), ("..", "is a path"),
])
def test_a_scenario_name_is_a_plain_folder_name(name, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "throw.toml"
    path.write_text(f'name = "{name}"\n[ball]\np_world = [0.5, 0, 1.3]\nv_world = [0, 0, 0]\n')
    _exits_2(["run", "--scenario-file", str(path)], capsys, "name:", words, "letters, digits")
    assert sorted(os.listdir(tmp_path)) == ["throw.toml"]


# --- run folders that are damaged or not paddlecatch's ---------------------------------------

def _damage(kind, folder):
    npz, summary = folder / "episode.npz", folder / "summary.json"
    if kind == "truncated":
        npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    elif kind == "empty":
        npz.write_bytes(b"")
    elif kind == "foreign npz":
        np.savez(npz, x=np.zeros(3))
    elif kind == "no summary":
        summary.unlink()
    elif kind == "corrupt summary":
        summary.write_text('{"outcome": "caught", ')
    elif kind == "foreign summary":
        summary.write_text('{"hello": "world"}')
    elif kind == "no npz":
        npz.unlink()


DAMAGE = {"truncated": ("episode.npz", "damaged"), "empty": ("episode.npz", "damaged"),
          "foreign npz": ("episode.npz", "lacks"), "no summary": ("holds no summary.json",),
          "corrupt summary": ("summary.json", "damaged"),
          "foreign summary": ("summary.json", "lacks"), "no npz": ("holds no episode.npz",)}


@pytest.mark.parametrize("kind", DAMAGE)
@pytest.mark.parametrize("command", ["video", "view", "crosscheck"])
def test_a_damaged_run_folder_exits_2_in_every_reader(command, kind, run_dir, tmp_path,
                                                      capsys):
    folder = tmp_path / "run"
    folder.mkdir()
    for name in ("episode.npz", "summary.json"):
        (folder / name).write_bytes((run_dir / name).read_bytes())
    _damage(kind, folder)
    _exits_2([command, str(folder)], capsys, *DAMAGE[kind])
    assert not (folder / "episode.mp4").exists()


@pytest.mark.parametrize("command", ["video", "view", "crosscheck"])
def test_a_missing_run_folder(command, tmp_path, capsys):
    _exits_2([command, str(tmp_path / "nowhere")], capsys, "no such run folder")


# --- arguments --------------------------------------------------------------------------------

def test_eval_n_below_one_says_the_range(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", "--n", "-5"])
    assert exc.value.code == 2
    assert "must be >= 1, got -5" in capsys.readouterr().err


def test_a_bad_after_in_a_file_names_the_files_key(tmp_path, capsys):
    path = tmp_path / "t.toml"
    path.write_text("[ball]\np_world = [0.5, 0, 1.3]\nv_world = [0, 0, 0]\n"
                    "[controller]\nafter = 'juggle'\n")
    _exits_2(["run", "--scenario-file", str(path), "--out", str(tmp_path / "o")], capsys,
             "controller.after:", "hold, drop, roll, toss")
    assert not (tmp_path / "o").exists()


def test_eval_jobs_is_clamped_to_the_cores(tmp_path, capsys, monkeypatch):
    import importlib

    ev = importlib.import_module("paddlecatch.evaluate")  # the module, not the API's function

    seen = {}

    def fake_evaluate(n, seed, jobs, *args, **kwargs):
        seen["jobs"] = ev.worker_count(jobs, n)
        raise KeyboardInterrupt  # stop here: no throw is run

    monkeypatch.setattr(ev, "evaluate", fake_evaluate)
    assert main(["eval", "--n", "50", "--jobs", "1000", "--out", str(tmp_path / "e")]) == 130
    err = capsys.readouterr().err
    cores = ev.available_cores()
    assert f"--jobs 1000 is more than the {cores} cores; using {cores}" in err
    assert seen["jobs"] == cores
    assert ev.worker_count(None, 1) == 1 and ev.worker_count(3, 100) == min(3, cores)
    assert not (tmp_path / "e").exists() and _no_stage(tmp_path)


def test_the_progress_line_is_ended_before_anything_else(capsys):
    from paddlecatch.evaluate import _Progress

    bar = _Progress(10, 0.0)
    bar.show(3)
    bar.end_line()
    bar.end_line()
    err = capsys.readouterr().err
    assert err.startswith("\r[") and err.endswith("\n") and err.count("\n") == 1


def test_version_comes_from_the_package_metadata(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out.strip()
    assert out == f"paddlecatch {compile_notice.package_version()}"
    assert re.fullmatch(r"paddlecatch (\d+\.\d+\S*|unknown)", out)


def test_help_lists_every_command(capsys):
    from paddlecatch.cli import make_parser

    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    commands = make_parser()._subparsers._group_actions[0].choices
    for name in commands:
        assert re.search(rf"^\s+{name}\s", text, re.MULTILINE), name
    assert {"view", "video", "crosscheck"} <= set(commands)


# --- the first-run notice ---------------------------------------------------------------------

def test_the_compile_notice_is_keyed_by_what_numba_caches_on(cache_home, monkeypatch, capsys):
    assert compile_notice.first_run()
    assert compile_notice.announce()
    compile_notice.mark_compiled()
    assert not compile_notice.first_run() and not compile_notice.announce()
    assert compile_notice.MESSAGE in capsys.readouterr().err
    assert compile_notice.marker().parent == cache_home / "compiled"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache_home / "elsewhere"))
    assert compile_notice.first_run()  # another cache: compiled again
    sources = compile_notice.kernel_sources()
    assert any(p.name == "fast_rollout.py" for p in sources)
    assert all("njit" in p.read_text() for p in sources)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="XDG on Linux")
def test_the_user_cache_follows_xdg(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compile_notice.user_cache_dir() == tmp_path / "paddlecatch"
