"""Evaluation reports: report.json's schema, throws.csv, report.html (in headless Chromium),
config files, sweeps, and the Ray backend against the process pool."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from paddlecatch.cli import main
from paddlecatch.eval_table import COLUMNS, read_throws
from paddlecatch.output_folder import STAGE_PREFIX, check_replaceable

ROOT = Path(__file__).resolve().parents[1]
EVAL_EXAMPLE = ROOT / "examples" / "eval_gentle.toml"
SWEEP_EXAMPLE = ROOT / "examples" / "sweep_gentle.toml"
N = 200
# a throw's figures that must not depend on where it ran (planning_ms is a wall time)
DETERMINISTIC = ("seed", "outcome", "reason", "contacts", "bounces", "mismatch", "offset",
                 "limits", "p0", "v0", "arrival", "arrival_p", "arrival_speed", "intercept_t")


@pytest.fixture(scope="module")
def eval_dir(tmp_path_factory):
    """``eval --n 200`` (human-like throws, the default)."""
    out = tmp_path_factory.mktemp("eval") / "eval"
    assert main(["eval", "--n", str(N), "--out", str(out)]) == 0
    return out


def test_report_json_has_units_version_date_and_parameters(eval_dir):
    r = json.loads((eval_dir / "report.json").read_text())
    assert r["schema"] == "paddlecatch-eval-report" and r["format_version"] == 2
    assert r["version"] and r["date_utc"].endswith("+00:00")
    assert r["units"]["contact_offset"] == "m" and r["units"]["planning_ms"] == "ms"
    p = r["parameters"]
    assert (p["robot"], p["throws"], p["n"], p["first_seed"], p["backend"]) == (
        "ideal", "human", N, 0, "processes")
    assert p["throw_ranges"]["speed_range"] == [3.0, 7.0] and p["overrides"] == {}
    assert sum(r["counts"].values()) == N == len(r["per_throw"])  # the old keys stay


def test_throws_csv_has_a_row_per_throw(eval_dir):
    r = json.loads((eval_dir / "report.json").read_text())
    rows = read_throws(eval_dir / "throws.csv")
    assert len(rows) == N and list(rows[0]) == list(COLUMNS)
    assert [int(row["seed"]) for row in rows] == list(range(N))
    for row, t in zip(rows, r["per_throw"]):
        assert row["outcome"] == t["outcome"] and row["reason"] == t["reason"]
        assert float(row["p0_z_m"]) == t["p0"][2]
        assert float(row["worst_limit_ratio"]) == t["limits"]
        assert (row["mismatch_m_s"] == "") == (t["mismatch"] is None)
        assert row["arrival"] in ("intercept", "closest")


def _images_in_chromium(html_path: Path, profile: Path) -> list[list]:
    """[id, complete, naturalWidth, naturalHeight] of every image of the page, opened in
    headless Chromium with the network blocked (skips when Chromium is missing)."""
    from test_replay import Browser, _chromium, non_local_requests

    chromium = _chromium()
    if chromium is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium)")
    browser = Browser(chromium, profile)
    try:
        page = browser.page()
        page.call("Network.enable")
        page.call("Page.enable")
        page.call("Page.navigate", url=html_path.resolve().as_uri())
        page.wait_for("document.readyState === 'complete'")
        images = page.evaluate("[...document.images].map(i => [i.id, i.complete, "
                               "i.naturalWidth, i.naturalHeight])")
        blocked = non_local_requests(page)
        page.close()
    finally:
        browser.close()
    assert blocked == []
    for name, complete, width, height in images:
        assert complete and width > 200 and height > 150, (name, width, height)
    return images


def test_report_html_shows_its_plots_in_chromium(eval_dir, tmp_path):
    from paddlecatch.viz.eval_report import PLOTS

    html = (eval_dir / "report.html").read_text()
    assert "http://" not in html and "https://" not in html and "<script" not in html
    for name in PLOTS:
        assert f'id="{name}"' in html
    images = _images_in_chromium(eval_dir / "report.html", tmp_path / "profile")
    assert [i[0] for i in images] == list(PLOTS)


def test_a_config_file_sets_the_evaluation_and_flags_win(tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["eval", "--config", str(EVAL_EXAMPLE), "--n", "2", "--out", str(out)]) == 0
    r = json.loads((out / "report.json").read_text())
    p = r["parameters"]
    assert r["n"] == 2 and p["throws"] == "gentle" and p["slowdown_s"] == 0.3
    assert p["overrides"] == {"physics": {"stickiness": 0.1}}
    assert p["throw_ranges"]["flight_time_range"] == [0.25, 0.35]
    assert p["config"] == EVAL_EXAMPLE.read_text() and p["config_file"] == str(EVAL_EXAMPLE)
    for row in read_throws(out / "throws.csv"):
        z_face = 0.45 + 0.0335 + 0.0075
        assert 0.05 - 1e-9 <= float(row["p0_z_m"]) - z_face <= 0.1 + 1e-9  # height_range


@pytest.mark.parametrize("text, words", [
    ("[evals]\nn = 3\n", ("evals", "unknown field", "eval, throws")),
    ("[eval]\nsamples = 3\n", ("eval.samples", "unknown field", "n, seed")),
    ("[eval]\nn = 0\n", ("eval.n", "an integer >= 1")),
    ("[eval]\nbackend = 'dask'\n", ("eval.backend", "processes, ray")),
    ("[physics]\nstickyness = 0.1\n", ("physics.stickyness", "unknown field")),
    ("[physics]\nstickiness = 9.0\n", ("physics.stickiness", "[0.0, 5.0]")),
    ("[throws]\nspeed = [1, 2]\n", ("throws.speed", "speed_range")),
    ("[throws]\nspeed_range = [5, 2]\n", ("throws.speed_range", "low <= high")),
    ("[eval]\nthrows = 'gentle'\n[throws]\nheight_range = [0.0, 0.5]\n",
     ("throws.height_range", "within the default")),
    ("[eval]\nrobot = 'kuka'\n", ("robot",)),
    ("[eval]\nn = \n", ("not valid TOML",)),
])
def test_a_bad_config_exits_2_naming_the_key(text, words, tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(text)
    assert main(["eval", "--config", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, (word, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


@pytest.mark.parametrize("text, words", [
    ("[eval]\nn = 2\n", ("sweep", "missing or empty")),
    ("[sweep]\nwind = [1, 2]\n", ("sweep.wind", "not an axis")),
    ("[sweep]\nphysics.stickiness = 0.1\n", ("sweep.physics.stickiness", "non-empty list")),
    ("[sweep]\nphysics.stickiness = [0.1, 7.0]\n", ("sweep.physics.stickiness", "[0.0, 5.0]")),
])
def test_a_bad_sweep_exits_2_naming_the_axis(text, words, tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert main(["sweep", "--config", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, (word, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_a_2x2_sweep_writes_its_table_plot_and_every_point(tmp_path, capsys):
    from paddlecatch.viz.sweep_report import PLOTS

    out = tmp_path / "sweep"
    assert main(["sweep", "--config", str(SWEEP_EXAMPLE), "--n", "2", "--out", str(out)]) == 0
    rows = read_throws(out / "sweep.csv")  # any CSV with a header
    assert [(r["physics.stickiness"], r["paddle.restitution"]) for r in rows] == [
        ("0.05", "0.3"), ("0.05", "0.7"), ("0.2", "0.3"), ("0.2", "0.7")]
    html = (out / "sweep.html").read_text()
    for name in PLOTS:
        assert f'id="{name}"' in html and "data:image/png;base64," in html
    for r in rows:
        report = json.loads((out / r["report"]).read_text())
        assert report["n"] == int(r["n"]) == 2
        assert float(r["share_caught"]) == report["share_caught"]
        point = report["parameters"]["sweep_point"]
        assert point == {"physics.stickiness": float(r["physics.stickiness"]),
                         "paddle.restitution": float(r["paddle.restitution"])}
        assert report["parameters"]["overrides"] == {
            "physics": {"stickiness": point["physics.stickiness"]},
            "paddle": {"restitution": point["paddle.restitution"]}}
        assert (out / r["report"]).with_name("throws.csv").exists()
    assert "caught" in capsys.readouterr().out
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(STAGE_PREFIX)]
    check_replaceable(out)  # a rerun may replace the sweep folder whole (it is paddlecatch's)
    from test_replay import _chromium

    if _chromium() is not None:  # (the report.html test skips, saying so, without it)
        images = _images_in_chromium(out / "sweep.html", tmp_path / "profile")
        assert [i[0] for i in images] == list(PLOTS)


def test_ray_gives_the_process_pools_throws(tmp_path):
    ray = pytest.importorskip("ray", reason="the ray extra is not installed: "
                                            "pip install -e '.[ray]'")
    from paddlecatch.evaluate import evaluate

    on_ray = evaluate(n=4, seed=3, jobs=2, throws="toss", backend="ray")
    assert not ray.is_initialized()  # shut down after the evaluation
    in_pool = evaluate(n=4, seed=3, jobs=2, throws="toss")
    assert on_ray["parameters"]["backend"] == "ray"
    assert [{k: t[k] for k in DETERMINISTIC} for t in on_ray["per_throw"]] == [
        {k: t[k] for k in DETERMINISTIC} for t in in_pool["per_throw"]]


def test_ray_missing_exits_2_naming_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    assert main(["eval", "--n", "2", "--backend", "ray", "--out", str(tmp_path / "o")]) == 2
    assert "pip install 'paddlecatch[ray]'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_an_address_needs_the_ray_backend(tmp_path, capsys):
    assert main(["eval", "--n", "2", "--address", "127.0.0.1:6379",
                 "--out", str(tmp_path / "o")]) == 2
    assert "address" in capsys.readouterr().err


def test_throw_ranges_replace_the_familys_and_nothing_else():
    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.throw_family import check_ranges, draw_throw

    for family in ("human", "gentle", "toss"):
        assert draw_throw(family, 5) == get_scenario("random", 5, family)
    ranges = check_ranges("human", {"speed_range": [3.0, 3.0], "height_range": [1.0, 1.0]})
    throw = draw_throw("human", 5, ranges)
    assert throw.p_world[2] == 1.0 and throw != get_scenario("random", 5)
