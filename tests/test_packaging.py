"""The package as users get it: what is tracked, what ships, and that it runs from anywhere."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import tltcheck
from tltcheck.cli import main
from tltcheck.errors import ScenarioError
from tltcheck.resources import KINDS, builtin, corpus_root, resolve

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
MB = 1_000_000


def _tracked() -> list[Path]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    return [ROOT / p for p in out.decode().split("\0") if p]


def test_no_big_tracked_files_outside_reports():
    # the first commit carried 52 MB of numpy/scipy wheels by mistake; nothing like it again
    big = [(str(p.relative_to(ROOT)), p.stat().st_size) for p in _tracked()
           if p.is_file() and p.stat().st_size > MB and p.relative_to(ROOT).parts[0] != "reports"]
    assert not big, f"tracked files over 1 MB outside reports/: {big}"


def test_every_package_is_listed_for_the_wheel():
    # pyproject lists the packages explicitly (tltcheck._corpus is mapped from corpus/);
    # a new package missing from the list would be missing from every installed copy
    on_disk = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "tltcheck").rglob("__init__.py")}
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    assert listed == on_disk | {"tltcheck._corpus", "tltcheck._docs"}
    assert PYPROJECT["tool"]["setuptools"]["package-dir"] == {"tltcheck._corpus": "corpus", "tltcheck._docs": "docs"}


def test_package_data_patterns_cover_the_corpus():
    # every data file of corpus/ matches a package-data pattern, so the wheel carries all of it
    pats = PYPROJECT["tool"]["setuptools"]["package-data"]["tltcheck._corpus"]
    files = [p.relative_to(ROOT / "corpus") for p in (ROOT / "corpus").rglob("*") if p.is_file()]
    assert files
    missing = [str(f) for f in files if not any(f.match(pat) and len(f.parts) == len(Path(pat).parts) for pat in pats)]
    assert not missing, f"corpus files no package-data pattern ships: {missing}"


def test_package_data_patterns_cover_the_docs():
    pats = PYPROJECT["tool"]["setuptools"]["package-data"]["tltcheck._docs"]
    # the pages, not the API reference's Sphinx sources (docs/api/)
    files = [p.relative_to(ROOT / "docs") for p in (ROOT / "docs").glob("*") if p.is_file()]
    assert files and all(any(f.match(pat) and len(f.parts) == 1 for pat in pats) for f in files)


def test_runtime_dependencies_include_hypothesis():
    deps = " ".join(PYPROJECT["project"]["dependencies"])
    assert "hypothesis" in deps  # the public strategies and campaigns draw with it


def test_metadata_files():
    assert (ROOT / "LICENSE").read_text().lstrip().startswith("GNU GENERAL PUBLIC LICENSE")
    assert PYPROJECT["project"]["license"] == "GPL-3.0-or-later"
    assert (ROOT / "tltcheck" / "py.typed").exists()
    cff = (ROOT / "CITATION.cff").read_text()
    assert "cff-version:" in cff and "Adaptive Task Planning and Formal Control Synthesis Using Temporal Logic Trees" in cff
    assert PYPROJECT["project"]["version"] == tltcheck.__version__


def test_version_and_module_entry(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"tltcheck {tltcheck.__version__}"
    r = subprocess.run([sys.executable, "-m", "tltcheck", "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f"tltcheck {tltcheck.__version__}"


def test_builtin_names_resolve_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve("scenario", "lane_change") == corpus_root() / "scenarios" / "lane_change.toml"
    assert resolve("adaptive", "lane_change") == corpus_root() / "adaptive" / "lane_change.toml"
    assert resolve("corpus", "small").name == "small.toml"
    assert resolve("campaign", "smoke.toml").name == "smoke.toml"
    (tmp_path / "mine.toml").write_text("x = 1\n")
    assert resolve("scenario", "mine.toml") == Path("mine.toml")  # a path wins over a name
    with pytest.raises(ScenarioError, match="no such corpus file.*built in: small, whole"):
        resolve("corpus", "nope")
    assert resolve("corpus", "sub/small") == Path("sub/small")  # a path with a folder is a path, never a name
    from tltcheck.harness.corpus import load_corpus
    from tltcheck.harness.campaign import load_config

    assert load_corpus("small").name == "small"
    assert load_config("smoke").name == "smoke"


def test_builtin_kinds_match_the_corpus_folders():
    folders = {p.name for p in corpus_root().iterdir() if p.is_dir()}
    assert {f for f, _, _ in KINDS.values()} == folders
    assert all(builtin(k) for k in KINDS)


def test_corpus_list(capsys):
    assert main(["corpus", "list", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert "lane_change" in rec["kinds"]["adaptive"]["names"] and "small" in rec["kinds"]["corpus"]["names"]
    assert main(["corpus", "list", "--kind", "campaign"]) == 0
    out = capsys.readouterr().out
    assert "smoke" in out and "lane_change" not in out
    assert main(["corpus", "path", "scenario", "vehicle_maze"]) == 0
    assert Path(capsys.readouterr().out.strip()).is_file()


def test_cache_info_and_clear(tmp_path, monkeypatch, capsys):
    from tltcheck.abstraction.dynamics import get_model
    from tltcheck.abstraction.grid import Grid, InputSet
    from tltcheck.abstraction.store import cached_transitions

    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path / "c"))
    assert main(["cache", "info"]) == 0
    assert "does not exist yet" in capsys.readouterr().out
    cached_transitions(get_model("single_integrator", dim=1), Grid.from_bounds([0.0], [4.0], [1.0]),
                       InputSet(np.array([[1.0]])))
    (tmp_path / "c" / "keep.txt").write_text("not ours")
    (tmp_path / "c" / "k.npz").write_bytes(b"x" * 1500)  # a cache's suffix, but not an entry
    assert main(["cache", "info", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    size = sum(p.stat().st_size for p in (tmp_path / "c").iterdir() if p.name not in ("keep.txt", "k.npz"))
    assert rec == {"directory": str(tmp_path / "c"), "exists": True, "entries": 1, "bytes": size,
                   "temporary": 0, "temporary_bytes": 0, "other_files": 2}
    assert main(["cache", "clear"]) == 0
    assert "removed 1 abstractions" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == ["k.npz", "keep.txt"]


@pytest.mark.slow
def test_the_wheel_carries_the_corpus_and_the_metadata(tmp_path):
    # what `pip install .` installs: build the wheel as pip does (isolated, setuptools from the index)
    import zipfile

    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = tmp_path.glob("tltcheck-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    corpus = {str(p.relative_to(ROOT / "corpus")) for p in (ROOT / "corpus").rglob("*") if p.is_file()}
    assert {f"tltcheck/_corpus/{c}" for c in corpus} <= names
    docs = {p.name for p in (ROOT / "docs").glob("*.md")}
    assert docs and {f"tltcheck/_docs/{d}" for d in docs} <= names
    assert "tltcheck/py.typed" in names and "tltcheck/__main__.py" in names
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(meta).decode()
    assert "License-Expression: GPL-3.0-or-later" in text and "Requires-Dist: hypothesis" in text
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)


def test_without_the_dask_extra_scheduler_fails_in_one_line_naming_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if dask[distributed] were not installed
    code = main(["campaign", "smoke", "--cases", "1", "--out", str(tmp_path), "--no-progress",
                 "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "pip install 'tltcheck[dask]'" in err, err


def test_comparison_fingerprint_follows_file_content_not_location(tmp_path):
    # the built-in corpus resolves to wherever the package lives; a resume must not depend on that
    from tltcheck.harness.compare import CompareJob
    from tltcheck.harness.corpus import load_corpus

    fp = CompareJob(load_corpus("small")).fingerprint()
    copy = tmp_path / "compare"
    shutil.copytree(corpus_root() / "compare", copy)
    shutil.copytree(corpus_root() / "systems", tmp_path / "systems")
    assert CompareJob(load_corpus(copy / "small.toml")).fingerprint() == fp
    sysfile = tmp_path / "systems" / "example.json"
    sysfile.write_text(sysfile.read_text().replace('"b": [4]', '"b": [3]'))  # another system, same path
    assert CompareJob(load_corpus(copy / "small.toml")).fingerprint() != fp


def test_off_a_terminal_no_progress_bar_and_a_rerun_says_it_resumes(tmp_path):
    # stderr is a pipe here: tqdm's TTY detection must keep the bar (and its carriage returns) out
    corpus = tmp_path / "tiny.toml"
    corpus.write_text('format = "tltcheck.corpus/1"\nname = "tiny"\n[compare]\nuntil = ["set"]\n'
                      'selection = ["any"]\nworkers = 1\n[[systems]]\nkind = "file"\n'
                      f'path = "{resolve("system", "rooms")}"\nformulas = ["home U out", "F out", "G home"]\n')
    cmd = [sys.executable, "-m", "tltcheck", "compare", str(corpus), "--out", str(tmp_path / "out"), "--no-report"]
    first = subprocess.run(cmd + ["--max-pairs", "2"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert "\r" not in first.stderr and "resuming" not in first.stderr
    assert "tiny: 2 of the corpus's 3 (system, formula) pairs compared" in first.stdout
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert again.returncode == 0 and "tiny: resuming: 2 of 3 done" in again.stderr and "\r" not in again.stderr
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert "tiny: all 3 of 3 already done (--fresh starts over)" in done.stderr


def test_public_names_resolve_and_import_stays_lazy():
    for name in tltcheck.__all__:
        assert getattr(tltcheck, name) is not None, name
    # import tltcheck (and --version) load neither Spot nor the method nor the oracle
    r = subprocess.run([sys.executable, "-c", "import sys, tltcheck; "
                        "print(sorted(m for m in ('spot', 'tltcheck.tlt', 'tltcheck.exact', 'hypothesis') if m in sys.modules))"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr
