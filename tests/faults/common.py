"""Helpers of the fault-injection suite: run tltcheck as a user would, kill it, look for survivors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable


def default_sigint() -> None:
    """``preexec_fn`` of a run that is sent SIGINT: a shell starts a background job (a test run
    started with ``&``) with SIGINT ignored, and the run would inherit that and rightly ignore it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args, tag: str | None = None, **kw) -> subprocess.Popen:
    """``tltcheck ARGS`` in its own session, its processes marked by ``TLTCHECK_FAULT_TAG``,
    with SIGINT at its default (:func:`default_sigint`)."""
    env = {**os.environ, "TLTCHECK_FAULT_TAG": tag or uuid.uuid4().hex}
    return subprocess.Popen([PY, "-m", "tltcheck.cli", *map(str, args)], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=default_sigint, **kw)


def run(args, timeout=900) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "tltcheck.cli", *map(str, args)], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def tagged(tag: str) -> list[int]:
    """Pids of live processes whose environment carries ``tag`` (survivors of a killed run)."""
    out = []
    want = f"TLTCHECK_FAULT_TAG={tag}".encode()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            env = (d / "environ").read_bytes()
            st = (d / "stat").read_text()
        except OSError:
            continue
        if want in env.split(b"\0") and st.rsplit(")", 1)[1].split()[0] != "Z":
            out.append(int(d.name))
    return out


def wait_gone(tag: str, seconds: float = 10.0) -> list[int]:
    """Wait until no process carries ``tag``; the survivors left after ``seconds``."""
    deadline = time.monotonic() + seconds
    while True:
        alive = tagged(tag)
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.1)


def lines(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def kill_when(proc: subprocess.Popen, results: Path, at_lines: int, sig=signal.SIGKILL, whole_group=False,
              timeout: float = 600) -> int:
    """Send ``sig`` once ``results`` has ``at_lines`` lines (or the run ended); the lines then."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None and lines(results) < at_lines and time.monotonic() < deadline:
        time.sleep(0.02)
    if proc.poll() is None:
        if whole_group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
    proc.wait(timeout=120)
    return lines(results)


def records(path: Path) -> dict[int, dict]:
    """Results by index, each index exactly once, without the fields that measure the run."""
    from tltcheck.harness.runner import strip_measurements

    out: dict[int, dict] = {}
    for line in path.read_text().splitlines():
        rec = json.loads(line)
        assert rec["index"] not in out, f"{path}: case {rec['index']} is recorded twice"
        out[rec["index"]] = strip_measurements(rec)
    return out


def verdicts(recs: dict[int, dict]) -> dict[int, object]:
    """What a run found per case: a campaign's statuses per property, a comparison's verdicts per variant,
    how a realization of ``tltcheck run`` ended."""
    out = {}
    for i, r in recs.items():
        if "realization" in r:  # tltcheck run: how the realization ended
            out[i] = (r["stop"], r["reached"], sorted(r["visited"].items()))
        elif "runs" in r:
            out[i] = (r["status"], [(x["until"], x["selection"], x["verdict"]) for x in r["runs"]])
        else:
            out[i] = (r["status"], [(x["property"], x.get("until"), x.get("selection"), x["status"])
                                    for x in r.get("results", [])])
    return out
