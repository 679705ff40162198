"""The README's "From Python" examples run as written."""

from __future__ import annotations

import re

import pytest

from conftest import ROOT


def _blocks():
    text = (ROOT / "README.md").read_text()
    sec = text[text.index("\n## From Python\n") :]
    sec = sec[: sec.index("\n## ", 5)]
    return re.findall(r"```python\n(.*?)```", sec, re.S)


def test_the_section_has_every_example():
    assert len(_blocks()) == 5


@pytest.mark.parametrize("i", range(5))
def test_readme_example_runs(i, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(_blocks()[i], f"README From Python example {i + 1}", "exec"), ns)
    if "cb" in ns:  # the SB3 example: alarms at the true changes, as printed there
        assert [a.episode for a in ns["cb"].alarms] == [62, 122]
    if "s" in ns and isinstance(ns["s"], dict):
        assert (tmp_path / "runs" / "py-demo" / "summary.json").exists()
