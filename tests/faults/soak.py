"""Kill-and-resume soak of ``compare`` and ``campaign`` (issue 16's "Must show"; not collected by pytest).

    nice python tests/faults/soak.py [--kills 20] [--cases 2000] [--out DIR] [--only compare|campaign]

For each command: a clean run (timed), then the same run into another
directory killed with SIGKILL ``--kills`` times at random moments (the
run's process only, not its group: its fork server and case processes must
go by themselves) and resumed each time; once, while a run is going, a
concurrent second run into the same directory must be refused at once.
At the end: every case exactly once, the verdicts (and for ``compare`` the
whole records, measurements aside) equal to the clean run's, no process of
any killed run alive, and the wall time of the soak against the clean run.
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


def _cmd(kind: str, out: Path, cases: int) -> tuple[list[str], Path, int]:
    if kind == "compare":
        return (["compare", "corpus/compare/small.toml", "--output", str(out), "--no-progress", "--no-report"],
                out / "compare" / "small" / "results.jsonl", 579)
    return (["campaign", "smoke", "--cases", str(cases), "--output", str(out), "--no-progress"],
            out / "smoke" / "results.jsonl", cases)


def _start(args, tag):
    env = {**os.environ, "TLTCHECK_FAULT_TAG": tag}
    return subprocess.Popen([PY, "-m", "tltcheck.cli", *args], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def soak(kind: str, kills: int, cases: int, base: Path, rng: random.Random) -> dict:
    clean_args, clean_res, n = _cmd(kind, base / f"{kind}-clean", cases)
    t0 = time.monotonic()
    r = subprocess.run([PY, "-m", "tltcheck.cli", *clean_args], cwd=ROOT, capture_output=True, text=True)
    clean_s = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    args, res, _ = _cmd(kind, base / f"{kind}-soak", cases)
    tags, moments, refused = [], [], None
    t0 = time.monotonic()
    # random moments spread over about the clean run's length
    for k in range(kills):
        tag = uuid.uuid4().hex
        tags.append(tag)
        proc = _start(args, tag)
        delay = rng.uniform(0.2, 2 * clean_s / kills)
        deadline = time.monotonic() + delay
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        if k == kills // 2 and proc.poll() is None and refused is None:
            t1 = time.monotonic()
            second = subprocess.run([PY, "-m", "tltcheck.cli", *args], cwd=ROOT, capture_output=True, text=True)
            refused = {"returncode": second.returncode, "stderr": second.stderr.strip(),
                       "seconds": round(time.monotonic() - t1, 2)}
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait()
        moments.append({"after_s": round(delay, 2), "records": lines(res)})
    final = subprocess.run([PY, "-m", "tltcheck.cli", *args], cwd=ROOT, capture_output=True, text=True)
    soak_s = time.monotonic() - t0
    time.sleep(2)
    survivors = [p for t in tags for p in tagged(t)]
    got, want = records(res), records(clean_res)  # records() asserts each index once
    out = {
        "command": "tltcheck " + " ".join(clean_args[:2] + (clean_args[2:4] if kind == "campaign" else [])),
        "cases": n, "kills": kills, "final_returncode": final.returncode,
        "every_case_exactly_once": sorted(got) == list(range(n)) and lines(res) == n,
        "verdicts_equal_clean": verdicts(got) == verdicts(want),
        "records_equal_clean": got == want,
        "orphans": survivors,
        "concurrent_run": refused,
        "clean_wall_s": round(clean_s, 1), "soak_wall_s": round(soak_s, 1),
        "soak_over_clean": round(soak_s / clean_s, 2),
        "kill_moments": moments,
    }
    out["ok"] = bool(out["every_case_exactly_once"] and out["verdicts_equal_clean"] and not survivors
                     and final.returncode == 0 and refused is not None and refused["returncode"] == 2
                     and "another tltcheck run is writing" in refused["stderr"])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--out", default="/tmp/tltcheck-soak")
    ap.add_argument("--only", choices=["compare", "campaign"])
    ap.add_argument("--seed", type=int, default=16)
    a = ap.parse_args()
    base = Path(a.out)
    if base.exists():
        import shutil

        shutil.rmtree(base)
    rng = random.Random(a.seed)
    result = {"machine": {"cpus": os.cpu_count(), "load_1min_at_start": os.getloadavg()[0]}, "runs": []}
    for kind in ([a.only] if a.only else ["compare", "campaign"]):
        result["runs"].append(soak(kind, a.kills, a.cases, base, rng))
        print(json.dumps(result["runs"][-1]), file=sys.stderr, flush=True)
    result["ok"] = all(r["ok"] for r in result["runs"])
    print(json.dumps(result, indent=1))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
