"""Output folders and files: checked before any work, swapped in whole, never a user's folder."""

import os

import pytest

from paddlecatch.exceptions import ConfigError
from paddlecatch.output_file import staged_file
from paddlecatch.output_folder import OWN_FILES, STAGE_PREFIX, check_replaceable, staged


def _run_folder(path, *extra):
    path.mkdir(parents=True)
    for name in ("episode.npz", "summary.json", "ball.png", "replay.html", *extra):
        (path / name).write_text("old")
    return path


def _no_stage_left(folder):
    return not [p for p in folder.iterdir() if p.name.startswith(STAGE_PREFIX)]


def test_the_writers_names_are_known_as_paddlecatch_files():
    from paddlecatch.eval_table import THROWS_NAME
    from paddlecatch.evaluate import REPORT_NAME
    from paddlecatch.recording import CSV_NAME, NPZ_NAME, SUMMARY_NAME
    from paddlecatch.sweep import SWEEP_CSV, SWEEP_HTML
    from paddlecatch.viz.eval_report import REPORT_HTML
    from paddlecatch.viz.replay import REPLAY_NAME
    from paddlecatch.viz.video import VIDEO_NAME

    names = {REPORT_NAME, CSV_NAME, NPZ_NAME, SUMMARY_NAME, REPLAY_NAME, VIDEO_NAME,
             "ball.png", "velocity.png", "joints.png", THROWS_NAME, REPORT_HTML, SWEEP_CSV,
             SWEEP_HTML}
    assert names == set(OWN_FILES)


def test_commit_swaps_the_whole_folder_in(tmp_path):
    out = _run_folder(tmp_path / "run")
    with staged(out) as stage:
        assert stage.path.parent == tmp_path and stage.path.name.startswith(STAGE_PREFIX)
        (stage.path / "summary.json").write_text("new")
        stage.commit()
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]  # no old plots
    assert (out / "summary.json").read_text() == "new"
    assert _no_stage_left(tmp_path)


def test_a_failed_run_leaves_the_old_folder_and_no_stage(tmp_path):
    out = _run_folder(tmp_path / "run")
    with pytest.raises(RuntimeError), staged(out) as stage:
        (stage.path / "summary.json").write_text("new")
        raise RuntimeError("the run failed")
    assert (out / "summary.json").read_text() == "old" and (out / "ball.png").exists()
    assert _no_stage_left(tmp_path)


def test_missing_parents_are_created_and_removed_again_when_nothing_is_committed(tmp_path):
    out = tmp_path / "a" / "b" / "run"
    with staged(out) as stage:
        assert stage.path.parent == tmp_path / "a" / "b"
    assert not (tmp_path / "a").exists()
    with staged(out) as stage:
        (stage.path / "report.json").write_text("{}")
        stage.commit()
    assert (out / "report.json").exists() and _no_stage_left(out.parent)


@pytest.mark.parametrize("files, words", [
    (["notes.txt"], "did not write (notes.txt)"),
    (["summary.json", "thesis.tex"], "did not write (thesis.tex)"),
    (["episode.csv"], "holds no run"),
])
def test_a_folder_paddlecatch_did_not_write_is_never_replaced(tmp_path, files, words):
    out = tmp_path / "mine"
    out.mkdir()
    for name in files:
        (out / name).write_text("precious")
    with pytest.raises(ConfigError, match="--out") as exc, staged(out):
        pass
    assert words in str(exc.value) and str(out) in str(exc.value)
    assert sorted(p.name for p in out.iterdir()) == sorted(files)
    assert _no_stage_left(tmp_path)


def test_replaceable_folders(tmp_path):
    check_replaceable(tmp_path / "new")
    (tmp_path / "empty").mkdir()
    check_replaceable(tmp_path / "empty")
    check_replaceable(_run_folder(tmp_path / "run", ".episode.npz.tmp", "episode.mp4"))
    (tmp_path / "eval").mkdir()
    (tmp_path / "eval" / "report.json").write_text("{}")
    check_replaceable(tmp_path / "eval")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match="is not a folder"):
        check_replaceable(tmp_path / "file")


def test_the_current_folder_and_the_root_are_refused(tmp_path, monkeypatch):
    run = _run_folder(tmp_path / "run")
    monkeypatch.chdir(run)
    with pytest.raises(ConfigError, match="current folder"):
        check_replaceable(run)
    with pytest.raises(ConfigError, match="root folder"):
        check_replaceable(type(tmp_path)(tmp_path.anchor))


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc")
def test_an_unwritable_parent_is_refused_before_any_work():
    with (pytest.raises(ConfigError, match="cannot write into /proc"),
          staged("/proc/paddlecatch-run")):
        pytest.fail("no stage under /proc")


def test_staged_file_is_renamed_on_success_and_removed_on_failure(tmp_path):
    path = tmp_path / "sub" / "robot.urdf"
    with pytest.raises(RuntimeError), staged_file(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError
    assert not (tmp_path / "sub").exists()
    with staged_file(path) as tmp:
        assert tmp.parent == path.parent
        tmp.write_text("<robot/>")
    assert path.read_text() == "<robot/>" and os.listdir(path.parent) == ["robot.urdf"]
    with pytest.raises(ConfigError, match="is a folder"), staged_file(tmp_path):
        pass
