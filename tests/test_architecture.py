"""The architecture's boundary holds (docs/architecture.md).

The import-linter contracts in ``pyproject.toml`` say that the method under
test (``tltcheck.tlt``) and the oracle (``tltcheck.exact``) never import each
other, that the ground imports neither, and that the harness and reports sit
above both. Function-level (lazy) imports count too.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _lint_imports() -> subprocess.CompletedProcess:
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    if exe is None:
        pytest.fail("import-linter is not installed (it is in the 'test' extra)")
    return subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_import_contracts_are_kept():
    proc = _lint_imports()
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "0 broken" in proc.stdout
    # all four contracts ran (a contract silently dropped from pyproject.toml would pass)
    assert "Contracts: 4 kept, 0 broken." in proc.stdout, proc.stdout


def test_contracts_catch_a_planted_oracle_import(tmp_path):
    """The independence contract is not vacuous: an oracle module importing the
    tree breaks it."""
    import shutil as sh

    copy = tmp_path / "repo"
    sh.copytree(ROOT / "tltcheck", copy / "tltcheck", ignore=sh.ignore_patterns("__pycache__"))
    sh.copy(ROOT / "pyproject.toml", copy / "pyproject.toml")
    game = copy / "tltcheck" / "exact" / "game.py"
    game.write_text(game.read_text() + "\n\ndef _planted():\n    from ..tlt.tree import build_tree  # noqa: F401\n")
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    proc = subprocess.run([exe, "--no-cache"], cwd=copy, capture_output=True, text=True, timeout=300,
                          env={"PYTHONPATH": str(copy), "PATH": str(Path(sys.executable).parent)})
    assert proc.returncode != 0
    assert "BROKEN" in proc.stdout and "tltcheck.exact.game -> tltcheck.tlt.tree" in proc.stdout
