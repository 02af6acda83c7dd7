"""The runner's costs by count, not by clock (issue 20): what a run starts per case, and the bench check.

A campaign through ``tltcheck campaign`` once became 2.6 times slower without
any test noticing: every case started a process of its own through
``multiprocessing``. These tests pin the structure that keeps it cheap — a
run starts one worker per slot, whatever its number of cases, and every case
is one ``os.fork`` of a worker — without timing anything. The timing check is
``tltcheck bench campaign --quick --against reports/benchmarks/campaign.json``
(``.ci/run``), which compares ratios measured within one run.
"""

from __future__ import annotations

import json
import os
import sys

import pytest

from tltcheck.benchmarks import compare_ratios
from tltcheck.cli import main
from tltcheck.harness import campaign as cp
from tltcheck.harness import runner

from test_campaign import ROOT, write_config


def test_a_run_starts_one_worker_per_slot_and_forks_each_case(tmp_path, monkeypatch):
    started = []
    real = runner._Worker

    class Counting(real):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            started.append(self.proc.pid)

    monkeypatch.setattr(runner, "_Worker", Counting)
    cfg = cp.load_config(write_config(tmp_path, cases=12, workers=2, shrink=False))
    summary = cp.run_campaign(cfg, progress=False)
    assert summary["cases_done"] == 12 and summary["statuses"] == {"ok": 12}
    assert len(started) == 2  # not one per case
    recs = [json.loads(line) for line in cfg.results_path.read_text().splitlines()]
    assert sorted(r["index"] for r in recs) == list(range(12))


def test_a_case_that_leaves_a_mark_gets_a_fresh_process(tmp_path):
    """A property that leaves a mark in its process (a module list that grows) sees no mark of an
    earlier case: its process is not back in the clean state, so every case gets a fresh fork of
    the same parent, its worker (tltcheck/harness/clean.py)."""
    plugin = tmp_path / "marks.py"
    plugin.write_text(
        "import os\n"
        "from tltcheck.harness.properties import HOLDS, PROPERTIES, PropertyResult, PropertySpec\n"
        "SEEN = []\n"
        "def check(ctx, until=None, selection=None):\n"
        "    SEEN.append(ctx.system.name)\n"
        "    return PropertyResult('t_fresh', HOLDS, detail={'seen': list(SEEN), 'pid': os.getpid(), 'ppid': os.getppid()})\n"
        "PROPERTIES['t_fresh'] = PropertySpec('t_fresh', check, False, 'fresh')\n")
    from tltcheck import plugins
    from tltcheck.harness import properties

    loaded = plugins.load(str(plugin))  # the workers load it too: the job's snapshot names it
    try:
        cfg = cp.load_config(write_config(tmp_path, cases=6, workers=1, properties=["t_fresh"], shrink=False))
        cp.run_campaign(cfg, progress=False)
        recs = [json.loads(line) for line in cfg.results_path.read_text().splitlines()]
        details = [r["results"][0]["detail"] for r in recs]
        assert len(details) == 6
        assert all(len(d["seen"]) == 1 for d in details), details
        assert len({d["pid"] for d in details}) == 6
        assert len({d["ppid"] for d in details}) == 1 and details[0]["ppid"] != os.getpid()
    finally:
        plugins._forget(loaded)
        for d in (cp.PROPERTIES, properties._ORIGINS, properties._BY_FUNCTION):
            d.pop("t_fresh", None)
        sys.modules.pop(loaded.module, None)


def test_a_clean_case_process_runs_the_next_case(tmp_path):
    """Cases that leave nothing behind share a process; with --one-case-per-process each has its own."""
    plugin = tmp_path / "pids.py"
    plugin.write_text(
        "import os\n"
        "from tltcheck.harness.properties import HOLDS, PROPERTIES, PropertyResult, PropertySpec\n"
        "def check(ctx, until=None, selection=None):\n"
        "    return PropertyResult('t_pid', HOLDS, detail={'pid': os.getpid()})\n"
        "PROPERTIES['t_pid'] = PropertySpec('t_pid', check, False, 'pid')\n")
    from tltcheck import plugins
    from tltcheck.harness import properties, runner

    loaded = plugins.load(str(plugin))
    try:
        pids = {}
        for reuse in (True, False):
            default = runner.REUSE
            runner.REUSE = reuse
            try:
                (tmp_path / str(reuse)).mkdir()
                cfg = cp.load_config(write_config(tmp_path / str(reuse), cases=6, workers=1, properties=["t_pid"],
                                                  shrink=False))
                cp.run_campaign(cfg, progress=False)
            finally:
                runner.REUSE = default
            recs = [json.loads(line) for line in cfg.results_path.read_text().splitlines()]
            pids[reuse] = {r["results"][0]["detail"]["pid"] for r in recs}
        assert len(pids[True]) == 1
        assert len(pids[False]) == 6
    finally:
        plugins._forget(loaded)
        for d in (cp.PROPERTIES, properties._ORIGINS, properties._BY_FUNCTION):
            d.pop("t_pid", None)
        sys.modules.pop(loaded.module, None)


def test_the_bench_check_fails_loudly_below_half(tmp_path, capsys):
    committed = {"benchmark": "campaign", "figures": {"ratios": {"smoke/runner_vs_raw": 0.6}}}
    assert compare_ratios({"figures": {"ratios": {"smoke/runner_vs_raw": 0.31}}}, committed) == []
    assert compare_ratios({"figures": {"ratios": {"smoke/runner_vs_raw": 0.29}}}, committed) == [
        "smoke/runner_vs_raw: 0.29 is under half of the committed 0.6"]
    bad = tmp_path / "game.json"
    bad.write_text(json.dumps({"benchmark": "game", "figures": {}}))
    assert main(["bench", "campaign", "--quick", "--against", str(bad), "--out", str(tmp_path)]) == 2
    assert "not a record of benchmark 'campaign'" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["campaign.json"])
def test_the_committed_campaign_record_guards_its_ratios(name):
    rec = json.loads((ROOT / "reports" / "benchmarks" / name).read_text())
    ratios = rec["figures"]["ratios"]
    assert set(ratios) == {"smoke/runner_vs_raw", "tree-game-check/runner_vs_raw"}
    assert all(0 < v for v in ratios.values())


def test_commands_larger_than_a_pipe_cross_records_without_a_stall(tmp_path):
    """Comparison pairs on a grid of 3,600 cells: each command (the pair and its system) is larger
    than a pipe holds, so it goes out from the sender thread while the workers write records."""
    import pickle

    from tltcheck.harness.compare import CompareJob
    from tltcheck.harness.corpus import load_corpus

    p = tmp_path / "big.json"
    p.write_text(json.dumps({
        "format": "tltcheck.corpus/1", "name": "big",
        "compare": {"until": ["set"], "selection": ["any"], "workers": 2, "time_limit": 120},
        "formulas": {"families": ["dac"], "per_family": 6},
        "systems": [{"kind": "grid", "name": "hall", "width": 60, "height": 60, "drift": False,
                     "regions": {"a": [[59, 59]], "b": [[0, 30, 30, 30]], "c": [[10, 10, 12, 12]]}}]}))
    job = CompareJob(load_corpus(p), tmp_path / "out")
    n = len(job.corpus.pairs())
    assert n >= 4 and len(pickle.dumps(job.case_payload(0))) > 2**17
    got: dict = {}
    stats: dict = {}
    runner.run_local(job, range(n), lambda r: got.__setitem__(r["index"], r), workers=2, stats=stats)
    assert sorted(got) == list(range(n))
    assert {r["status"] for r in got.values()} == {"ok"}, [r.get("error") for r in got.values()]
    assert all(got[i]["system"] == "hall" and got[i]["source"] == job.corpus.pairs()[i].source for i in range(n))
    assert stats["processes"] == 2  # and the case processes were reused throughout


def test_a_small_command_is_written_at_once_only_when_the_pipe_has_room():
    """Commands a worker has not read yet are at most those of its unfinished cases: a command is
    written from the run's thread only when it fits beside them, so that writing cannot block."""

    class Pipe:
        def __init__(self):
            self.sent = []

        def send_bytes(self, msg):
            self.sent.append(len(msg))

    w = runner._Worker.__new__(runner._Worker)
    w.queue, w._sizes, w._handed, w._sent, w._capacity = [], {}, 0, 0, 4096
    w.commands, w.started = Pipe(), 0.0
    handed = []
    w._outbox = type("Box", (), {"put": lambda self, m: handed.append(len(m))})()
    w.send(0, b"a" * 100)
    w.send(1, b"b" * 2900)  # 100 + 2900 (+ headers) fits in 4096
    assert len(w.commands.sent) == 2 and not handed
    w.send(2, b"c" * 1500)  # would not fit beside them: to the thread
    assert len(handed) == 1
    w._ended()
    w._ended()  # cases 0 and 1 ended: the pipe has room again, but the thread still holds case 2's
    w.send(3, b"d" * 10)  # so this one must not pass it
    assert len(w.commands.sent) == 2 and len(handed) == 2
    assert w.queue == [2, 3]
