"""A case process back in its clean state runs the next case (tltcheck/harness/clean.py).

The checks of :meth:`CleanState.restore` are pinned one by one in a fresh
interpreter (this test process holds formulas of its own, so it is not a
clean state), and the records of cases run in reused processes are compared
with those of fresh ones — on the comparison corpus whose pair 8 got a wrong
verdict when formula numbers were reset between cases.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tltcheck.harness import runner
from tltcheck.records import strip_measurements

ROOT = Path(__file__).resolve().parents[1]

CHECKS = textwrap.dedent("""
    import gc, json, sys
    import tltcheck.harness.bddstart as bddstart
    from tltcheck.harness import runner
    import importlib
    for m in runner.PRELOAD:
        importlib.import_module(m)
    import spot
    from tltcheck.harness import clean, properties
    from tltcheck.system import CTS
    from tltcheck.tlt.tree import build_tree
    from tltcheck.exact.game import solve_game

    s = CTS.from_edges(2, 2, [0, 0, 1, 1], [0, 1, 0, 1], [1, 0, 0, 1], {"a": [1], "b": [0]})
    build_tree(s, spot.formula("G F a & (b U a)")), solve_game(s, spot.formula("G F a & (b U a)"))  # lazy imports
    state = clean.CleanState.take()
    gc.collect(); gc.freeze()
    out = {"started": bddstart.STARTED, "table": list(state._table), "reusable": state.reusable}

    def case(leave):
        state.prepare()
        kept = []
        tree = build_tree(s, spot.formula("G F a & (b U a)"))
        game = solve_game(s, spot.formula("G F a & (b U a)"))
        if leave == "formula":
            kept.append(spot.formula("X b U a"))
        if leave == "object":
            kept.append(CTS.from_edges(1, 1, [0], [0], [0], {"a": [0]}))
        if leave == "bdd":
            kept.append(spot.translate("G F a & F G b"))
        if leave == "import":
            import tltcheck.report.html  # noqa: F401
        if leave == "registry":
            properties._ORIGINS["t_mark"] = "x"
        del tree, game
        why = state.restore()
        kept.clear()
        properties._ORIGINS.pop("t_mark", None)
        return why

    # the case that imports goes last: an import cannot be undone
    for key in ("nothing", "formula", "object", "bdd", "registry", "again", "import"):
        out[key] = case(key)
        state.restore()
    print(json.dumps(out))
""")


def test_restore_names_what_a_case_left_behind():
    proc = subprocess.run([sys.executable, "-c", CHECKS], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["started"] is True and out["table"][0] == 1 << 16  # BuDDy started small, before Spot
    assert out["reusable"] is True
    assert out["nothing"] is None and out["again"] is None  # a process that was left dirty can be clean again
    assert out["formula"] == "a formula outlived the case"
    assert out["object"] == "1 objects outlived the case (one of type CTS)"
    assert out["bdd"].startswith("BuDDy's table (size, variables, live nodes) is")
    assert out["registry"] == "the case added to a module's globals or to a table a module holds"
    assert out["import"].startswith("the case imported ")


def _records(job, idx, reuse):
    got: dict[int, str] = {}
    stats: dict = {}
    runner.run_local(job, idx, lambda r: got.__setitem__(r["index"], json.dumps(strip_measurements(r),
                                                                                sort_keys=True)),
                     workers=1, reuse=reuse, stats=stats)
    return got, stats


def _tiny(tmp_path):
    from tltcheck.harness.compare import CompareJob
    from tltcheck.harness.corpus import load_corpus

    p = tmp_path / "tiny.json"
    p.write_text(json.dumps({
        "format": "tltcheck.corpus/1", "name": "tiny",
        "compare": {"until": ["set"], "selection": ["any", "time-optimal"], "workers": 1, "time_limit": 60},
        "formulas": {"families": ["dac"], "per_family": 6},
        "systems": [{"kind": "file", "path": str(ROOT / "corpus" / "systems" / "example.json")},
                    {"kind": "random", "name": "r", "seeds": [1, 2], "knobs": {"max_states": 5, "ap": ["a", "b", "c"]}}]}))
    return CompareJob(load_corpus(p), tmp_path / "out")


def test_reused_processes_give_the_records_of_fresh_ones(tmp_path):
    job = _tiny(tmp_path)
    n = len(job.corpus.pairs())
    fresh, fstats = _records(job, range(n), reuse=False)
    reused, rstats = _records(job, range(n), reuse=True)
    backwards, _ = _records(job, range(n - 1, -1, -1), reuse=True)
    assert fstats["processes"] >= n - 1  # the last end frame may still be on its way
    assert rstats["processes"] < n / 2  # the processes were reused
    assert reused == fresh
    assert backwards == fresh
    # pair 8 after pair 7 in one process: the pair a reset of Spot's formula numbers got wrong
    pair8 = json.loads(fresh[8])
    assert [r["verdict"] for r in pair8["runs"]] == ["sound", "sound"]


@pytest.mark.slow
def test_reused_processes_give_the_records_of_fresh_ones_on_a_campaign(tmp_path):
    from tltcheck.harness.campaign import load_config

    cfg = load_config("tree-game-check", {"cases": 150, "output": str(tmp_path)})
    fresh, _ = _records(cfg, range(150), reuse=False)
    reused, stats = _records(cfg, range(150), reuse=True)
    assert stats["processes"] < 20
    assert reused == fresh
