"""Every ``python`` block of docs/api.md, and of the README's "Python API" and "Gymnasium
environment" sections, runs: in order, one namespace per file, in an empty folder."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.MULTILINE | re.DOTALL)
README_SECTIONS = ("Python API", "Gymnasium environment")


def python_blocks(text: str) -> list[str]:
    """The code of the ```python blocks of a Markdown text, in order."""
    return BLOCK.findall(text)


def readme_section(title: str) -> str:
    """The README's ``## title`` section, up to the next ``## ``."""
    text = (ROOT / "README.md").read_text()
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, re.MULTILINE | re.DOTALL)
    assert match, f"README.md has no '## {title}' section"
    return match.group(1)


def _run(blocks: list[str], where: str, folder: Path, monkeypatch) -> None:
    assert blocks, f"{where} has no python block"
    monkeypatch.chdir(folder)
    namespace: dict = {"__name__": "__docs__"}
    for i, code in enumerate(blocks):
        exec(compile(code, f"{where} block {i + 1}", "exec"), namespace)  # noqa: S102


def test_api_md_examples_run(tmp_path, monkeypatch):
    pytest.importorskip("gymnasium")
    _run(python_blocks((ROOT / "docs" / "api.md").read_text()), "docs/api.md", tmp_path,
         monkeypatch)
    assert (tmp_path / "runs" / "api" / "replay.html").is_file()
    assert (tmp_path / "runs" / "eval" / "report.json").is_file()


@pytest.mark.parametrize("title", README_SECTIONS)
def test_readme_examples_run(title, tmp_path, monkeypatch):
    pytest.importorskip("gymnasium")
    _run(python_blocks(readme_section(title)), f"README {title}", tmp_path, monkeypatch)


def test_the_block_finder_finds_blocks():
    text = "x\n```python\na = 1\n```\n```\nnot python\n```\n```python\nb = 2\n```\n"
    assert python_blocks(text) == ["a = 1\n", "b = 2\n"]
