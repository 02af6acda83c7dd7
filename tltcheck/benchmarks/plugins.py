"""``tltcheck bench plugins``: what loading plug-ins adds to a command's start-up (docs/extending.md).

Each variant is one ``tltcheck`` command run as a user runs it (a fresh
interpreter, wall time from fork to exit), the variants interleaved round
by round so that a change of machine load hits them alike; reported are
the minimum and the median per variant and each plug-in variant's excess
over its baseline (minimum over minimum, median over median). The issue's
target: plug-in loading adds at most 50 ms.

- ``corpus list`` alone; with ``--plugin`` of a trivial file (the loader:
  the content hash and the import); with an installed distribution that
  provides three entry points (discovered on first use only, so unused
  they cost nothing);
- ``plugins --kind models`` without and with that distribution (the
  metadata scan and the entry point's import);
- ``campaign --summary`` of the worked example (a property and a rule set
  from plug-in files) against the same campaign with built-in properties
  and the paper's rules only: the loading on a command that uses them;
- ``corpus list --plugin`` of the two worked examples: what they cost a
  command that uses neither, most of it the tltcheck modules they import
  (properties, Spot), which a command that uses them imports anyway;
- ``loader_steps``: in a fresh interpreter that has imported the registries
  (what a command using the plug-ins imports anyway), each step of the
  loader timed alone: a trivial file, each worked example, the entry-point
  scan. Under load these are steadier than whole-command differences.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import benchmark

_EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "plugins"


def _fake_dist(site: Path) -> None:
    info = site / "bench_plugins-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: bench-plugins\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[tltcheck.models]\nbench1d = bench_models\n"
                                           "[tltcheck.properties]\nbench_prop = bench_props\n"
                                           "[tltcheck.rules]\nbench_rules = bench_rules\n")
    (site / "bench_models.py").write_text(
        "import tltcheck\n\n@tltcheck.register_model\nclass B(tltcheck.GrowthBoundModel):\n"
        "    name = 'bench1d'\n    state_dim = 1\n    input_dim = 1\n"
        "    def nominal(self, x, u):\n        return x + u\n    def growth(self, r, u):\n        return r\n")
    (site / "bench_props.py").write_text("X = 1\n")
    (site / "bench_rules.py").write_text("X = 1\n")


#: In a fresh interpreter that has imported what a command using the plug-ins imports anyway
#: (the registries, numpy, Spot), the loader's own steps, each timed alone.
_STEPS = r"""
import json, sys, time
import tltcheck.cli, tltcheck.abstraction.dynamics, tltcheck.harness.properties, tltcheck.tlt.rules
tltcheck.tlt.rules.rule_set_origins()
from tltcheck import plugins
out = {}
def step(name, fn):
    t = time.perf_counter(); fn(); out[name] = time.perf_counter() - t
empty, examples = sys.argv[1], sys.argv[2:]
step("load a trivial file", lambda: plugins.load(empty))
for f in examples:
    step(f"load {f.rsplit('/', 1)[-1]}", lambda f=f: plugins.load(f))
step("entry points: import importlib.metadata", lambda: __import__("importlib.metadata"))
step("entry points: scan the installed distributions", lambda: plugins.entry_point_names("models"))
print(json.dumps(out))
"""


def _time(cmd: list[str], env: dict, cwd: Path) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr.strip()[-300:]}")
    return dt


@benchmark("plugins")
def plugin_startup(quick: bool = False, rounds: int | None = None) -> dict:
    """Start-up time a plug-in adds to a command (target: at most 50 ms)."""
    rounds = rounds or (3 if quick else 15)
    tl = [sys.executable, "-m", "tltcheck"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "empty.py").write_text("# a plug-in that registers nothing\n")
        site = tmp / "site"
        _fake_dist(site)
        base = {**os.environ, "TLTCHECK_CACHE_DIR": str(tmp / "cache")}
        with_dist = {**base, "PYTHONPATH": os.pathsep.join([str(site)] + ([base["PYTHONPATH"]] if base.get("PYTHONPATH") else []))}
        variants: dict[str, tuple[list[str], dict]] = {
            "corpus list": (tl + ["corpus", "list"], base),
            "corpus list --plugin empty.py": (tl + ["corpus", "list", "--plugin", str(tmp / "empty.py")], base),
            "corpus list, 3 entry points installed": (tl + ["corpus", "list"], with_dist),
            "plugins --kind models": (tl + ["plugins", "--kind", "models"], base),
            "plugins --kind models, 1 entry point installed": (tl + ["plugins", "--kind", "models"], with_dist),
        }
        pairs = {"corpus list --plugin empty.py": "corpus list",
                 "corpus list, 3 entry points installed": "corpus list",
                 "plugins --kind models, 1 entry point installed": "plugins --kind models"}
        if (_EXAMPLES / "campaign.toml").is_file():
            plug = (_EXAMPLES / "campaign.toml").read_text()
            for f in ("deadlocks.py", "bounded.py"):  # its plug-in property and rule set
                (tmp / f).write_bytes((_EXAMPLES / f).read_bytes())
            (tmp / "with.toml").write_text(plug)
            without = plug.replace('plugins = ["deadlocks.py", "bounded.py"]\n', "").replace(
                '"root_excludes_deadlocks", ', "").replace('rules = ["paper", "bounded"]\n', "")
            code = "\n".join(line for line in without.splitlines() if not line.lstrip().startswith("#"))
            if "plugins" in code or "bounded" in code:
                raise RuntimeError("examples/plugins/campaign.toml changed: bench plugins cannot strip its plug-ins")
            (tmp / "without.toml").write_text(without)
            for which in ("with", "without"):  # the results --summary reads
                subprocess.run(tl + ["campaign", str(tmp / f"{which}.toml"), "--out", str(tmp / which),
                                     "--no-progress"], env=base, cwd=tmp, check=True, capture_output=True)
            variants["campaign --summary, built-ins only"] = (
                tl + ["campaign", str(tmp / "without.toml"), "--out", str(tmp / "without"), "--summary"], base)
            variants["campaign --summary, a plug-in property and rule set"] = (
                tl + ["campaign", str(tmp / "with.toml"), "--out", str(tmp / "with"), "--summary"], base)
            pairs["campaign --summary, a plug-in property and rule set"] = "campaign --summary, built-ins only"
            variants["corpus list --plugin the two examples"] = (
                tl + ["corpus", "list", "--plugin", str(_EXAMPLES / "damped2d.py"),
                      "--plugin", str(_EXAMPLES / "deadlocks.py")], base)
            pairs["corpus list --plugin the two examples"] = "corpus list"
        for cmd, env in variants.values():  # warm the page cache and the bytecode caches
            _time(cmd, env, tmp)
        load_before = os.getloadavg()
        times: dict[str, list[float]] = {k: [] for k in variants}
        for _ in range(rounds):
            for name, (cmd, env) in variants.items():
                times[name].append(_time(cmd, env, tmp))
        steps: dict[str, list[float]] = {}
        ex = [str(_EXAMPLES / f) for f in ("damped2d.py", "deadlocks.py", "bounded.py") if (_EXAMPLES / f).is_file()]
        for _ in range(rounds):
            r = subprocess.run([sys.executable, "-c", _STEPS, str(tmp / "empty.py"), *ex], env=base, cwd=tmp,
                               capture_output=True, text=True, check=True)
            for k, v in json.loads(r.stdout).items():
                steps.setdefault(k, []).append(v)
        load_after = os.getloadavg()
    step_stats = {k: {"min_ms": round(1000 * min(v), 2), "median_ms": round(1000 * statistics.median(v), 2)}
                  for k, v in steps.items()}
    stats = {k: {"min_ms": round(1000 * min(v), 1), "median_ms": round(1000 * statistics.median(v), 1)}
             for k, v in times.items()}
    excess = {k: {"over": b, "min_ms": round(stats[k]["min_ms"] - stats[b]["min_ms"], 1),
                  "median_ms": round(stats[k]["median_ms"] - stats[b]["median_ms"], 1)}
              for k, b in pairs.items()}
    return {"rounds": rounds, "commands": stats, "excess": excess, "loader_steps": step_stats, "target_ms": 50,
            "loadavg_before": [round(x, 2) for x in load_before], "loadavg_after": [round(x, 2) for x in load_after]}
