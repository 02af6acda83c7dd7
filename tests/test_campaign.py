"""The campaign runner: configuration errors, determinism, isolation of bad
cases, resumption after SIGKILL, shrinking and replay, and Dask."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tltcheck.harness import campaign as cp
from tltcheck.errors import ScenarioError
from tltcheck.harness.properties import HOLDS, PROPERTIES

PY = sys.executable
ROOT = Path(__file__).resolve().parents[1]

BASE = """
[campaign]
name = "{name}"
seed = {seed}
cases = {cases}
workers = {workers}
time_limit = {time_limit}
memory_limit = {memory_limit}
output = "{output}"
chunk = 7

[system]
max_states = 4
max_inputs = 2
max_successors = 2

[formula]
generator = "formulas"
min_size = 3
max_size = 8

[check]
properties = {properties}
until = ["set", "layered"]
selection = ["any"]

[shrink]
enabled = {shrink}
max_steps = 60
time_limit = 10.0
"""


def write_config(tmp_path, name="t", seed=1, cases=30, workers=2, time_limit=20.0, memory_limit=2048,
                 properties=("root_subset_winning", "certified_subset_root_winning"), output=None, extra="",
                 shrink=True):
    out = output or (tmp_path / "reports")
    text = BASE.format(name=name, seed=seed, cases=cases, workers=workers, time_limit=time_limit,
                       memory_limit=memory_limit, output=out, properties=json.dumps(list(properties)),
                       shrink=str(shrink).lower()) + extra
    p = tmp_path / f"{name}-{seed}-{cases}.toml"
    p.write_text(text)
    return p


def records(path):
    """Results by index, without the fields that measure the run rather than the case."""
    out = {}
    for line in Path(path).read_text().splitlines():
        rec = json.loads(line)
        rec.pop("seconds", None)
        rec.pop("fingerprint", None)  # names the campaign: differs between the two runs compared
        assert rec["index"] not in out, f"case {rec['index']} is recorded twice"
        out[rec["index"]] = rec
    return out


def cli(*args, **kw):
    return subprocess.run([PY, "-m", "tltcheck.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=kw.pop("timeout", 300), **kw)


# ------------------------------------------------------------------ config
@pytest.mark.parametrize("section, text, field", [
    ("campaign", "[campaign]\ncases = -3\n", "campaign.cases"),
    ("campaign", "[campaign]\nworkrs = 2\n", "campaign.workrs"),
    ("system", "[system]\nmax_state = 3\n", "system.max_state"),
    ("system", "[system]\nmin_states = 5\nmax_states = 2\n", "system"),
    ("formula", "[formula]\ngenerator = \"nope\"\n", "formula.generator"),
    ("formula", "[formula]\nweights = { Until = 2 }\n", "formula"),
    ("check", "[check]\nproperties = [\"root_in_w\"]\n", "check.properties"),
    ("check", "[check]\nuntil = [\"eager\"]\n", "check.until"),
    ("shrink", "[shrink]\nmax_steps = \"many\"\n", "shrink.max_steps"),
    ("top", "[campain]\n", "campain"),
])
def test_bad_config_names_file_and_field(tmp_path, section, text, field):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as err:
        cp.load_config(p)
    assert str(p) in str(err.value) and f"field {field!r}" in str(err.value)


def test_bad_config_exits_2_with_one_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[campaign]\ncases = 0\n")
    r = cli("campaign", p)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "campaign.cases" in r.stderr and str(p) in r.stderr
    p.write_text("[campaign\n")
    r = cli("campaign", p)
    assert r.returncode == 2 and "not valid TOML" in r.stderr


def test_project_campaigns_load():
    for p in sorted((ROOT / "corpus" / "campaigns").glob("*.toml")):
        cfg = cp.load_config(p)
        assert cfg.cases > 0 and cfg.properties


# ------------------------------------------------------------ determinism
def test_cases_depend_on_seed_and_index_only(tmp_path):
    cfg = cp.load_config(write_config(tmp_path))
    a = [cp.generate_case(cfg, i).to_dict() for i in (5, 1, 3)]
    b = [cp.generate_case(cfg, i).to_dict() for i in (1, 3, 5)]
    assert a == [b[2], b[0], b[1]]
    # the same case in another process
    code = ("import json,sys; from tltcheck.harness import campaign as cp; "
            f"cfg = cp.load_config({str(write_config(tmp_path))!r}); "
            "print(json.dumps(cp.generate_case(cfg, 3).to_dict()))")
    out = subprocess.run([PY, "-c", code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == json.loads(json.dumps(b[1]))


def test_torn_last_line_is_cut_and_resumed(tmp_path):
    p = tmp_path / "r.jsonl"
    p.write_text('{"index": 0, "status": "ok"}\n{"index": 1, "status": "ok"}\n{"index": 2, "sta')
    got = cp.read_results(p, repair=True)
    assert sorted(got) == [0, 1]
    assert p.read_text().endswith('"ok"}\n') and p.read_text().count("\n") == 2


def test_resume_refuses_another_configuration(tmp_path):
    cfg = cp.load_config(write_config(tmp_path, cases=3, properties=["root_subset_winning"]))
    cp.run_campaign(cfg, progress=False)
    other = cp.load_config(write_config(tmp_path, cases=3, properties=["root_equals_winning_exact"]))
    with pytest.raises(ScenarioError, match="another configuration"):
        cp.run_campaign(other, progress=False)
    assert cp.run_campaign(other, progress=False, fresh=True)["cases_done"] == 3


# -------------------------------------------------------------- isolation
@pytest.fixture
def misbehaving_properties():
    """Properties that crash, hang, blow memory, block the timer or kill their worker on chosen cases
    (tests/faults/planted.py)."""
    import sys

    from tltcheck import plugins
    from tltcheck.harness import properties

    def unregister(names):
        for n in names:  # pytest's doctest collection may have imported planted.py as a module of its own
            for d in (PROPERTIES, properties._ORIGINS, properties._BY_FUNCTION):
                d.pop(n, None)

    unregister([f"t_{k}" for k in ("crash", "sleep", "memory", "raise", "block", "killworker")])
    plugin = plugins.load(str(ROOT / "tests" / "faults" / "planted.py"))

    planted = sys.modules[plugin.module]
    yield list(planted.NAMES)
    plugins._forget(plugin)
    unregister(planted.NAMES)
    sys.modules.pop(plugin.module, None)


def test_bad_cases_are_recorded_and_the_campaign_goes_on(tmp_path, misbehaving_properties):
    cfg = cp.load_config(write_config(tmp_path, cases=8, time_limit=1.0, memory_limit=512,
                                      properties=misbehaving_properties, shrink=False))
    cp.run_campaign(cfg, progress=False)
    got = records(cfg.results_path)
    assert sorted(got) == list(range(8))
    assert got[1]["status"] == "crash" and got[1]["signal"] == "SIGSEGV"
    assert got[2]["status"] == "timeout" and not got[2].get("killed")
    assert got[3]["status"] == "memory"
    assert got[4]["status"] == "ok"
    assert [r["status"] for r in got[4]["results"] if r["property"] == "t_raise"] == ["error"]
    assert got[5]["status"] == "timeout" and got[5]["killed"]
    # case 6 kills its worker: it is lost with it, and case 7, queued behind it, runs on a fresh worker
    assert got[6]["status"] == "crash" and got[6]["worker_died"] and got[6]["signal"] == "SIGKILL"
    for i in (0, 7):
        assert got[i]["status"] == "ok" and all(r["status"] == HOLDS for r in got[i]["results"])
    # lost cases still say what they were
    assert "formula" in got[1] and got[1]["system"]["states"] >= 1


# ------------------------------------------------------- kill -9, restart
def test_sigkill_and_restart_equals_an_uninterrupted_run(tmp_path):
    cases = 120
    cfg_a = write_config(tmp_path, name="killed", cases=cases)
    cfg_b = write_config(tmp_path, name="whole", cases=cases)
    res_a = tmp_path / "reports" / "killed" / "results.jsonl"
    proc = subprocess.Popen([PY, "-m", "tltcheck.cli", "campaign", str(cfg_a), "--no-progress"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if res_a.exists() and res_a.read_text().count("\n") >= 20:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the runner and its workers, mid-campaign
    proc.wait()
    partial = res_a.read_text().count("\n")
    assert 20 <= partial < cases, "the kill must land mid-campaign"
    assert cli("campaign", cfg_a, "--no-progress").returncode == 0
    assert cli("campaign", cfg_b, "--no-progress").returncode == 0
    a, b = records(res_a), records(tmp_path / "reports" / "whole" / "results.jsonl")
    assert sorted(a) == list(range(cases))
    for i in range(cases):
        assert a[i] == b[i], (i, a[i], b[i])
    assert res_a.read_text().count("\n") == cases  # nothing duplicated


# ------------------------------------------------------ shrink and replay
def test_failures_are_shrunk_stored_and_replay(tmp_path):
    # the first cases of this seed include over-claims of the paper's rules (root ⊄ W)
    cfg = cp.load_config(ROOT / "corpus" / "campaigns" / "quality-overclaim.toml",
                         {"cases": 24, "seed": 7, "output": str(tmp_path / "reports")})
    summary = cp.run_campaign(cfg, progress=False)
    fails = [fl for r in records(cfg.results_path).values() for fl in r.get("failures", [])]
    assert fails, "this seed finds over-claims of the paper's rules"
    small = summary["smallest_failures"]["root_subset_winning"]
    assert small["states"] <= 4
    for fl in fails[:3]:
        data = json.loads((cfg.directory / fl["file"]).read_text())
        assert data["format"] == cp.CASE_FORMAT and data["result"]["status"] == "violated"
        assert data["system"]["states"] <= data["original"]["system"]["states"]
        assert "closed_loop_witness" in data
        r = cli("campaign", "--replay", cfg.directory / fl["file"], "--json")
        assert r.returncode == 1 and json.loads(r.stdout)["result"]["status"] == "violated"
        r = cli("campaign", "--replay", cfg.directory / fl["file"])  # text by default
        assert r.returncode == 1 and "now: violated  (still fails)" in r.stdout
        # tltcheck replay takes the same file: exit 0 because the failure reproduces
        r = cli("replay", cfg.directory / fl["file"], "--json")
        assert r.returncode == 0 and json.loads(r.stdout)["result"]["status"] == "violated"


# ------------------------------------------------------------------- dask
def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_dask_cluster_gives_the_local_results(tmp_path):
    # distributed is in the test extra: in CI a missing install is a failure, not a skip
    if not os.environ.get("CI"):
        pytest.importorskip("distributed")
    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    bindir = Path(PY).parent
    dask = str(bindir / "dask") if (bindir / "dask").exists() else "dask"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "True"}
    sched = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp_path)
    worker = None
    try:
        worker = subprocess.Popen([dask, "worker", addr, "--nthreads", "2", "--nworkers", "1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp_path)
        from distributed import Client

        with Client(addr, timeout=60) as c:
            c.wait_for_workers(1, timeout=60)
        cfg_d = write_config(tmp_path, name="dask", cases=40)
        cfg_l = write_config(tmp_path, name="local", cases=40)
        r = cli("campaign", cfg_d, "--scheduler", addr, "--no-progress")
        assert r.returncode == 0, r.stderr
        assert cli("campaign", cfg_l, "--no-progress").returncode == 0
        d = records(tmp_path / "reports" / "dask" / "results.jsonl")
        l = records(tmp_path / "reports" / "local" / "results.jsonl")
        assert sorted(d) == list(range(40))
        for i in range(40):
            for rec in (d[i], l[i]):
                for fl in rec.get("failures", []):
                    fl.pop("file", None)
            assert d[i] == l[i], i
        # a property and a rule set from plug-in files (examples/plugins): the Dask worker loads
        # them before its first chunk, as every case process does, and the records are the local ones
        ex = ROOT / "examples" / "plugins"
        for f in ("deadlocks.py", "bounded.py"):
            (tmp_path / f).write_bytes((ex / f).read_bytes())
        for out in ("plugdask", "pluglocal"):
            (tmp_path / f"{out}.toml").write_text((ex / "campaign.toml").read_text().replace(
                'name = "plugin-deadlocks"', f'name = "plugin-deadlocks"\noutput = "{tmp_path / out}"'))
        r = cli("campaign", tmp_path / "plugdask.toml", "--scheduler", addr, "--no-progress")
        assert r.returncode == 0, r.stderr
        assert cli("campaign", tmp_path / "pluglocal.toml", "--no-progress").returncode == 0
        d, l = (records(tmp_path / out / "plugin-deadlocks" / "results.jsonl") for out in ("plugdask", "pluglocal"))
        assert sorted(d) == list(range(12)) and d == l
        assert all(sorted(r["plugins"]) == ["bounded", "deadlocks"] for r in d.values())
    finally:
        for p in (worker, sched):
            if p is not None:
                p.terminate()
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()


def test_unreachable_scheduler_is_an_error(tmp_path):
    pytest.importorskip("distributed")
    cfg = write_config(tmp_path, cases=2)
    r = cli("campaign", cfg, "--scheduler", f"tcp://127.0.0.1:{free_port()}", "--connect-timeout", "2",
            "--no-progress", timeout=120)
    assert r.returncode == 2 and "Dask scheduler" in r.stderr
