"""The API reference (docs/api/, Sphinx with numpydoc) builds from the docstrings with
warnings as errors, and covers every name ``tltcheck`` exports."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import tltcheck

ROOT = Path(__file__).resolve().parents[1]
INDEX = (ROOT / "docs" / "api" / "index.rst").read_text(encoding="utf-8")


def test_the_reference_covers_every_exported_name():
    documented = set(re.findall(r"^\.\. auto(?:class|function):: ([\w.]+)", INDEX, flags=re.M))
    for name in tltcheck.__all__:
        if name == "__version__":
            continue
        obj = getattr(tltcheck, name)
        assert f"{obj.__module__}.{obj.__qualname__}" in documented, name


@pytest.mark.slow
def test_the_reference_builds_without_warnings(tmp_path):
    # about 4 s of CPU: -W makes every docstring numpydoc cannot read, or autodoc cannot import, fail
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        "-d", str(tmp_path / "doctrees"), str(ROOT / "docs" / "api"), str(tmp_path / "html")],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-4000:]
    page = (tmp_path / "html" / "index.html").read_text(encoding="utf-8")
    for name in ("check_closed_loop", "initial_memory", "winning_states"):
        assert name in page
    assert page.count("Parameters") >= 5  # numpydoc rendered the sections
