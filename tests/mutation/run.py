"""Mutation harness: plant each listed bug in a scratch copy and run the fast tier.

Usage (from the repository root)::

    python -m tests.mutation                     # every mutant, one scratch copy
    python -m tests.mutation --jobs 2            # two scratch copies in parallel
    python -m tests.mutation --only tree-relabel-same-count checker-any-mark
    python -m tests.mutation --files tltcheck/exact/checker.py
    python -m tests.mutation --list              # the table of mutants, nothing run

Each mutant of ``tests/mutation/mutants.toml`` replaces one exact piece of
text, which must occur exactly once in its file, by another. For every
mutant the harness writes the mutated file into a scratch copy of the
repository (the files git knows, as they are in the work tree), runs the
fast tier there (``pytest -m "not slow" -x -q``, without ``tests/mutation``
itself), and restores the file. A mutant is *killed* when the tier fails
(or times out), *survived* when it passes. An unmutated baseline run comes
first: a tier that fails without any mutant would kill everything and
prove nothing, so the harness stops there.

The score is killed / run. ``--json FILE`` writes the per-mutant records.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
MUTANTS = HERE / "mutants.toml"
REQUIRED = ("id", "area", "file", "find", "replace", "kind", "why")
#: The part of the code a mutant lives in (``area``); ``kind`` is free text: what sort of bug it is.
AREAS = ("operators", "tree", "controller", "monitor", "game", "checker", "abstraction", "dynamics",
         "properties", "system", "logic", "modelcheck", "rules", "runner")


class MutantError(ValueError):
    """The mutant list is malformed or a mutant no longer applies."""


@dataclass(frozen=True)
class Mutant:
    id: str
    area: str
    file: str
    find: str
    replace: str
    kind: str
    why: str

    def apply(self, text: str) -> str:
        """``text`` with the mutant planted; the find text must occur exactly once."""
        n = text.count(self.find)
        if n != 1:
            raise MutantError(f"mutant {self.id}: its text occurs {n} times in {self.file} (must be exactly once)")
        return text.replace(self.find, self.replace, 1)


@dataclass
class Outcome:
    mutant: Mutant
    status: str  # killed | survived | timeout | error
    seconds: float
    killer: str = ""
    tail: list[str] = field(default_factory=list)

    @property
    def killed(self) -> bool:
        return self.status in ("killed", "timeout")

    def to_dict(self) -> dict:
        return {"id": self.mutant.id, "file": self.mutant.file, "area": self.mutant.area, "kind": self.mutant.kind, "status": self.status,
                "seconds": round(self.seconds, 1), "killer": self.killer}


def load_mutants(path: Path = MUTANTS) -> list[Mutant]:
    """The mutants of ``path``, validated (fields, kinds, unique ids)."""
    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    out, seen = [], set()
    for i, m in enumerate(data.get("mutant", [])):
        missing = [k for k in REQUIRED if not isinstance(m.get(k), str) or not m.get(k)]
        if missing:
            raise MutantError(f"{path}: mutant #{i + 1}: missing or empty field(s) {', '.join(missing)}")
        extra = set(m) - set(REQUIRED)
        if extra:
            raise MutantError(f"{path}: mutant {m['id']}: unknown field(s) {', '.join(sorted(extra))}")
        if m["area"] not in AREAS:
            raise MutantError(f"{path}: mutant {m['id']}: area {m['area']!r} not one of {', '.join(AREAS)}")
        if m["id"] in seen:
            raise MutantError(f"{path}: mutant id {m['id']!r} repeats")
        if m["find"] == m["replace"]:
            raise MutantError(f"{path}: mutant {m['id']}: the replacement equals the text")
        seen.add(m["id"])
        out.append(Mutant(**{k: m[k] for k in REQUIRED}))
    return out


def check_applies(mutants: list[Mutant], root: Path = REPO) -> list[str]:
    """Problems (empty when every mutant applies exactly once to the code under ``root``)."""
    problems = []
    for m in mutants:
        p = root / m.file
        if not p.is_file():
            problems.append(f"mutant {m.id}: no file {m.file}")
            continue
        try:
            m.apply(p.read_text(encoding="utf-8"))
        except MutantError as exc:
            problems.append(str(exc))
    return problems


# ------------------------------------------------------------------ scratch
def _tracked_files(root: Path) -> list[str]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=root,
                         capture_output=True, check=True).stdout.decode()
    # the committed benchmark records stay: tests read them (test_runner guards the campaign's ratios)
    return [f for f in out.split("\0") if f and not f.startswith(".venv/")
            and (not f.startswith("reports/") or f.startswith("reports/benchmarks/"))]


def make_scratch(root: Path, into: Path) -> Path:
    """A copy of the repository's files (as in the work tree) under ``into``."""
    for rel in _tracked_files(root):
        src = root / rel
        if not src.is_file():
            continue  # deleted in the work tree
        dst = into / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
    return into


def _env(scratch: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(scratch) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # a mutant of the same length must not reuse a stale .pyc
    env.setdefault("HYPOTHESIS_PROFILE", "ci")  # derandomised: the same examples for every mutant
    return env


_FAILED = re.compile(r"^(FAILED|ERROR) (.+?)(?: - |$)")


#: Test files run first (then the rest of the tier, each file once): the
#: property tests against naive references and the planted cases kill most
#: mutants within seconds, so a killed mutant does not wait for the whole tier.
FIRST = ("tests/test_exactness.py", "tests/test_planted_properties.py", "tests/test_acceptance.py", "tests/test_rules.py",
         "tests/test_operators.py", "tests/test_relation.py", "tests/test_factored.py", "tests/test_tree.py",
         "tests/test_controller.py", "tests/test_monitor.py",
         "tests/test_logic.py", "tests/test_game.py", "tests/test_checker.py", "tests/test_properties.py",
         "tests/test_abstraction.py")


def _paths(scratch: Path, pytest_args: list[str]) -> list[str]:
    """Every test file of the tier, those of :data:`FIRST` first. Files, not
    folders: pytest runs a folder argument in its own order, swallowing the
    files named before it."""
    if any(not a.startswith("-") for a in pytest_args):
        return []  # the caller chose what to run
    first = [p for p in FIRST if (scratch / p).is_file()]
    rest = sorted(str(p.relative_to(scratch)) for p in (scratch / "tests").rglob("test_*.py")
                  if "mutation" not in p.parts)
    return first + [p for p in rest if p not in first] + ["tltcheck"]


def run_tier(scratch: Path, timeout: float, pytest_args: list[str]) -> tuple[str, float, str, list[str]]:
    """Run the fast tier in ``scratch``: (status, seconds, first failing test, last lines)."""
    cmd = [sys.executable, "-m", "pytest", "-m", "not slow", "-x", "-q", "--ignore=tests/mutation",
           "-p", "no:cacheprovider", *pytest_args, *_paths(scratch, pytest_args)]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=scratch, env=_env(scratch), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0, "(timeout)", []
    dt = time.perf_counter() - t0
    lines = (proc.stdout + proc.stderr).splitlines()
    killer = next((m.group(2) for m in map(_FAILED.match, lines) if m), "")
    if proc.returncode == 0:
        return "survived", dt, "", lines[-3:]
    if proc.returncode in (1, 2, 3):
        return "killed", dt, killer or f"(exit {proc.returncode})", lines[-15:]
    return "error", dt, f"(exit {proc.returncode})", lines[-15:]


def _check_imports_scratch(scratch: Path) -> None:
    got = subprocess.run([sys.executable, "-c", "import tltcheck; print(tltcheck.__file__)"], cwd=scratch,
                         env=_env(scratch), capture_output=True, text=True).stdout.strip()
    if not Path(got).resolve().is_relative_to(scratch.resolve()):
        raise SystemExit(f"mutation: the scratch copy imports tltcheck from {got}, not from {scratch}")


# ------------------------------------------------------------------ running
def run(mutants: list[Mutant], jobs: int, timeout: float | None, baseline: bool, pytest_args: list[str],
        root: Path = REPO, out=sys.stdout) -> list[Outcome]:
    problems = check_applies(mutants, root)
    if problems:
        raise SystemExit("mutation: " + "\n  ".join(["some mutants do not apply:", *problems]))
    with tempfile.TemporaryDirectory(prefix="tltcheck-mutation-") as tmp:
        scratches = [make_scratch(root, Path(tmp) / f"w{i}") for i in range(max(1, jobs))]
        _check_imports_scratch(scratches[0])
        if baseline:
            status, dt, killer, tail = run_tier(scratches[0], timeout or 1800.0, pytest_args)
            print(f"baseline (no mutant): {status} in {dt:.0f} s", file=out, flush=True)
            if status != "survived":
                raise SystemExit("mutation: the fast tier fails without any mutant:\n" + "\n".join(tail))
            if timeout is None:
                timeout = max(120.0, 3.0 * dt)
        timeout = timeout or 900.0
        todo: queue.Queue = queue.Queue()
        for m in mutants:
            todo.put(m)
        results: dict[str, Outcome] = {}
        lock = threading.Lock()

        def worker(scratch: Path) -> None:
            while True:
                try:
                    m = todo.get_nowait()
                except queue.Empty:
                    return
                path = scratch / m.file
                original = path.read_text(encoding="utf-8")
                try:
                    path.write_text(m.apply(original), encoding="utf-8")
                    status, dt, killer, tail = run_tier(scratch, timeout, pytest_args)
                finally:
                    path.write_text(original, encoding="utf-8")
                o = Outcome(m, status, dt, killer, tail)
                with lock:
                    results[m.id] = o
                    print(f"{m.id:40s} {status:9s} {dt:6.0f} s  {killer}", file=out, flush=True)

        threads = [threading.Thread(target=worker, args=(s,)) for s in scratches]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    return [results[m.id] for m in mutants]


def summary(outcomes: list[Outcome], out=sys.stdout) -> float:
    killed = sum(o.killed for o in outcomes)
    errors = [o for o in outcomes if o.status == "error"]
    print("\n| id | area | kind of bug | status | killed by |", file=out)
    print("|---|---|---|---|---|", file=out)
    for o in outcomes:
        print(f"| {o.mutant.id} | {o.mutant.area} | {o.mutant.kind} | {o.status} | {o.killer} |", file=out)
    score = killed / len(outcomes) if outcomes else 1.0
    print(f"\nscore: {killed}/{len(outcomes)} killed ({100 * score:.1f} %)", file=out)
    for o in outcomes:
        if o.status == "survived":
            print(f"survived: {o.mutant.id}: {o.mutant.why}", file=out)
    for o in errors:
        print(f"error: {o.mutant.id}:\n  " + "\n  ".join(o.tail), file=out)
    return score


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.mutation", description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="+", metavar="ID", help="run only these mutants")
    ap.add_argument("--files", nargs="+", metavar="PATH", help="run only the mutants of these files")
    ap.add_argument("--jobs", type=int, default=1, help="scratch copies run in parallel (default 1)")
    ap.add_argument("--timeout", type=float, default=None,
                    help="seconds per mutant (default: 3 x the baseline run, at least 120)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    ap.add_argument("--list", action="store_true", help="print the mutants and exit")
    ap.add_argument("--json", metavar="FILE", help="write the per-mutant outcomes as JSON")
    ap.add_argument("--mutants", default=str(MUTANTS), help="the mutant list (TOML)")
    ap.add_argument("pytest_args", nargs="*", help="extra pytest arguments (after --)")
    a = ap.parse_args(argv)
    mutants = load_mutants(Path(a.mutants))
    if a.only:
        unknown = set(a.only) - {m.id for m in mutants}
        if unknown:
            ap.error(f"unknown mutant id(s): {', '.join(sorted(unknown))}")
        mutants = [m for m in mutants if m.id in a.only]
    if a.files:
        files = {str(Path(f)) for f in a.files}
        mutants = [m for m in mutants if m.file in files]
        if not mutants:
            ap.error(f"no mutant targets {', '.join(sorted(files))}")
    if a.list:
        for m in mutants:
            print(f"{m.id:40s} {m.area:12s} {m.file}\n    {m.kind}: {m.why}")
        problems = check_applies(mutants)
        print("\n".join(problems) if problems else f"{len(mutants)} mutants, all apply")
        return 1 if problems else 0
    outcomes = run(mutants, a.jobs, a.timeout, not a.no_baseline, a.pytest_args)
    score = summary(outcomes)
    if a.json:
        Path(a.json).write_text(json.dumps({"score": score, "mutants": [o.to_dict() for o in outcomes]}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
