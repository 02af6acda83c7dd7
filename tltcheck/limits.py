"""Bounds on work and size: one policy for the command line and for campaigns (docs/limits.md).

Three kinds of bound:

* **Sizes**, checked *before* anything is allocated (:func:`check_size`):
  states of a system, cells of a grid, pairs of a corpus. A size over its
  limit is refused with a one-line :class:`SizeLimitError` naming the size,
  the limit and how to raise it (an environment variable).
* **Time and memory** of every computation that can blow up (Spot's
  translation, the game, the fixpoints): on the command line the command runs
  in a forked child with an address-space limit, watched by the parent
  (:func:`run_bounded`); in campaigns and comparisons every case runs in its
  own bounded process (:mod:`tltcheck.harness.runner`).
* **Interrupts**: the watching parent waits in short steps, so Ctrl-C ends
  the command (and kills the child) within a second, even while the child is
  deep inside Spot.

Examples
--------
>>> check_size("states", 10, "max_states")
>>> check_size("states", 10**12, "max_states")
Traceback (most recent call last):
...
tltcheck.limits.SizeLimitError: 1000000000000 states is over the limit of 10000000 (set TLTCHECK_MAX_STATES to raise it; tltcheck docs limits)
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
from typing import Callable

from .errors import EnvironmentSettingError, InvalidArgument, TltcheckError

__all__ = ["SizeLimitError", "ResourceLimitError", "LIMITS", "limit", "check_size", "check_depth", "run_bounded",
           "limit_memory", "die_with_parent", "since_start", "DEFAULT_TIME_LIMIT", "DEFAULT_MEMORY_LIMIT",
           "MAX_SECONDS"]

#: Default bounds of one command-line computation (``--time-limit``, ``--memory-limit``; 0: none).
DEFAULT_TIME_LIMIT = 900.0
DEFAULT_MEMORY_LIMIT = 8192
#: The longest time limit anything accepts (a week): ``inf`` and ``nan`` are refused.
MAX_SECONDS = 7 * 86400.0

#: Size limits: name -> (default, environment variable that overrides it).
LIMITS: dict[str, tuple[int, str]] = {
    "max_states": (10**7, "TLTCHECK_MAX_STATES"),
    "max_cells": (10**7, "TLTCHECK_MAX_CELLS"),
    "max_pairs": (10**6, "TLTCHECK_MAX_PAIRS"),
    # an explicit system's CSR row pointer takes 8 bytes a (state, input) pair, transitions or not
    "max_system_pairs": (10**8, "TLTCHECK_MAX_SYSTEM_PAIRS"),
    "max_knob": (10**4, "TLTCHECK_MAX_KNOB"),
    "max_family": (1000, "TLTCHECK_MAX_FAMILY"),
    "max_depth": (200, "TLTCHECK_MAX_DEPTH"),
}


class SizeLimitError(InvalidArgument):
    """A size over its limit, refused before anything was allocated."""


class ResourceLimitError(TltcheckError):
    """A computation went past its time or memory bound and was stopped."""


class TimeUp(KeyboardInterrupt):
    """The whole-command ``--time-limit`` of a command whose every case is bounded in its own
    process (``campaign``, ``compare``) ran out: raised in the main thread by a timer and
    handled as Ctrl-C is (the workers are stopped, finished results are kept), then
    reported as the time limit. A ``BaseException``, so that no ``except Exception`` swallows it."""


def deadline_in_process(seconds: float):
    """A context manager raising :class:`TimeUp` in the main thread after ``seconds`` (0: never).

    >>> import time
    >>> with deadline_in_process(0):
    ...     pass
    >>> try:
    ...     with deadline_in_process(0.05):
    ...         time.sleep(1)
    ... except TimeUp as exc:
    ...     print(exc)
    stopped after the time limit of 0.05 s (finished results are kept: run again to resume; raise it with --time-limit)
    """
    import contextlib

    @contextlib.contextmanager
    def bound():
        if not seconds:
            yield
            return

        def on_alarm(signum, frame):
            raise TimeUp(f"stopped after the time limit of {seconds:g} s (finished results are kept: run again "
                         "to resume; raise it with --time-limit)")

        old = signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, seconds)
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
    return bound()


def limit(name: str) -> int:
    """The limit ``name`` of :data:`LIMITS`, from its environment variable if set.

    Raises
    ------
    InvalidArgument
        if the variable is not a positive integer.
    """
    default, env = LIMITS[name]
    raw = os.environ.get(env)
    if raw is None or raw == "":
        return default
    try:
        v = int(raw)
    except ValueError:
        v = 0
    if v < 1:
        raise EnvironmentSettingError(f"{env}={raw!r}: must be a positive integer")
    return v


def check_size(what: str, n: int, name: str, where: str = "") -> None:
    """Refuse ``n`` ``what`` if over the limit ``name`` (before allocating them)."""
    lim = limit(name)
    if n > lim:
        env = LIMITS[name][1]
        raise SizeLimitError(f"{where + ': ' if where else ''}{n} {what} is over the limit of {lim} "
                             f"(set {env} to raise it; tltcheck docs limits)")


def check_depth(depth: int, where: str = "formula") -> None:
    """Refuse a formula nested deeper than ``max_depth`` (recursive algorithms would overflow the stack)."""
    check_size("levels of nesting", depth, "max_depth", where)


def seconds_flag(value: float, flag: str) -> float:
    """Validate a time-limit flag: a finite number of seconds in ``[0, MAX_SECONDS]`` (0: no limit)."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= MAX_SECONDS):
        raise InvalidArgument(f"{flag} must be a number of seconds between 0 and {MAX_SECONDS:.0f}, not {value!r}")
    return float(value)


def mib_flag(value: int, flag: str) -> int:
    if not (isinstance(value, int) and 0 <= value <= 2**30):
        raise InvalidArgument(f"{flag} must be a non-negative number of MiB, not {value!r}")
    return value


def limit_memory(mib: int) -> None:
    """Limit this process's address space to what it holds now plus ``mib`` MiB (0: no limit).

    The limit is on growth beyond what the process maps after its imports
    (Spot, numpy and scipy map a few hundred MiB of address space).
    """
    if mib <= 0:
        return
    import resource

    with open("/proc/self/statm") as fh:
        base = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    lim = base + mib * 2**20
    # only the soft limit: a hard limit set by the shell (ulimit -v) cannot be
    # raised, and a lower one already binds
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        lim = min(lim, hard)
    resource.setrlimit(resource.RLIMIT_AS, (lim, hard))


_prctl = None


def die_with_parent(parent_pid: int | None = None) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux ``PR_SET_PDEATHSIG``).

    A process busy inside Spot cannot notice that its parent is gone; the
    kernel can. If the parent died before the request, exit now.
    """
    global _prctl
    try:
        if _prctl is None:  # looked up once: a worker's case processes inherit it
            import ctypes

            _prctl = ctypes.CDLL(None, use_errno=True).prctl
        _prctl(1, signal.SIGKILL, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(0)


def run_bounded(call: Callable[[], int], *, time_limit: float, memory_limit: int, label: str = "tltcheck") -> int:
    """Run ``call`` (returning an exit code) in a forked child under a time and memory bound.

    The child has an address-space limit of ``memory_limit`` MiB beyond what
    it holds at the fork, ignores SIGINT, and is killed by the kernel if this
    process dies. This process waits in steps of 50 ms: past ``time_limit``
    seconds, or on Ctrl-C, it kills the child. With both limits 0 ``call``
    runs here, unbounded.

    Returns
    -------
    int
        The child's exit code.

    Raises
    ------
    ResourceLimitError
        when the time limit passed, or the child died of a signal (the
        memory limit, usually: Spot aborts when an allocation fails).
    KeyboardInterrupt
        on Ctrl-C, after the child is gone.

    Examples
    --------
    >>> run_bounded(lambda: 3, time_limit=10, memory_limit=0)
    3
    >>> run_bounded(lambda: time.sleep(5), time_limit=0.2, memory_limit=0)
    Traceback (most recent call last):
    ...
    tltcheck.limits.ResourceLimitError: stopped after the time limit of 0.2 s (raise it with --time-limit; tltcheck docs limits)
    """
    if not time_limit and not memory_limit:
        return call()
    sys.stdout.flush()
    sys.stderr.flush()
    # output that does not go to a real file (a test's capture) is kept by the
    # child in a temporary file and written here once it is done
    import tempfile

    relay = not (_real_fd(sys.stdout, 1) and _real_fd(sys.stderr, 2))
    spool = tempfile.TemporaryFile("w+", encoding="utf-8") if relay else None
    parent = os.getpid()
    global _ORIGIN
    if _ORIGIN[0] is None:  # the command's first process (a nested bound keeps it)
        _ORIGIN = (parent, time.process_time())
    pid = os.fork()
    if pid == 0:  # the child
        code = 70
        if spool is not None:
            import io

            out, err = io.StringIO(), io.StringIO()
            sys.stdout, sys.stderr = out, err
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
            die_with_parent(parent)
            limit_memory(memory_limit)
            code = int(call() or 0)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except (MemoryError, ImportError, OSError) as exc:
            # under an address-space limit a module that cannot be mapped is out of memory too
            what = " ".join(str(exc).split())[:200]
            bound = f" (the limit is {memory_limit} MiB: raise it with --memory-limit; tltcheck docs limits)" \
                if memory_limit else ""
            print(f"tltcheck: error: out of memory: {type(exc).__name__}: {what}{bound}", file=sys.stderr)
            code = 2
        except BaseException as exc:  # call() reports its own errors; this is what escaped it
            print(f"tltcheck: error: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}", file=sys.stderr)
            code = 70
        finally:
            try:
                sys.stdout.flush()
                sys.stderr.flush()
                if spool is not None:
                    import json

                    spool.write(json.dumps([out.getvalue(), err.getvalue()]))
                    spool.flush()
            finally:
                os._exit(code)
    deadline = time.monotonic() + time_limit if time_limit else math.inf
    waiter = _exit_waiter(pid)
    try:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > deadline:
                _kill(pid)
                raise ResourceLimitError(f"stopped after the time limit of {time_limit:g} s "
                                         "(raise it with --time-limit; tltcheck docs limits)")
            waiter(min(0.25, max(0.0, deadline - time.monotonic())))
    except BaseException:
        _kill(pid)
        raise
    finally:
        getattr(waiter, "close", lambda: None)()
        if spool is not None:
            import json

            spool.seek(0)
            text = spool.read()
            spool.close()
            if text:
                out_text, err_text = json.loads(text)
                sys.stdout.write(out_text)
                sys.stderr.write(err_text)
    if os.WIFSIGNALED(status):
        sig = signal.Signals(os.WTERMSIG(status)).name
        mem = f" (the limit is {memory_limit} MiB: raise it with --memory-limit; tltcheck docs limits)" \
            if memory_limit else ""
        raise ResourceLimitError(f"the computation died of {sig}{mem}")
    return os.WEXITSTATUS(status)


#: (pid, CPU seconds) of the command's first process at the fork of :func:`run_bounded`
#: (``(None, 0.0)`` before any fork): the child's start-up figures count from there.
_ORIGIN: tuple[int | None, float] = (None, 0.0)


def since_start() -> tuple[float, float]:
    """``(wall, cpu)`` seconds since the command's process started (its first
    process, across :func:`run_bounded`'s fork: the CPU that process spent
    before the fork is counted). The wall time has the kernel's clock-tick
    resolution (10 ms); ``(nan, cpu)`` where ``/proc`` cannot tell.

    >>> wall, cpu = since_start()
    >>> wall >= 0 and cpu > 0
    True
    """
    pid, cpu_before = _ORIGIN
    cpu = time.process_time() + cpu_before
    try:
        with open(f"/proc/{pid or os.getpid()}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        started = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22, counted after the ")"
        return max(0.0, time.clock_gettime(time.CLOCK_BOOTTIME) - started), cpu
    except (OSError, ValueError, IndexError, AttributeError):
        return math.nan, cpu


def _exit_waiter(pid: int):
    """A function ``wait(seconds)`` that returns when the child ``pid`` exits or
    after ``seconds`` (a pidfd polled, so the parent notices the exit at once
    rather than at its next poll; a sleep where pidfds do not exist)."""
    try:
        import select

        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):
        return time.sleep
    poller = select.poll()
    poller.register(fd, select.POLLIN)

    def wait(seconds: float) -> None:
        poller.poll(seconds * 1000)

    wait.close = lambda: os.close(fd)  # type: ignore[attr-defined]
    return wait


def _real_fd(stream, fd: int) -> bool:
    try:
        return stream.fileno() == fd
    except (AttributeError, OSError, ValueError):
        return False


def _kill(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except (ProcessLookupError, ChildProcessError):
        pass


def peak_mib() -> float:
    """This process's peak resident memory so far, in MiB (rounded to 0.1).

    Read from ``VmHWM`` in ``/proc/self/status``; where that is missing,
    ``ru_maxrss``, the peak of the process's whole life (an upper bound).
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    import resource

    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
