"""The README's examples exist and work: every file in examples/ runs through the CLI, the
README's scenario file is examples/my_throw.toml, its command lines parse."""

import json
import re
import shlex
from pathlib import Path

import pytest

from paddlecatch.cli import main, make_parser
from paddlecatch.scenario_file import load_scenario_file

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
ALL_EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
# evaluation config and sweep files (eval_*.toml, sweep_*.toml); the rest are scenario files
EVAL_CONFIGS = [p for p in ALL_EXAMPLES if p.name.startswith("eval_")]
SWEEPS = [p for p in ALL_EXAMPLES if p.name.startswith("sweep_")]
EXAMPLES = [p for p in ALL_EXAMPLES if p not in EVAL_CONFIGS and p not in SWEEPS]


def test_there_are_examples_and_the_readme_names_each():
    assert len(EXAMPLES) >= 3 and EVAL_CONFIGS and SWEEPS
    for path in ALL_EXAMPLES:
        assert path.name in README, path.name
    for name in re.findall(r"examples/([\w.-]+)", README):
        assert (ROOT / "examples" / name).is_file(), name


def test_the_readme_scenario_file_is_the_shipped_one():
    block = re.search(r"```toml\n(.*?)```", README, re.DOTALL).group(1)
    assert block == (ROOT / "examples" / "my_throw.toml").read_text()


def test_the_readme_command_lines_parse():
    lines = [m.group(1) for m in re.finditer(r"^    (paddlecatch .*?)(?:\s+#.*)?$", README, re.MULTILINE)]
    assert len(lines) >= 10
    parser = make_parser()
    for line in lines:
        parser.parse_args(shlex.split(line)[1:])  # exits 2 on a stale option


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_runs(path, tmp_path, capsys):
    spec = load_scenario_file(path)
    out = tmp_path / "run"
    assert main(["run", "--scenario-file", str(path), "--out", str(out), "--no-plots",
                 "--no-replay"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == spec.scenario.name
    assert "outcome" in capsys.readouterr().out


@pytest.mark.parametrize("path", EVAL_CONFIGS, ids=[p.stem for p in EVAL_CONFIGS])
def test_every_eval_config_is_valid(path):
    """(test_eval_reports.py runs the shipped one through ``eval --config``.)"""
    from paddlecatch.eval_config import load_eval_config

    config = load_eval_config(path).check()
    assert config.source == str(path) and config.text == path.read_text()


@pytest.mark.parametrize("path", SWEEPS, ids=[p.stem for p in SWEEPS])
def test_every_sweep_parses(path):
    """(test_eval_reports.py runs the shipped 2x2 sweep.)"""
    from paddlecatch.sweep import load_sweep

    sweep = load_sweep(path)
    assert len(sweep.points) >= 2
    for point in sweep.points:
        point.config.check()
