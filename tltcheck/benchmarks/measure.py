"""A child process's own CPU, wall time and peak RSS, for the benchmarks that compare tools.

Linux keeps a process's peak RSS (``ru_maxrss``) across ``fork`` and
``exec``: a child forked from a large process reports at least that
process's size at the fork, whatever it does itself. A SCOTS binary of
48 MiB, forked from a benchmark process of 400 MiB, reports 400 MiB. So
:func:`run_measured` does not fork the command itself: it starts a small
*launcher*, a fresh interpreter without ``site`` (``python -S``, about
5 MiB), and the launcher forks and ``exec``\\ s the command and reads its
``wait4`` figures. The command's peak is then its own, or the launcher's
few MiB if it is smaller than that.

Examples
--------
>>> r = run_measured([sys.executable, "-c", "print(6 * 7)"])
>>> r["stdout"].strip(), r["returncode"], r["cpu_seconds"] >= 0, r["peak_rss_mib"] > 0
('42', 0, True, True)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..errors import InvalidArgument

__all__ = ["run_measured", "LAUNCHER"]

#: The launcher, run as ``python -S -c LAUNCHER RESULT_FILE TIMEOUT CMD...``: it forks
#: and execs CMD (the child inherits its cwd, environment, stdout and stderr), kills it
#: after TIMEOUT seconds, and writes ``status utime stime maxrss_kib wall`` to RESULT_FILE.
#: Only built-in modules: importing anything more would raise the child's floor.
LAUNCHER = """\
import os, signal, sys, time
out, timeout, cmd = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    try:
        os.execvp(cmd[0], cmd)
    finally:
        os._exit(127)
signal.signal(signal.SIGALRM, lambda *_: os.kill(pid, signal.SIGKILL))
signal.setitimer(signal.ITIMER_REAL, timeout)
while True:
    try:
        _, status, ru = os.wait4(pid, 0)
        break
    except InterruptedError:
        pass
wall = time.perf_counter() - t0
signal.setitimer(signal.ITIMER_REAL, 0)
with open(out, "w") as f:
    f.write(f"{os.waitstatus_to_exitcode(status)} {ru.ru_utime!r} {ru.ru_stime!r} {ru.ru_maxrss} {wall!r}")
"""


def run_measured(cmd: list[str], cwd: str | Path | None = None, env: dict | None = None,
                 timeout: float = 1800.0) -> dict:
    """Run ``cmd`` through the launcher (see the module text): its stdout, the
    tail of its stderr, exit code, CPU seconds (user + system), wall seconds
    and peak RSS (MiB, its own: not the calling process's).

    A command killed at ``timeout`` seconds has exit code ``-9``.
    """
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err, \
            tempfile.NamedTemporaryFile("r", suffix=".rusage") as res:
        launcher = [sys.executable, "-S", "-c", LAUNCHER, res.name, repr(float(timeout)), *map(str, cmd)]
        t0 = time.perf_counter()
        subprocess.run(launcher, cwd=cwd, env=env, stdout=out, stderr=err, check=False)
        outer_wall = time.perf_counter() - t0
        fields = Path(res.name).read_text().split()
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read().decode(errors="replace"), err.read().decode(errors="replace")
    if len(fields) != 5:  # the launcher itself failed (it never should): say what it wrote
        raise InvalidArgument(f"the measurement launcher failed for {cmd[0]}: {stderr[-500:]}")
    code, utime, stime, maxrss, wall = int(fields[0]), float(fields[1]), float(fields[2]), int(fields[3]), float(fields[4])
    return {"stdout": stdout, "stderr": stderr[-2000:], "returncode": code, "cpu_seconds": utime + stime,
            "wall_seconds": wall, "launcher_wall_seconds": outer_wall, "peak_rss_mib": maxrss / 1024.0}
