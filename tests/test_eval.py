"""Evaluation over random throws: report contents and the command."""

import json

from paddlecatch.cli import main
from paddlecatch.evaluate import evaluate, format_report


def test_evaluate_reports_counts_and_statistics():
    report = evaluate(n=3, seed=20, jobs=2)
    assert sum(report["counts"].values()) == 3
    assert 0.0 <= report["share_caught"] <= 1.0
    assert report["share_caught"] == report["counts"].get("caught", 0) / 3
    for key in ("contact_mismatch", "contact_offset", "planning_ms"):
        st = report[key]
        assert st is None or st["median"] <= st["p95"]
    failing = {f["seed"] for f in report["failures"]}
    assert failing <= {20, 21, 22}
    assert all(f["reason"] for f in report["failures"])
    assert "caught" in format_report(report)


def test_eval_command_writes_report(tmp_path, capsys):
    assert main(["eval", "--n", "2", "--seed", "3", "--jobs", "1", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["n"] == 2 and report["first_seed"] == 3
    assert "outcome" in capsys.readouterr().out
