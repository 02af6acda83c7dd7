"""The command line on bad input: one line on stderr naming the problem, exit 2,
no traceback and nothing half-written; and long runs that survive interruption."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from pathlib import Path

import pytest

from tltcheck.cli import main

ROOT = Path(__file__).resolve().parent.parent
SYSTEM = ROOT / "corpus" / "systems" / "example.json"
SMOKE = ROOT / "corpus" / "campaigns" / "smoke.toml"


def _err(capsys, argv, code=2) -> str:
    """Run the CLI in-process; check the exit code and that stderr is one line."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_usage_errors_are_one_line(capsys):
    line = _err(capsys, ["solve", SYSTEM, "-f", "F a", "--engine", "foo"])
    assert "invalid choice: 'foo'" in line and "--help" in line
    assert "required: COMMAND" in _err(capsys, [])


def test_output_paths_that_cannot_be_written(tmp_path, capsys):
    d = tmp_path / "adir"
    d.mkdir()
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert f"{d}: cannot write file: it is a directory" in _err(capsys, ["tlt", SYSTEM, "-f", "F a", "--out", d])
    assert f"{blocker}: cannot write directory" in _err(capsys, ["export", SYSTEM, "-f", "F a", "--game", blocker / "g.gm"])
    assert f"{blocker}" in _err(capsys, ["campaign", SMOKE, "--out", blocker, "--cases", "1", "--no-progress"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "afile"]
    assert list(d.iterdir()) == []  # no temporary file left behind


def test_huge_state_count_is_one_line(tmp_path, capsys):
    f = tmp_path / "huge.json"
    f.write_text(json.dumps({"format": "tltcheck.cts/1", "states": 10 ** 17, "inputs": 1, "transitions": []}))
    assert "field 'states'" in _err(capsys, ["solve", f, "-f", "G 1"])


def test_campaign_bad_options(tmp_path, capsys):
    out = tmp_path / "out"
    assert "--connect-timeout" in _err(capsys, ["campaign", SMOKE, "--connect-timeout", "-1", "--out", out])
    line = _err(capsys, ["campaign", SMOKE, "--scheduler", "garbage", "--out", out, "--no-progress"])
    assert "cannot reach the Dask scheduler at garbage" in line


def test_period_and_series_options(tmp_path, capsys):
    out = tmp_path / "out"
    assert "--period must be a positive number" in _err(capsys, ["run", "lane_change", "--period", "0", "--out", out])
    assert "--period must be a positive number" in _err(capsys, ["bench", "adaptive-update", "--period", "-5",
                                                                 "--out", out])
    line = _err(capsys, ["bench", "adaptive-update", "--cells", "1e5,2e6", "--out", out])
    assert "--cells takes a list of small, 1e5, 3e5, 1e6" in line
    assert "takes no option --cells" in _err(capsys, ["bench", "game", "--cells", "1e5", "--out", out])
    assert not out.exists()


def test_compare_bad_options_and_empty_corpus(tmp_path, capsys):
    corpus = tmp_path / "c.toml"
    corpus.write_text(f'format = "tltcheck.corpus/1"\n[[systems]]\nkind = "file"\npath = "{SYSTEM}"\n')
    assert "--max-pairs must be at least 1" in _err(capsys, ["compare", corpus, "--max-pairs", "-1"])
    line = _err(capsys, ["compare", corpus, "--out", tmp_path / "out", "--no-progress"])
    assert f"{corpus}: the corpus has no (system, formula) pairs" in line
    assert not (tmp_path / "out").exists()


def test_report_and_junit_on_garbage(tmp_path, capsys):
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    assert f"{empty}: no result records" in _err(capsys, ["report", empty, "--out", tmp_path / "r"])
    torn = tmp_path / "torn.jsonl"
    torn.write_bytes(b'{"index": 0, "sta')
    assert "unfinished line" in _err(capsys, ["report", torn, "--out", tmp_path / "r"])
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"index": 0, "status": "ok"}\n{"index": 1, "status": "ok", "runs": []}\n')
    assert f"{bad}: line 2: not a compare result record" in _err(capsys, ["report", bad, "--out", tmp_path / "r"])
    camp = tmp_path / "camp.jsonl"
    camp.write_text('{"index": 0, "status": "ok", "results": [{"property": "x"}]}\n')
    assert f"{camp}: line 1: not a campaign result record" in _err(capsys, ["junit", camp, "--out", tmp_path / "j.xml"])
    cmp = tmp_path / "cmp.jsonl"
    cmp.write_text('{"index": 0, "status": "ok", "runs": [], "system_kind": "grid"}\n')
    assert "no campaign result records" in _err(capsys, ["junit", cmp, "--out", tmp_path / "j.xml"])
    assert not (tmp_path / "r").exists() and not (tmp_path / "j.xml").exists()


def test_simulate_checks_every_option_before_running(tmp_path, capsys):
    sc = tmp_path / "sc.toml"
    sc.write_text('format = "tltcheck.scenario/1"\nname = "demo"\n[model]\nname = "single_integrator"\n'
                  '[states]\nlower = [0, 0]\nupper = [4, 2]\neta = 1\n[inputs]\npoints = [[1, 0], [0, 1]]\n'
                  '[regions.goal]\nboxes = [[3, 4, 0, 2]]\n[specification]\nformula = "F goal"\n'
                  'initial = [[0.5, 0.5]]\n')
    out = tmp_path / "sim.json"
    base = ["simulate", sc, "--no-cache", "--out", out]
    # the run is stuck at once, so a misspelt rule must be caught before the first step
    assert "--selection: invalid choice: 'foo'" in _err(capsys, base + ["--selection", "foo"])
    assert "--disturbance: invalid choice: 'foo'" in _err(capsys, base + ["--disturbance", "foo"])
    assert "--seed at least 0" in _err(capsys, base + ["--seed", "-1"])
    assert "x0 must be finite" in _err(capsys, base + ["--x0", "nan,1"])
    assert not out.exists()


def _wait_dead(proc: mp.Process, seconds: float) -> bool:
    proc.join(seconds)
    return not proc.is_alive()


def _orphan_check(conn):
    from tltcheck.harness.runner import die_with_parent

    conn.send("started")
    # a parent pid that is not this process's parent: what a case process sees once orphaned
    die_with_parent(os.getpid() + 10 ** 6)
    time.sleep(60)


def test_case_process_exits_when_its_parent_is_gone():
    """A case process whose parent was killed (SIGKILL: no cleanup) must not live on
    (tests/faults/ kills a whole run and looks for survivors)."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_orphan_check, args=(child,), daemon=True)
    proc.start()
    try:
        assert parent.recv() == "started"
        assert _wait_dead(proc, 10), "the orphaned case process kept running"
    finally:
        if proc.is_alive():
            proc.kill()
        parent.close()


def test_run_resumes_after_an_interruption(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "run"
    argv = ["run", "example4", "--realizations", "2", "--steps", "20", "--no-figures", "--out", out]
    assert main([str(a) for a in argv]) == 0
    lines = (out / "runs.jsonl").read_bytes().splitlines(keepends=True)
    assert len(lines) == 2
    # as if killed while writing the second realization
    (out / "runs.jsonl").write_bytes(lines[0] + lines[1][:40])
    t0 = time.perf_counter()
    assert main([str(a) for a in argv]) == 0
    again = (out / "runs.jsonl").read_bytes().splitlines(keepends=True)
    # the finished realization is kept byte for byte; the one run again is the same but for its timings
    from tltcheck.records import strip_measurements

    assert len(again) == 2 and again[0] == lines[0]
    assert strip_measurements(json.loads(again[1])) == strip_measurements(json.loads(lines[1]))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["realizations"] == 2 and time.perf_counter() - t0 < 120
    capsys.readouterr()
