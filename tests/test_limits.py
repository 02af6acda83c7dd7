"""Regression tests of issues 16 and 25 (nothing lost, nothing mixed, nothing unbounded; then case-study
runs, symlinks, the cache and the Python API's bad input), one or more per item: ``test_N_...`` for
issue 16's item N, ``test_25_N_...`` for issue 25's (its item 19 is ``test_9_sigint_...``).

Each test plants the situation the issue reported and asserts the new
behaviour; docs/limits.md states the policy. The kill-and-resume soak and
the planted faults that need a whole run live in tests/faults/ (slow tier).
"""

from __future__ import annotations

import json
import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tltcheck.cli import main
from tltcheck.errors import OutputError, ScenarioError
from tltcheck.harness import campaign as cp
from tltcheck.harness.compare import run_compare
from tltcheck.harness.corpus import load_corpus_data
from tltcheck.harness.runner import ResultsStore, read_results

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
SYSTEM = ROOT / "corpus" / "systems" / "example.json"

CAMPAIGN = """
[campaign]
name = "{name}"
seed = 1
cases = {cases}
workers = 2
time_limit = {time_limit}
output = "{output}"

[system]
max_states = 3
max_inputs = 2

[formula]
generator = "formulas"
max_size = 5

[check]
properties = ["root_subset_winning"]
until = ["set"]
selection = ["any"]
"""

CORPUS = {"format": "tltcheck.corpus/1", "name": "tiny",
          "compare": {"until": ["set"], "selection": ["any"], "workers": 2, "time_limit": 30},
          "systems": [{"kind": "file", "path": str(SYSTEM), "formulas": ["F a", "G F b", "a U b"]}]}


def campaign_file(tmp_path, name="c", cases=6, time_limit="20.0", extra=""):
    p = tmp_path / f"{name}.toml"
    p.write_text(CAMPAIGN.format(name=name, cases=cases, time_limit=time_limit, output=tmp_path / "out") + extra)
    return p


def one_line_error(capsys, argv, code=2) -> str:
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# ------------------------------------------------------------- 1. resume
def test_1_resume_never_deletes_a_valid_record(tmp_path):
    cfg = cp.load_config(campaign_file(tmp_path))
    cp.run_campaign(cfg, progress=False)
    lines = cfg.results_path.read_bytes().splitlines(keepends=True)
    lines[2] = b'{"index": 2, "status": "ok", corrupt\n'
    cfg.results_path.write_bytes(b"".join(lines))
    before = cfg.results_path.read_bytes()
    with pytest.raises(ScenarioError, match=r"results\.jsonl: line 3: not a result record.*nothing was changed"):
        cp.run_campaign(cfg, progress=False)
    assert cfg.results_path.read_bytes() == before  # nothing deleted
    # a torn last line (a kill in mid-write) is the one thing repaired
    good = b"".join(lines[:2] + lines[3:])
    cfg.results_path.write_bytes(good + b'{"index": 9, "sta')
    cp.run_campaign(cfg, progress=False)
    assert sorted(read_results(cfg.results_path)) == list(range(6))
    assert cfg.results_path.read_bytes().startswith(good)


# -------------------------------------------------- 2. concurrent writers
def test_2_a_second_run_into_a_locked_directory_fails_at_once(tmp_path):
    cfg = cp.load_config(campaign_file(tmp_path))
    with ResultsStore(cfg.directory, "campaign.json", cfg.fingerprint(), cfg.source):
        t0 = time.monotonic()
        with pytest.raises(OutputError, match="another tltcheck run is writing this directory"):
            cp.run_campaign(cfg, progress=False)
        assert time.monotonic() - t0 < 60  # not waiting for the lock (the holder keeps it until the end)
    cp.run_campaign(cfg, progress=False)  # the lock went with its holder


def test_2_compare_twice_at_once_is_refused(tmp_path):
    corpus = load_corpus_data(CORPUS, "<t>")
    job_dir = tmp_path / "compare" / "tiny"
    from tltcheck.harness.compare import CompareJob

    job = CompareJob(corpus, tmp_path)
    with ResultsStore(job_dir, "compare.json", job.fingerprint(), "<t>"):
        with pytest.raises(OutputError, match="another tltcheck run is writing this directory"):
            run_compare(corpus, output=tmp_path, progress=False)


def test_2_report_counts_a_file_named_twice_once(tmp_path, capsys):
    corpus = load_corpus_data(CORPUS, "<t>")
    run_compare(corpus, output=tmp_path, progress=False)
    d = tmp_path / "compare" / "tiny"
    # and an index written twice (by two runs before the lock existed) once
    with open(d / "results.jsonl", "ab") as fh:
        fh.write((d / "results.jsonl").read_bytes().splitlines(keepends=True)[0])
    assert main(["report", str(d), str(d), str(d / "results.jsonl"), "--out", str(tmp_path / "r")]) == 0
    assert json.loads((tmp_path / "r" / "report.json").read_text())["pairs_compared"] == 3


# ------------------------------------------------------- 3. fingerprint
def test_3_records_of_another_configuration_are_refused_without_the_metadata(tmp_path):
    cfg = cp.load_config(campaign_file(tmp_path))
    cp.run_campaign(cfg, progress=False, max_new=2)
    (cfg.directory / "campaign.json").unlink()  # the bypass of the issue
    other = cp.load_config(campaign_file(tmp_path, extra="\n[shrink]\nenabled = false\n"))
    assert other.directory == cfg.directory
    with pytest.raises(ScenarioError, match="holds 2 record\\(s\\) of another configuration or version"):
        cp.run_campaign(other, progress=False)
    # a corpus whose variants changed, after compare.json was deleted
    corpus = load_corpus_data(dict(CORPUS, compare=dict(CORPUS["compare"], until=["set", "layered"])), "<t>")
    run_compare(corpus, output=tmp_path, progress=False, max_new=1)
    (tmp_path / "compare" / "tiny" / "compare.json").unlink()
    with pytest.raises(ScenarioError, match="another configuration or version"):
        run_compare(load_corpus_data(CORPUS, "<t>"), output=tmp_path, progress=False)


def test_3_the_fingerprint_covers_the_tltcheck_and_spot_versions(monkeypatch):
    import spot

    import tltcheck

    cfg = cp.CampaignConfig.from_dict({"campaign": {"name": "t"}}, "<t>")
    fp = cfg.fingerprint()
    monkeypatch.setattr(tltcheck, "__version__", "9.9.9")
    assert cfg.fingerprint() != fp
    monkeypatch.undo()
    monkeypatch.setattr(spot, "version", lambda: "0.0.1")
    assert cfg.fingerprint() != fp


# ----------------------------------------------------------- 4. replay
def test_4_replay_derives_the_formula_from_the_witness_itself(tmp_path, capsys):
    d = tmp_path / "w"
    assert main(["check", str(SYSTEM), "-f", "G F a", "--out", str(d)]) == 1
    capsys.readouterr()
    w = json.loads((d / "witness-1.json").read_text())
    assert w["controller"]["formula"] == "GFa"
    w["formula"] = "G a"  # edited, controller.formula left alone
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(w))
    assert main(["replay", str(edited)]) == 1
    out = capsys.readouterr().out
    assert "does NOT show a violation" in out
    assert ("the controller rebuilt for the witness's formula (field 'formula') has formula 'Ga', "
            "but field 'controller.formula' says 'GFa'") in out
    assert main(["replay", str(d / "witness-1.json")]) == 0
    out = capsys.readouterr().out
    for what in ("checked: system: 5 states", "checked: formula: GFa (field 'formula')",
                 "rebuilt from field 'controller' for the witness's formula", "Post(x, u)",
                 "Spot accepts the lasso's word"):
        assert what in out, out


# ---------------------------------------------------- 5. names, 6. NaN
@pytest.mark.parametrize("name", ["..", ".", ".hidden"])
def test_5_a_name_cannot_leave_the_output_directory(tmp_path, capsys, name):
    p = tmp_path / "c.toml"
    p.write_text(CAMPAIGN.format(name=name, cases=1, time_limit=1.0, output=tmp_path / "out"))
    (tmp_path / "results.jsonl").write_text("precious\n")
    line = one_line_error(capsys, ["campaign", p, "--fresh", "--no-progress"])
    assert "field 'campaign.name'" in line
    assert (tmp_path / "results.jsonl").read_text() == "precious\n"
    with pytest.raises(ScenarioError, match="field 'name'"):
        load_corpus_data(dict(CORPUS, name=name), "<t>")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_6_15_nan_and_inf_are_not_settings(tmp_path, capsys, value):
    assert "campaign.time_limit" in one_line_error(capsys, ["campaign", campaign_file(tmp_path, time_limit=value)])
    p = tmp_path / "w.toml"
    p.write_text(CAMPAIGN.format(name="w", cases=1, time_limit=1.0, output=tmp_path).replace(
        'generator = "formulas"', f'generator = "formulas"\nweight = {value}'))
    assert "formula.weight" in one_line_error(capsys, ["campaign", p])
    with pytest.raises(ScenarioError, match="compare.time_limit"):
        load_corpus_data(dict(CORPUS, compare={"time_limit": float(value)}), "<t>")


# ------------------------------------------- 7, 9. bounded Spot on the CLI
def _heavy_system(tmp_path) -> tuple[Path, str]:
    ap = [f"a{i}" for i in range(12)] + [f"b{i}" for i in range(12)]
    sys_ = {"format": "tltcheck.cts/1", "states": 2, "inputs": 1, "ap": ap, "labels": {a: [0] for a in ap},
            "transitions": [[0, 0, [1]], [1, 0, [0]]]}
    p = tmp_path / "many.json"
    p.write_text(json.dumps(sys_))
    return p, " & ".join(f"(GF a{i} | FG b{i})" for i in range(12))  # Spot does not finish this


@pytest.mark.parametrize("command", [["solve", "--engine", "automaton"], ["check"], ["modelcheck"]])
def test_9_spot_on_the_cli_runs_under_a_time_limit(tmp_path, command):
    system, f = _heavy_system(tmp_path)
    t0 = time.monotonic()
    r = subprocess.run([PY, "-m", "tltcheck.cli", command[0], str(system), "-f", f, *command[1:],
                        "--time-limit", "1.5"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and time.monotonic() - t0 < 120  # Spot alone would not finish: the limit stopped it
    assert r.stderr.strip() == (f"tltcheck {command[0]}: error: stopped after the time limit of 1.5 s "
                                "(raise it with --time-limit; tltcheck docs limits)")


def _default_sigint():
    # A shell starts a background job (``pytest ... &``) with SIGINT ignored, and a child inherits that:
    # the command then rightly ignores Ctrl-C (as Python and every POSIX tool do). That, not the load,
    # is what made this test time out when several test runs shared the machine (issue 25, item 19).
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _cpu_seconds(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def test_9_sigint_is_honoured_promptly_inside_spot(tmp_path):
    """Ctrl-C inside Spot ends the command (measured: 0.11 s on 2 idle cores).

    What this pins is that the signal is honoured while Spot runs, not how fast
    the machine is (speed belongs in benchmarks): the signal is sent once the
    bounded child has spent a second of CPU inside the translation (which never
    finishes: a run that ignored the signal would only end at its 900 s time
    limit), and the bound on the exit is generous (issue 25, item 19: it must
    pass at load 4 on 2 cores)."""
    system, f = _heavy_system(tmp_path)
    p = subprocess.Popen([PY, "-m", "tltcheck.cli", "check", str(system), "-f", f], stderr=subprocess.PIPE,
                         text=True, preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 300
        child = None
        while time.monotonic() < deadline and p.poll() is None:
            kids = _children(p.pid)
            if kids and _cpu_seconds(kids[0]) >= 1.0:
                child = kids[0]
                break
            time.sleep(0.05)
        assert child is not None, "the bounded computation never started"
        p.send_signal(signal.SIGINT)
        rc = p.wait(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert rc == 130
    assert p.stderr.read().strip() == "tltcheck check: interrupted"
    assert not Path(f"/proc/{child}").exists() or "Z" in Path(f"/proc/{child}/stat").read_text().rsplit(")", 1)[1][:3]


def test_9_the_memory_limit_is_a_one_line_error(tmp_path):
    system, f = _heavy_system(tmp_path)
    r = subprocess.run([PY, "-m", "tltcheck.cli", "check", str(system), "-f", f, "--memory-limit", "1"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "(the limit is 1 MiB: raise it with --memory-limit; tltcheck docs limits)" in r.stderr


def test_9_bad_limit_flags(capsys):
    assert "--time-limit must be" in one_line_error(capsys, ["solve", SYSTEM, "-f", "F a", "--time-limit", "nan"])
    assert "--time-limit must be" in one_line_error(capsys, ["solve", SYSTEM, "-f", "F a", "--time-limit", "inf"])
    assert "--memory-limit must be" in one_line_error(capsys, ["solve", SYSTEM, "-f", "F a", "--memory-limit", "-3"])


# ------------------------------------------ 10, 11. unbounded work, sizes
def test_10_knobs_and_cases_are_bounded_before_any_draw(tmp_path, capsys):
    t0 = time.monotonic()
    p = tmp_path / "k.toml"
    p.write_text(CAMPAIGN.format(name="k", cases=1, time_limit=1.0, output=tmp_path).replace(
        "max_states = 3", "max_states = 1000000000"))
    assert "over the limit of 10000 for a generator knob" in one_line_error(capsys, ["campaign", p])
    assert "campaign.cases" in one_line_error(capsys, ["campaign", campaign_file(tmp_path, cases=10**12)])
    rnd = {"kind": "random", "seed": 1, "knobs": {"max_states": 10**9}}
    with pytest.raises(ScenarioError, match="knobs.max_states.*over the limit"):
        load_corpus_data(dict(CORPUS, systems=[rnd]), "<t>")
    fam = load_corpus_data(dict(CORPUS, formulas={"families": ["LTL_AND_F"]}), "<t>")
    with pytest.raises(ScenarioError, match="'LTL_AND_F' has no last formula: give per_family"):
        fam.pairs()
    assert time.monotonic() - t0 < 120  # no draw of a billion states happened


def test_11_sizes_are_refused_before_allocation(tmp_path, capsys):
    from tltcheck.abstraction.grid import Grid
    from tltcheck.errors import InvalidArgument
    from tltcheck.gridworld import grid_world
    from tltcheck.system import CTS

    big = {"kind": "grid", "name": "g", "width": 100000, "height": 10000, "regions": {"p": [[0, 0]]}}
    with pytest.raises(ScenarioError, match="1000000000 grid cells is over the limit of 10000000"):
        load_corpus_data(dict(CORPUS, systems=[big]), "<t>")
    with pytest.raises(InvalidArgument, match="grid cells is over the limit"):
        grid_world(100000, 10000, {"p": [(0, 0)]})
    with pytest.raises(InvalidArgument, match="grid cells is over the limit"):
        Grid.from_bounds([0, 0], [1e5, 1e5], 1.0)
    with pytest.raises(InvalidArgument, match="1000000000 states is over the limit"):
        CTS.from_edges(10**9, 1, [], [], [])
    p = tmp_path / "huge.json"
    p.write_text(json.dumps({"format": "tltcheck.cts/1", "states": 10**9, "inputs": 1, "ap": [], "transitions": []}))
    line = one_line_error(capsys, ["solve", p, "-f", "true"])
    assert "1000000000 states is over the limit of 10000000 (set TLTCHECK_MAX_STATES" in line


# ------------------------------------------------ 12-14. deep or huge input
def test_12_deeply_nested_formulas(capsys):
    line = one_line_error(capsys, ["solve", SYSTEM, "-f", "X " * 400 + "a"])
    assert "nested 401 levels deep, over the limit of 200" in line
    assert main(["solve", str(SYSTEM), "-f", "X " * 190 + "a"]) == 0  # under the limit: works
    capsys.readouterr()


def test_13_14_deep_json_toml_and_huge_integers(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    assert "not valid JSON: nested too deeply" in one_line_error(capsys, ["solve", deep, "-f", "a"])
    huge = tmp_path / "huge.json"
    huge.write_text('{"format": "tltcheck.cts/1", "states": ' + "9" * 5000 + "}")
    assert "not valid JSON: Exceeds the limit (4300 digits)" in one_line_error(capsys, ["solve", huge, "-f", "a"])
    toml = tmp_path / "deep.toml"
    toml.write_text("x = " + "[" * 100000 + "]" * 100000 + "\n")
    assert "not valid TOML: nested too deeply" in one_line_error(capsys, ["campaign", toml])
    wit = tmp_path / "w.json"
    wit.write_text("[" * 100000 + "]" * 100000)
    assert "nested too deeply" in one_line_error(capsys, ["replay", wit])


# ---------------------------------------------------- 16. corrupt metadata
def test_16_a_corrupt_metadata_file_on_resume(tmp_path, capsys):
    cfgp = campaign_file(tmp_path, cases=2)
    assert main(["campaign", str(cfgp), "--no-progress"]) == 0
    capsys.readouterr()
    meta = tmp_path / "out" / "c" / "campaign.json"
    meta.write_text('{"format": "tltcheck.campaign/1", "fing')
    line = one_line_error(capsys, ["campaign", cfgp, "--no-progress"])
    assert f"{meta}: not valid JSON" in line
    corpus = load_corpus_data(CORPUS, "<t>")
    run_compare(corpus, output=tmp_path, progress=False, max_new=1)
    (tmp_path / "compare" / "tiny" / "compare.json").write_text("[1, 2")
    with pytest.raises(ScenarioError, match="compare.json: not valid JSON"):
        run_compare(corpus, output=tmp_path, progress=False)


# ------------------------------------------------------------ 17-19, 21
def test_17_atomic_files_get_the_ordinary_mode(tmp_path):
    from tltcheck.records import write_json_atomic

    old = os.umask(0o022)
    try:
        write_json_atomic(tmp_path / "a.json", {"x": 1})
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o644


def test_18_the_title_is_escaped_in_the_markdown(tmp_path, capsys):
    corpus = load_corpus_data(CORPUS, "<t>")
    run_compare(corpus, output=tmp_path, progress=False)
    title = "<script>x</script> *bold* [a](b)\n# heading"
    assert main(["report", str(tmp_path / "compare" / "tiny"), "--out", str(tmp_path / "r"), "--title", title]) == 0
    first = (tmp_path / "r" / "report.md").read_text().splitlines()[0]
    assert first == r"# \<script\>x\</script\> \*bold\* \[a\](b) \# heading"


def test_19_abstract_out_names_what_it_writes(tmp_path, capsys):
    line = one_line_error(capsys, ["abstract", "example1_workspace", "--out", tmp_path / "abs.txt"])
    assert "--out must name a .npz file" in line and not list(tmp_path.iterdir())
    line = one_line_error(capsys, ["abstract", "example1_workspace", "--out", "/proc/abs.npz"])
    assert line.startswith("tltcheck abstract: error: /proc/abs.npz: cannot write file") and ".tmp" not in line


def test_21_a_reused_witness_dir_does_not_mix_formulas(tmp_path, capsys):
    d = tmp_path / "w"
    assert main(["check", str(SYSTEM), "-f", "G F a", "--out", str(d)]) == 1
    assert main(["check", str(SYSTEM), "-f", "G F a", "--out", str(d)]) == 1  # the same run again
    capsys.readouterr()
    before = sorted(p.name for p in d.iterdir())
    line = one_line_error(capsys, ["check", SYSTEM, "-f", "F G a", "--out", d])
    assert "--out already holds a witness of formula 'GFa'" in line
    assert sorted(p.name for p in d.iterdir()) == before


def test_memory_limit_under_a_lower_hard_limit_from_the_shell():
    """``ulimit -v`` in the shell sets a hard limit the process cannot raise:
    limit_memory must keep it instead of failing with 'not allowed to raise
    maximum limit'."""
    import subprocess
    import sys

    code = ("import resource; from tltcheck.limits import limit_memory; "
            "resource.setrlimit(resource.RLIMIT_AS, (6 * 2**30, 6 * 2**30)); "
            "limit_memory(10**6); print(resource.getrlimit(resource.RLIMIT_AS))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f"({6 * 2**30}, {6 * 2**30})"


# ===================================================================== issue 25
# Reliability, third round: one test (or a few) per item; the soak of `run` is in tests/faults/soak.py.
RUN = ["run", "example4", "--realizations", "2", "--steps", "15", "--no-figures"]


def _tiny_abstraction(directory=None, use_cache=True):
    import numpy as np

    from tltcheck.abstraction.dynamics import get_model
    from tltcheck.abstraction.grid import Grid, InputSet
    from tltcheck.abstraction.store import cached_transitions

    return cached_transitions(get_model("single_integrator", dim=1), Grid.from_bounds([0.0], [40.0], [1.0]),
                              InputSet(np.array([[1.0], [-1.0]])), directory=directory, use_cache=use_cache)


def test_25_1_a_concurrent_run_is_refused_and_every_record_is_fingerprinted(tmp_path, capsys, monkeypatch):
    from filelock import FileLock

    monkeypatch.chdir(ROOT)
    out = tmp_path / "D"
    assert main([*RUN, "--out", str(out)]) == 0
    capsys.readouterr()
    recs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert [r["index"] for r in recs] == [0, 1] and len({r["fingerprint"] for r in recs}) == 1
    before = (out / "runs.jsonl").read_bytes()
    with FileLock(str(out / ".lock")):  # as a run writing the directory holds it
        line = one_line_error(capsys, [*RUN, "--seed", "1000", "--out", out])
    assert "another tltcheck run is writing this directory" in line
    # a run with another seed into the same directory mixes nothing: refused in one line, --fresh starts over
    line = one_line_error(capsys, [*RUN, "--seed", "1000", "--out", out])
    assert "runs.jsonl holds 2 record(s) of another configuration or version" in line and "--fresh" in line
    assert (out / "runs.jsonl").read_bytes() == before
    assert main([*RUN, "--seed", "1000", "--out", str(out), "--fresh"]) == 0
    assert [json.loads(x)["seed"] for x in (out / "runs.jsonl").read_text().splitlines()] == [1000, 1001]
    capsys.readouterr()


def test_25_3_a_missing_or_corrupt_run_json_discards_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "D"
    assert main([*RUN, "--out", str(out)]) == 0
    before = (out / "runs.jsonl").read_bytes()
    (out / "run.json").unlink()
    assert main([*RUN, "--out", str(out)]) == 0  # the records carry their fingerprint: resumed
    assert "all 2 realizations already done" in capsys.readouterr().err
    assert (out / "runs.jsonl").read_bytes() == before
    (out / "run.json").write_text('{"format": "tltcheck.adaptive-run-progress/1", "fing')
    assert f"{out / 'run.json'}: not valid JSON" in one_line_error(capsys, [*RUN, "--out", out])
    assert (out / "runs.jsonl").read_bytes() == before and (out / "run.json").read_text().endswith("fing")


def test_25_4_results_files_are_never_opened_through_a_link(tmp_path, capsys, monkeypatch):
    from tltcheck.records import append_jsonl

    monkeypatch.chdir(ROOT)
    victim = tmp_path / "outside.txt"
    victim.write_text("user text without a final newline")
    cfgp = campaign_file(tmp_path, cases=2)
    (tmp_path / "out" / "c").mkdir(parents=True)
    (tmp_path / "out" / "c" / "results.jsonl").symlink_to(victim)
    line = one_line_error(capsys, ["campaign", cfgp, "--no-progress"])
    assert "results.jsonl: is a symbolic link; tltcheck writes no output through a link" in line
    out = tmp_path / "D"
    out.mkdir()
    (out / "runs.jsonl").symlink_to(victim)
    assert "runs.jsonl: is a symbolic link" in one_line_error(capsys, [*RUN, "--out", out])
    with pytest.raises(OutputError, match="is a symbolic link"):
        append_jsonl(out / "runs.jsonl", {"index": 0})
    (out / "runs.jsonl").unlink()
    (out / ".lock").unlink(missing_ok=True)
    (out / ".lock").symlink_to(victim)  # the lock file is opened with O_TRUNC: never through a link either
    assert ".lock: is a symbolic link" in one_line_error(capsys, [*RUN, "--out", out])
    assert victim.read_text() == "user text without a final newline"  # neither cut, emptied nor appended to


def test_25_5_run_figures_are_written_atomically_as_a_set_and_never_through_a_link(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "D"
    argv = [a for a in RUN if a != "--no-figures"] + ["--out", str(out)]
    assert main(argv) == 0
    capsys.readouterr()
    names = ["figures.html", "realization0.png", "summary.json", "tasks.png", "trajectories.png"]
    old = {n: (out / n).read_bytes() for n in names}
    victim = tmp_path / "victim.png"
    victim.write_bytes(b"precious")
    (out / "tasks.png").unlink()
    (out / "tasks.png").symlink_to(victim)
    assert "tasks.png: is a symbolic link" in one_line_error(capsys, argv)
    assert victim.read_bytes() == b"precious"
    # nothing of the set was replaced (the link was found before any rename), and no temporary file is left
    assert {n: (out / n).read_bytes() for n in names if n != "tasks.png"} == {k: v for k, v in old.items()
                                                                             if k != "tasks.png"}
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_25_6_a_corrupt_cache_entry_is_rebuilt_with_a_warning_naming_it(tmp_path, capsys, monkeypatch):
    from tltcheck.abstraction.store import CacheWarning

    ab, hit = _tiny_abstraction(tmp_path)
    assert not hit and _tiny_abstraction(tmp_path)[1]
    (npz,) = tmp_path.glob("*.npz")
    good = npz.read_bytes()
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0xFF
    for damage in (good[: len(good) // 3], b"", bytes(flipped)):
        npz.write_bytes(damage)
        with pytest.warns(CacheWarning, match=f"{npz}: cannot read abstraction arrays.*rebuilt"):
            again, hit = _tiny_abstraction(tmp_path)
        assert not hit and again.key == ab.key
        assert _tiny_abstraction(tmp_path)[1]  # the entry was replaced: the next load hits
    # on the command line: one warning line, exit 0
    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path / "cli"))
    assert main(["abstract", "example1_workspace"]) == 0
    (npz,) = (tmp_path / "cli").glob("*.npz")
    npz.write_bytes(b"")
    capsys.readouterr()
    assert main(["abstract", "example1_workspace"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"tltcheck: warning: {npz}: cannot read abstraction arrays")


def test_25_2_cache_clear_removes_only_files_that_are_cache_entries(tmp_path, capsys, monkeypatch):
    d = tmp_path / "c"
    d.mkdir()
    user = {"notes.json": b'{"mine": 1}', "data.npz": b"PK\x05\x06" + bytes(18), "a.txt": b"x",
            "0123456789abcdef01234567.json": b'{"format": "something else"}'}
    for name, data in user.items():
        (d / name).write_bytes(data)
    _tiny_abstraction(d)
    (d / ".0123456789abcdef01234567.99.tmp.npz").write_bytes(b"")  # an interrupted save
    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(d))
    assert main(["cache", "clear"]) == 0
    out = capsys.readouterr().out
    assert "removed 1 abstractions and 1 temporary file(s)" in out and "4 other files there" in out
    assert {p.name: p.read_bytes() for p in d.iterdir()} == user


def test_25_12_a_full_disk_during_a_cache_save_is_a_warning_naming_the_cache(tmp_path):
    code = ("import resource, sys, warnings; sys.path.insert(0, 'tests'); import test_limits as t; "
            "resource.setrlimit(resource.RLIMIT_FSIZE, (200, resource.RLIM_INFINITY)); "
            "warnings.simplefilter('always'); ab, hit = t._tiny_abstraction(sys.argv[1]); print(ab.n_cells, hit)")
    r = subprocess.run([PY, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0 and r.stdout.split() == ["40", "False"], r.stderr
    assert f"cannot store the abstraction in the cache {tmp_path}" in r.stderr and "File too large" in r.stderr
    assert "--no-cache" in r.stderr
    assert list(tmp_path.iterdir()) == []  # no temporary file, no entry without its sidecar


def test_25_16_cache_directory_errors_name_the_cache_and_no_cache(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("TLTCHECK_CACHE_DIR", "  ")
    line = one_line_error(capsys, ["abstract", "example1_workspace"])
    assert "TLTCHECK_CACHE_DIR='  ' is blank" in line and "--no-cache" in line
    assert not Path("  ").exists()
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path / "file" / "cache"))
    assert main(["abstract", "example1_workspace"]) == 0  # the command goes on without the cache
    err = capsys.readouterr().err
    assert f"cannot store the abstraction in the cache {tmp_path / 'file' / 'cache'}" in err and "--no-cache" in err


def test_25_18_the_cache_key_covers_the_code_and_tests_use_their_own_cache(tmp_path, monkeypatch):
    import shutil

    from tltcheck.abstraction import store
    from tltcheck.provenance import PACKAGE_DIR, files_hash

    # the tests never see the user's cache (tests/conftest.py)
    assert not str(store.cache_dir()).startswith(os.path.expanduser("~/.cache"))
    # a change anywhere in the abstraction's source changes the code version, so every key
    copy = tmp_path / "abstraction"
    shutil.copytree(PACKAGE_DIR / "abstraction", copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert files_hash(copy) == store.code_version()
    with open(copy / "transitions.py", "a") as fh:
        fh.write("\n# a change to the fill pass\n")
    assert files_hash(copy) != store.code_version()
    ab, _ = _tiny_abstraction(tmp_path / "c")
    assert _tiny_abstraction(tmp_path / "c")[1]
    monkeypatch.setattr(store, "code_version", lambda model=None: files_hash(copy))
    assert not _tiny_abstraction(tmp_path / "c")[1]  # other code: the old entry is not served


def test_25_leftover_the_fingerprint_covers_the_source(tmp_path, monkeypatch):
    from tltcheck import provenance
    from tltcheck.harness.runner import job_fingerprint

    fp = job_fingerprint({"a": 1})
    monkeypatch.setattr(provenance, "source_hash", lambda subpackage=None: "edited")
    assert job_fingerprint({"a": 1}) != fp


@pytest.mark.parametrize("value", ["nan", "inf", "1e400", "-1", "0", "lots"])
def test_25_8_tltcheck_memory_limit_gb_is_validated(tmp_path, capsys, monkeypatch, value):
    monkeypatch.setenv("TLTCHECK_MEMORY_LIMIT_GB", value)
    line = one_line_error(capsys, ["solve", SYSTEM, "-f", "F a", "--engine", "automaton"])
    assert f"TLTCHECK_MEMORY_LIMIT_GB={value!r}: must be a positive number of gigabytes" in line
    # a comparison refuses it before its first pair: nothing is recorded, so nothing is "already done" later
    from tltcheck.errors import EnvironmentSettingError

    with pytest.raises(EnvironmentSettingError, match="TLTCHECK_MEMORY_LIMIT_GB"):
        run_compare(load_corpus_data(CORPUS, "<t>"), output=tmp_path, progress=False)
    assert read_results(tmp_path / "compare" / "tiny" / "results.jsonl") == {}


def test_25_8_errors_caused_by_the_environment_do_not_count_as_done(tmp_path, capsys):
    from tltcheck.errors import EnvironmentSettingError
    from tltcheck.harness.runner import run_guarded

    class Job:  # a case that fails because of where it runs, then one that fails of itself
        time_limit, memory_limit = 10, 0

        def describe_case(self, index, payload):
            return {"formula": "F a"}

        def evaluate_case(self, index, payload, arm):
            raise (EnvironmentSettingError("TLTCHECK_X='?': bad") if payload else ValueError("the case's own bug"))

    env_rec, own_rec = run_guarded(Job(), 0, True), run_guarded(Job(), 1, False)
    assert env_rec["cause"] == "environment" and "cause" not in own_rec
    corpus = load_corpus_data(CORPUS, "<t>")
    run_compare(corpus, output=tmp_path, progress=False)
    res = tmp_path / "compare" / "tiny" / "results.jsonl"
    lines = res.read_bytes().splitlines(keepends=True)
    rec0 = json.loads(lines[0])
    planted = {**{k: rec0[k] for k in ("index", "fingerprint", "system", "formula") if k in rec0}, **env_rec}
    res.write_bytes(json.dumps({**planted, "index": rec0["index"], "fingerprint": rec0["fingerprint"]}).encode()
                    + b"\n" + b"".join(lines[1:]))
    run_compare(corpus, output=tmp_path, progress=False)  # runs the planted pair again
    assert "1 record(s) of errors caused by the environment" in capsys.readouterr().err
    again = read_results(res)
    assert again[rec0["index"]]["status"] == "ok" and len(res.read_bytes().splitlines()) == len(lines) + 1
    from tltcheck.report.results import load_results

    assert [r["status"] for r in load_results([res]) if r["index"] == rec0["index"]] == ["ok"]  # so does the report


def test_25_7_the_reports_reproduction_commands_work_with_several_witnesses(tmp_path):
    from tltcheck.report.aggregate import replay_command

    # two waiting rooms: with until=set, 'stay' keeps inside the reach set, so both are lassos
    system = {"format": "tltcheck.cts/1", "name": "two", "states": ["h1", "h2", "g"], "inputs": ["stay", "go"],
              "ap": ["g"], "labels": {"g": ["g"]},
              "transitions": [["h1", "stay", ["h1"]], ["h1", "go", ["g"]], ["h2", "stay", ["h2"]],
                              ["h2", "go", ["g"]], ["g", "stay", ["g"]]]}
    (tmp_path / "system.json").write_text(json.dumps(system))
    cmd = replay_command("system.json", "F g", "set", "any")
    env = {**os.environ, "PATH": f"{Path(PY).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    r = subprocess.run(["sh", "-c", cmd.replace("; ", " ; ")], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
    assert len(list((tmp_path / "witness").glob("witness-*.json"))) == 2
    assert r.returncode == 0, r.stderr  # the last command (replay of both files) decides
    assert r.stdout.count("replays and violates the formula") == 2 and "unrecognized" not in r.stderr


# ------------------------------------------------ 15. the public API on wrong types
def _api_calls():
    """(name, function, good keyword arguments, type of a correct result) of each public entry point."""
    import numpy as np

    import tltcheck
    from tltcheck.abstraction.regions import Region
    from tltcheck.abstraction.simulation import Run, simulate
    from tltcheck.exact.checker import CheckResult
    from tltcheck.exact.game import GameResult
    from tltcheck.system import CTS
    from tltcheck.tlt.tree import Tree

    s = tltcheck.load_system("rooms")
    ctl = tltcheck.TreeController(s, "home U out")
    ab, _ = _tiny_abstraction()
    ab = ab.with_regions({"goal": Region.boxes([[30.0, 40.0]])})
    actl = tltcheck.TreeController(ab.system, "F goal_in")
    edges = dict(n_states=3, n_inputs=1, src=[0, 1, 2], inp=[0, 0, 0], dst=[1, 2, 2], labels={"a": [2]}, ap=None,
                 initial=[0], name="s", state_names=["x", "y", "z"], input_names=["go"])
    csr = dict(n_states=2, n_inputs=1, indptr=np.array([0, 1, 2]), succ=np.array([1, 1]), labels=None, ap=None,
               initial=None, name="s")
    return [
        ("CTS.from_edges", CTS.from_edges, edges, CTS),
        ("CTS.from_csr", CTS.from_csr, csr, CTS),
        ("load_system", tltcheck.load_system, dict(path="rooms"), CTS),
        ("CTS.state_names_of", s.state_names_of, dict(states=[0, 3]), list),
        ("CTS.state_name", s.state_name, dict(x=1), str),
        ("CTS.state_index", s.state_index, dict(ref="hall"), int),
        ("build_tree", tltcheck.build_tree, dict(system=s, formula="home U out", cut_to_live=True, rules=None), Tree),
        ("TreeController", tltcheck.TreeController,
         dict(system=s, formula="F out", until="set", selection="any", simplify="bdd", monitor_rules=(), rules=None),
         tltcheck.TreeController),
        ("solve_game", tltcheck.solve_game,
         dict(system=s, formula="F out", builder=None, reachable_only=None, keep_arena=False, solver=None,
              memory_limit_gb=None), GameResult),
        ("check_closed_loop", tltcheck.check_closed_loop,
         dict(system=s, formula="home U out", controller=ctl, starts=[0, 1], max_witnesses=None), CheckResult),
        ("simulate", simulate, dict(abstraction=ab, controller=actl, x0=[0.5], steps=5, seed=0, selection="random",
                                    disturbance="uniform", until=None, record_memory=False), Run),
    ]


def _wrong_values():
    import numpy as np
    from hypothesis import strategies as st

    return st.one_of(
        st.none(), st.booleans(), st.integers(-10**20, 10**20), st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=6), st.binary(max_size=4), st.lists(st.integers(-3, 6), max_size=4),
        st.lists(st.floats(-2, 2), max_size=3), st.lists(st.text(max_size=3), max_size=3),
        st.dictionaries(st.text(max_size=3), st.integers(-2, 4), max_size=2), st.tuples(st.integers(), st.text()),
        st.sampled_from([object(), np.array([[1, 2], [3, 4]]), np.array([0.5]), np.zeros(0), np.array(["a"]),
                         np.float64(1.5), np.int64(-1), np.array([True, False, True, False]), complex(1, 2),
                         "\x1b[31m", "a\x00b", [None], {1: [0]}, {"a": [0.5]}, {"a": "x"}, 3.0, Path("rooms")]))


def test_25_15_the_public_api_on_wrong_types_raises_only_tltcheck_errors():
    """Every public entry point, fed a value of the wrong type or shape for one argument,
    returns a correct result or raises a TltcheckError that is also a TypeError or a
    ValueError, naming the argument when it is the type that is wrong. (Long run:
    HYPOTHESIS_PROFILE=campaign, 5,000 examples.)"""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from conftest import examples
    from tltcheck.errors import ArgumentTypeError, SizeLimitError, TltcheckError

    calls = _api_calls()
    tried: list[str] = []

    @settings(max_examples=examples(250), deadline=None)
    @given(st.data())
    def run(data):
        name, fn, good, result_type = data.draw(st.sampled_from(calls), label="function")
        arg = data.draw(st.sampled_from(sorted(good)), label="argument")
        bad = data.draw(_wrong_values(), label="value")
        tried.append(name)
        try:
            out = fn(**{**good, arg: bad})
        except SizeLimitError:
            assert arg == "memory_limit_gb" and 0 < bad  # a small ceiling: a correct refusal, not bad input
        except TltcheckError as exc:
            assert isinstance(exc, (TypeError, ValueError)), f"{name}({arg}={bad!r}): {type(exc).__name__}: {exc}"
            if isinstance(exc, ArgumentTypeError):
                assert arg.split("_")[0] in str(exc) or arg in str(exc), f"{name}({arg}={bad!r}): {exc}"
        else:
            assert isinstance(out, result_type), f"{name}({arg}={bad!r}) gave {out!r}"

    run()
    if os.environ.get("TLTCHECK_REPORT_EXAMPLES"):  # how many calls the run made, per function
        print({n: tried.count(n) for n in sorted(set(tried))}, len(tried))


def test_25_15_the_issues_examples_are_clear_errors_naming_the_argument():
    import tltcheck
    from tltcheck.errors import ArgumentTypeError, InvalidArgument
    from tltcheck.system import CTS

    s = tltcheck.load_system("rooms")
    ctl = tltcheck.TreeController(s, "home U out")
    cases = [
        (lambda: tltcheck.build_tree(None, "F out"), ArgumentTypeError, "system must be a CTS"),
        (lambda: tltcheck.check_closed_loop(s, "F out", None), ArgumentTypeError, "controller must be a controller"),
        (lambda: tltcheck.load_system(123), ArgumentTypeError, "path must be a file path"),
        (lambda: s.state_names_of([99]), InvalidArgument, "states: index 99 is out of range [0, 4)"),
        (lambda: s.state_names_of([-1]), InvalidArgument, "states: index -1 is out of range"),
        (lambda: tltcheck.build_tree(s, 42), ArgumentTypeError, "formula must be a string or a spot.formula, not int"),
        (lambda: CTS.from_edges(2.5, 1, [0], [0], [1]), ArgumentTypeError, "n_states must be an integer, not float"),
        (lambda: CTS.from_edges(2, 1, [0.5], [0], [1]), ArgumentTypeError, "src must hold integer"),
        (lambda: CTS.from_edges(2, 1, [0], [0], [1], {3: [0]}), ArgumentTypeError, "labels[0] must be a proposition"),
        (lambda: tltcheck.check_closed_loop(tltcheck.load_system("example"), "F a",
                                            tltcheck.TreeController(CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1],
                                                                                   {"a": [1]}), "F a")),
         InvalidArgument, "controller was built for a system of 2 states and 1 inputs"),
        (lambda: tltcheck.check_closed_loop(s, "F out", ctl, starts="hall"), ArgumentTypeError, "starts must be"),
    ]
    for call, kind, text in cases:
        with pytest.raises(kind, match=re.escape(text)) as info:
            call()
        assert isinstance(info.value, (TypeError, ValueError))


def test_25_14_control_characters_in_names_are_refused(tmp_path, capsys):
    from tltcheck.errors import InvalidArgument
    from tltcheck.system import CTS

    for bad in ("\x00", "\x07", "\x1b[31mred"):
        p = tmp_path / "ctl.json"
        p.write_text(json.dumps({"format": "tltcheck.cts/1", "states": ["ok", f"s{bad}"], "inputs": [f"u{bad}"],
                                 "ap": [], "transitions": [[0, 0, [1]], [1, 0, [1]]]}))
        line = one_line_error(capsys, ["solve", p, "-f", "true"])
        assert "field 'states[1]'" in line and "control character" in line and "\x1b" not in line
        with pytest.raises(InvalidArgument, match=r"input_names\[0\].*control character"):
            CTS.from_edges(1, 1, [0], [0], [0], input_names=[f"u{bad}"])
    # a system named by a file whose name holds one is escaped, not refused
    p = tmp_path / "odd\x1bname.json"
    p.write_text(json.dumps({"format": "tltcheck.cts/1", "states": 1, "inputs": 1, "transitions": [[0, 0, [0]]]}))
    from tltcheck import load_system

    assert load_system(p).name == "odd\\x1bname"
    # and a record edited by hand (or of an older version) shows them in the report, never sends them
    from tltcheck.report.fmt import e
    from tltcheck.report.markdown import _md_text

    assert e("s\x1b[31m\x07") == "s\\x1b[31m\\x07" and _md_text("s\x00") == "s\\\\x00"


def test_25_17_a_syntax_error_in_a_long_formula_quotes_an_excerpt(capsys):
    f = " & ".join(f"F a{i % 5}" for i in range(6000)) + " & (("
    assert len(f) > 40000
    line = one_line_error(capsys, ["solve", SYSTEM, "-f", f])
    assert len(line) < 400 and f"({len(f)} characters; from column" in line and "syntax error" in line


def test_25_11_a_declared_size_is_checked_before_allocation(tmp_path, capsys):
    from tltcheck.errors import InvalidArgument
    from tltcheck.system import CTS

    p = tmp_path / "wide.json"
    p.write_text(json.dumps({"format": "tltcheck.cts/1", "states": 9_000_000, "inputs": 200, "ap": [],
                             "transitions": []}))
    line = one_line_error(capsys, ["solve", p, "-f", "true", "--memory-limit", "0"])
    assert ("field 'states': 1800000000 (state, input) pairs (9000000 states x 200 inputs) is over the limit of "
            "100000000 (set TLTCHECK_MAX_SYSTEM_PAIRS") in line
    with pytest.raises(InvalidArgument, match="over the limit of 100000000"):
        CTS.from_edges(9_000_000, 200, [], [], [])


def test_25_10_an_empty_campaign_file_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = tmp_path / "empty.toml"
    p.write_text("")
    line = one_line_error(capsys, ["campaign", p, "--no-progress"])
    assert "empty.toml" in line and "[campaign]" in line
    assert not (tmp_path / "reports").exists()
    p.write_text("# only a comment\n")
    assert "[campaign]" in one_line_error(capsys, ["campaign", p, "--no-progress"])


def test_25_9_junit_output_is_valid_xml_whatever_the_names(tmp_path, capsys):
    import xml.etree.ElementTree as ET

    cfgp = campaign_file(tmp_path, cases=2)
    assert main(["campaign", str(cfgp), "--no-progress"]) == 0
    capsys.readouterr()
    odd = tmp_path / "out" / "c\x1b[31m\x07"
    (tmp_path / "out" / "c").rename(odd)
    res = odd / "results.jsonl"
    lines = res.read_text().splitlines()
    rec = json.loads(lines[0])
    rec["formula"] = "F a\x00\x0b"
    res.write_text("\n".join([json.dumps(rec)] + lines[1:]) + "\n")
    out = tmp_path / "junit.xml"
    assert main(["junit", str(odd), "--out", str(out)]) in (0, 1)
    root = ET.parse(out).getroot()  # a parser accepts it
    assert root.find("testsuite").get("name") == "c\\x1b[31m\\x07"
    capsys.readouterr()


def test_25_13_a_full_disk_during_report_leaves_the_old_set_whole(tmp_path, capsys):
    corpus = load_corpus_data(CORPUS, "<t>")
    run_compare(corpus, output=tmp_path, progress=False)
    d = tmp_path / "compare" / "tiny"
    out = tmp_path / "r"
    assert main(["report", str(d), "--out", str(out), "--title", "old"]) == 0
    capsys.readouterr()
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    sizes = sorted(len(v) for v in old.values())
    assert sizes[0] < sizes[-1] // 2  # the HTML is much the largest: a limit between them fails it alone
    limit = (sizes[-2] + sizes[-1]) // 2  # room for report.json and report.md, not for report.html
    code = (f"import resource, sys; resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, resource.RLIM_INFINITY)); "
            "from tltcheck.cli import main; sys.exit(main(sys.argv[1:]))")
    r = subprocess.run([PY, "-c", code, "report", str(d), "--out", str(out), "--title", "new"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "report.html: cannot write file: File too large" in r.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old  # not a new report.json beside an old report.html
