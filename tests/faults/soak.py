"""Kill-and-resume soak of ``compare``, ``campaign`` and ``run`` (issues 16 and 25; not collected by pytest).

    nice python tests/faults/soak.py [--kills 20] [--cases 2000] [--realizations 100] [--out DIR]
                                     [--only compare|campaign|run]

For each command: a clean run (timed), then the same run into another
directory killed with SIGKILL ``--kills`` times at random moments (the
run's process only, not its group: its fork server, case processes or
bounded child must go by themselves) and resumed each time; while a run is
going, a concurrent second run into the same directory must be refused at
once (once for ``compare`` and ``campaign``, twice for ``run``). At the
end: every case (realization) exactly once, the verdicts (and for
``compare`` and ``run`` the whole records, measurements aside) equal to the
clean run's, no process of any killed run alive, and the wall time of the
soak against the clean run. For ``run`` the kills are spread over the whole
run, the start-up (imports, the abstraction from the cache) included.
Prints one JSON record; exit 1 if any check fails.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.faults.common import ROOT, lines, records, tagged, verdicts  # noqa: E402

PY = sys.executable


def _cmd(kind: str, out: Path, cases: int, realizations: int = 100) -> tuple[list[str], Path, int]:
    if kind == "run":
        return (["run", "example4", "--realizations", str(realizations), "--steps", "120", "--seed", "0",
                 "--out", str(out / "example4"), "--no-figures"], out / "example4" / "runs.jsonl", realizations)
    if kind == "compare":
        return (["compare", "corpus/compare/small.toml", "--out", str(out), "--no-progress", "--no-report"],
                out / "compare" / "small" / "results.jsonl", 579)
    return (["campaign", "smoke", "--cases", str(cases), "--out", str(out), "--no-progress"],
            out / "smoke" / "results.jsonl", cases)


def _start(args, tag):
    env = {**os.environ, "TLTCHECK_FAULT_TAG": tag}
    return subprocess.Popen([PY, "-m", "tltcheck.cli", *args], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _lock_held(lock: Path) -> bool:
    """Whether some process holds ``lock`` (filelock's flock), from /proc/locks."""
    try:
        ino = lock.stat().st_ino
        return any(line.split()[5].endswith(f":{ino}") for line in Path("/proc/locks").read_text().splitlines()
                   if len(line.split()) > 5)
    except OSError:
        return False


def _clean(args, res: Path) -> tuple[float, float]:
    """Run to the end; (wall seconds, seconds until its first record)."""
    t0 = time.monotonic()
    proc = subprocess.Popen([PY, "-m", "tltcheck.cli", *args], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    first = None
    while proc.poll() is None:
        if first is None and lines(res) > 0:
            first = time.monotonic() - t0
        time.sleep(0.02)
    err = proc.stderr.read()
    assert proc.returncode == 0, err
    wall = time.monotonic() - t0
    return wall, first if first is not None else wall


def soak(kind: str, kills: int, cases: int, base: Path, rng: random.Random, realizations: int = 100) -> dict:
    clean_args, clean_res, n = _cmd(kind, base / f"{kind}-clean", cases, realizations)
    clean_s, first_s = _clean(clean_args, clean_res)
    args, res, _ = _cmd(kind, base / f"{kind}-soak", cases, realizations)
    tags, moments, refused = [], [], []
    concurrent_at = {kills // 3, 2 * kills // 3} if kind == "run" else {kills // 2}
    t0 = time.monotonic()
    for k in range(kills):
        tag = uuid.uuid4().hex
        tags.append(tag)
        proc = _start(args, tag)
        if k in concurrent_at:
            # once the run holds the directory's lock, a second run must be refused at once
            while proc.poll() is None and not _lock_held(res.parent / ".lock"):
                time.sleep(0.01)
            if proc.poll() is None:
                t1 = time.monotonic()
                second = subprocess.run([PY, "-m", "tltcheck.cli", *args], cwd=ROOT, capture_output=True, text=True)
                refused.append({"returncode": second.returncode, "stderr": second.stderr.strip(),
                                "seconds": round(time.monotonic() - t1, 2)})
        before = lines(res)
        if kind == "run" and rng.random() < 0.7:
            # most kills land among the realizations: after a random number of new records (the run spends
            # its first seconds starting up, so kills at random times would mostly land there), then a few
            # milliseconds more, so that some land in the middle of writing a record
            step = rng.randint(1, max(1, 2 * (n - before) // max(1, kills - k)))
            while proc.poll() is None and lines(res) < before + step:
                time.sleep(0.005)
            delay, at = rng.uniform(0, 0.3), f"after {step} new record(s)"
        elif kind == "run":  # during the start-up (imports, the abstraction from the cache)
            delay, at = rng.uniform(0.1, 1.0) * first_s, "start-up"
        else:  # random moments spread over about the clean run's length
            delay, at = rng.uniform(0.2, 2 * clean_s / kills), "time"
        deadline = time.monotonic() + delay
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait()
        moments.append({"at": at, "after_s": round(delay, 2), "records": lines(res)})
    final = subprocess.run([PY, "-m", "tltcheck.cli", *args], cwd=ROOT, capture_output=True, text=True)
    soak_s = time.monotonic() - t0
    time.sleep(2)
    survivors = [p for t in tags for p in tagged(t)]
    got, want = records(res), records(clean_res)  # records() asserts each index once
    out = {
        "command": "tltcheck " + " ".join(clean_args[:2] + (clean_args[2:4] if kind == "campaign" else [])
                                          + (clean_args[2:8] if kind == "run" else [])),
        "cases": n, "kills": kills, "final_returncode": final.returncode,
        "every_case_exactly_once": sorted(got) == list(range(n)) and lines(res) == n,
        "verdicts_equal_clean": verdicts(got) == verdicts(want),
        "records_equal_clean": got == want,
        "orphans": survivors,
        "concurrent_runs": refused,
        "clean_wall_s": round(clean_s, 1), "clean_first_record_s": round(first_s, 1), "soak_wall_s": round(soak_s, 1),
        "killed_with_new_records": sum(1 for a, b in zip([0] + [m["records"] for m in moments], moments)
                                       if b["records"] > a),
        "soak_over_clean": round(soak_s / clean_s, 2),
        "kill_moments": moments,
    }
    out["ok"] = bool(out["every_case_exactly_once"] and out["verdicts_equal_clean"] and not survivors
                     and (kind != "run" or out["records_equal_clean"])
                     and final.returncode == 0 and len(refused) == len(concurrent_at)
                     and all(r["returncode"] == 2 and "another tltcheck run is writing" in r["stderr"]
                             for r in refused))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--out", default="/tmp/tltcheck-soak")
    ap.add_argument("--realizations", type=int, default=100, help="realizations of the run soak (example4, 120 steps)")
    ap.add_argument("--only", choices=["compare", "campaign", "run"])
    ap.add_argument("--seed", type=int, default=16)
    a = ap.parse_args()
    base = Path(a.out)
    if base.exists():
        import shutil

        shutil.rmtree(base)
    rng = random.Random(a.seed)
    result = {"machine": {"cpus": os.cpu_count(), "load_1min_at_start": os.getloadavg()[0]}, "runs": []}
    for kind in ([a.only] if a.only else ["compare", "campaign", "run"]):
        result["runs"].append(soak(kind, a.kills, a.cases, base, rng, a.realizations))
        print(json.dumps(result["runs"][-1]), file=sys.stderr, flush=True)
    result["ok"] = all(r["ok"] for r in result["runs"])
    print(json.dumps(result, indent=1))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
