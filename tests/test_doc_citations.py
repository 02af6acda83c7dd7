"""Every path, module, command and option that docs/ and the README cite exists (issue 24:
four module paths cited in docs/ did not), and the docs ship: ``tltcheck docs`` lists and
prints them, and messages cite them as ``tltcheck docs TOPIC``."""

from __future__ import annotations

import argparse
import importlib
import json
import re
from pathlib import Path

import pytest

from tltcheck.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
TEXT = {f.name: f.read_text(encoding="utf-8") for f in FILES}

#: where commands write (they are created by a run, not in a clone): cited as outputs
OUTPUTS = ("reports/<", "reports/NAME", "reports/SCENARIO", "reports/report", "reports/junit.xml",
           "reports/cautious", "reports/compare/", "reports/screenshots")


def _cited(pattern: str) -> set[tuple[str, str]]:
    return {(m.group(1), name) for name, t in TEXT.items() for m in re.finditer(pattern, t)}


def test_cited_paths_exist():
    missing = []
    for path, where in _cited(r"(?<![\w/.])((?:tltcheck|tests|docs|corpus|examples|reports|\.ci)/[\w./*<>{}-]*[\w*>])"):
        if path.startswith(OUTPUTS):
            continue
        # a placeholder (NAME, <corpus>) stands for any file of its folder: the folder must exist
        concrete = re.split(r"[A-Z]{3,}|<", path)[0] if re.search(r"[A-Z]{3,}|<", path) else path
        if not any(ROOT.glob(concrete)) and not (ROOT / concrete).exists():
            missing.append(f"{where}: {path}")
    assert not missing, missing


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for a in parts[i:]:
                obj = getattr(obj, a)
        except AttributeError:
            return False
        return True
    return False


def test_cited_modules_exist():
    from tltcheck.plugins import GROUPS

    missing = []
    # a format tag (tltcheck.cts/1) and an entry-point group (tltcheck.models) are not modules
    for name, where in _cited(r"(?<![\w/.-])(tltcheck(?:\.\w+)+)(?![\w-]*/)"):
        if not _resolves(name) and name not in GROUPS.values():
            missing.append(f"{where}: {name}")
    assert not missing, missing


def _all_options() -> set[str]:
    out = set()

    def walk(p):
        for a in p._actions:
            out.update(o for o in a.option_strings if o.startswith("--"))
            if isinstance(a, argparse._SubParsersAction):
                for q in a.choices.values():
                    walk(q)
    walk(build_parser())
    return out


def test_cited_commands_and_options_exist():
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    options = _all_options()
    # the project's other tools: the mutation harness, and the browser the report test drives
    for tool in ("tests/mutation/run.py", "tests/test_report_browser.py"):
        options |= set(re.findall(r'"(--[a-z][\w-]*)', (ROOT / tool).read_text(encoding="utf-8")))
    bad = []
    for name, t in TEXT.items():
        blocks = "\n".join(re.findall(r"^```[^\n]*\n(.*?)^```", t, flags=re.M | re.S))
        code = re.findall(r"`([^`\n]+)`", t) + re.findall(r"^\s*\$?\s*(tltcheck .*)$", blocks, flags=re.M)
        for span in code:
            m = re.match(r"\s*tltcheck ([a-z][\w-]*)", span)
            if m and m.group(1) not in commands:
                bad.append(f"{name}: command {m.group(1)!r} in {span!r}")
        for o in set(re.findall(r"(?<![\w-])(--[a-z][\w-]*)", t)):
            if o not in options and o not in ("--help", "--version"):
                bad.append(f"{name}: option {o}")
    assert not bad, bad


def test_docs_list_and_print(capsys):
    assert main(["docs", "--json"]) == 0
    topics = {t["name"] for t in json.loads(capsys.readouterr().out)["topics"]}
    assert topics == {f.stem for f in (ROOT / "docs").glob("*.md")}
    assert main(["docs", "limits"]) == 0
    assert capsys.readouterr().out == (ROOT / "docs" / "limits.md").read_text(encoding="utf-8")
    assert main(["docs", "limit"]) == 2
    assert "did you mean 'limits'?" in capsys.readouterr().err


def test_messages_cite_topics_not_paths():
    # what a user reads (errors, warnings, help) names a topic tltcheck docs prints
    from tltcheck.resources import doc_topics

    topics = set(doc_topics())
    for p in (ROOT / "tltcheck").rglob("*.py"):
        for line in p.read_text(encoding="utf-8").splitlines():
            if '"' in line and '"""' not in line and not line.lstrip().startswith("#"):
                assert not re.search(r"docs/\w+\.md", line), f"{p}: {line.strip()}"
                for t in re.findall(r"tltcheck docs (\w+)", line):
                    assert t in topics | {"TOPIC"}, f"{p}: {line.strip()}"


@pytest.mark.parametrize("topic", ["limits", "semantics", "cli"])
def test_cited_topics_exist(topic):
    from tltcheck.resources import doc_text

    assert doc_text(topic).startswith("# ")
