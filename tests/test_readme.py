"""The README teaches what the code does: its Python quickstart runs as a doctest,
its console examples print exactly what they show, and its system file is the
built-in one. Everything runs from a temporary directory, as a user's would."""

from __future__ import annotations

import doctest
import json
import re
import shlex
from pathlib import Path

import pytest

from tltcheck.cli import main
from tltcheck.resources import resolve

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README, flags=re.S | re.M)


def test_python_quickstart_runs_as_a_doctest(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # built-in names resolve from any directory
    blocks = [b for b in _blocks("python") if ">>>" in b]
    assert blocks, "the README has no Python quickstart"
    parser = doctest.DocTestParser()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for i, text in enumerate(blocks):
        test = parser.get_doctest(text, {}, f"README.md[python {i}]", "README.md", 0)
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted > 5 and result.failed == 0


def _console_examples() -> list[tuple[str, str]]:
    out = []
    for block in _blocks("console"):
        lines = block.rstrip("\n").split("\n")
        assert lines[0].startswith("$ tltcheck "), lines[0]
        out.append((lines[0][2:], "\n".join(lines[1:])))
    return out


@pytest.mark.parametrize("command, expected", _console_examples(), ids=lambda v: v if v.startswith("tltcheck") else "")
def test_console_examples_print_what_the_readme_shows(command, expected, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = main(shlex.split(command)[1:])
    assert code in (0, 1)
    assert capsys.readouterr().out.rstrip("\n") == expected


def test_the_example_file_is_the_builtin_rooms_system():
    (shown,) = [b for b in _blocks("json") if '"name": "rooms"' in b]
    assert json.loads(shown) == json.loads(resolve("system", "rooms").read_text())


def test_the_deadlock_warning_is_the_one_printed(tmp_path, capsys):
    from tltcheck.system import CTS

    (shown,) = [b.strip() for b in _blocks("text") if b.startswith("tltcheck: warning:")]
    p = tmp_path / "demo.json"
    CTS.from_edges(3, 1, [0], [0], [1], name="demo").save(p)
    assert main(["solve", str(p), "--formula", "true"]) == 0
    assert capsys.readouterr().err.strip() == shown


def test_readme_points_nowhere_outside_the_repository():
    assert "../" not in README and "DESIGN" not in README
