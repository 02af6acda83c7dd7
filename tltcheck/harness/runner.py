"""Running jobs of cases in isolated, bounded processes, and keeping their records (docs/limits.md).

(Why one module of about 800 lines: the workers, their limits, Dask and the
results store are one runner by design — the store's lock and fingerprint
and the workers' resume protocol must change together.)

Campaigns (:mod:`tltcheck.harness.campaign`) and comparisons
(:mod:`tltcheck.harness.compare`) are *jobs*: cases ``0..n-1``, each turned
into one JSON record.

*Isolation and reproducibility.* Every case runs in a *case process*
forked from a clean *worker*: a process forked once per worker slot from
:mod:`multiprocessing`'s ``forkserver`` (a fresh interpreter that imported
tltcheck and Spot and warmed up, with a fixed ``PYTHONHASHSEED``), which
builds the job and then only forks and never makes a formula of a case
itself. Spot's translation depends on the formulas a process made before
(and on BuDDy's node numbering), so every case starts from the worker's
state: in a fresh case process, or in one that ran earlier cases and is
checked to be back in that state (:mod:`tltcheck.harness.clean`; one that
is not retires and the worker forks another). A worker costs one process
start per run; a case costs a clean-state check, or one ``os.fork``
(docs/campaigns.md measures the alternatives).

*Bounds.* A case has an address-space limit, a timer that raises
:class:`CaseTimeout` between Python steps, and a hard deadline after which
its worker kills it (a call into Spot cannot be interrupted from inside);
the run's process kills a worker that overstays a case's deadline. A case
is recorded as ``error``, ``timeout``, ``memory`` or ``crash``; neither the
worker nor the run's process ever works on a case. A case process dies with
its worker, a worker with the fork server (``PR_SET_PDEATHSIG``), and the
fork server exits with the run's process.

*The store.* :class:`ResultsStore` locks the output directory, stamps every
record with the job's fingerprint (configuration, tltcheck and Spot
versions), refuses records of another fingerprint, and on resume repairs
only a torn last line.

*The job protocol.* Attributes ``name``, ``time_limit``, ``memory_limit``,
``workers``, ``chunk`` (cases per Dask task), optionally ``hard_limit`` or
``shrink``; methods ``to_dict()`` / class method ``from_snapshot(d)`` (the
job as plain data, sent to every worker), ``case_payload(index)``
(in the parent: cheap, no Spot, picklable), ``describe_case(index,
payload)`` (in the case process, before the work: the fields kept if the
case is lost) and ``evaluate_case(index, payload, arm_shrink)`` (the record).
The runner never looks inside a case: what a case is (a system, a formula,
a rule set, ...) is the job's business.

Examples
--------
>>> read_results("no/such/results.jsonl")
{}
"""

from __future__ import annotations

import gc
import hashlib
import importlib
import json
import os
import pickle
import select
import signal
import struct
import sys
import threading
import time
import traceback
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from ..errors import EnvironmentSettingError, InvalidArgument, OutputError, ScenarioError, TltcheckError
from ..limits import die_with_parent, limit_memory
from ..plugins import fingerprint_records, load_recorded
from ..plugins import records as plugin_records
from ..records import (MEASURED_FIELDS, _cannot_write, make_dir, open_no_follow, read_data_file, refuse_link,
                       strip_measurements, to_jsonable, write_json_atomic)

__all__ = [
    "CaseTimeout",
    "MEASURED_FIELDS",
    "run_local",
    "run_dask",
    "read_results",
    "ResultsStore",
    "job_fingerprint",
    "run_and_record",
    "strip_measurements",
    "canonical_results",
    "die_with_parent",
    "limit_memory",
]

#: Modules the fork server imports before it forks any case (so that every
#: case starts from the same, already-imported state); bddstart before Spot: it starts BuDDy small.
PRELOAD = ("resource", "tltcheck.harness.bddstart", "numpy", "scipy.sparse", "spot", "tltcheck.harness.campaign",
           "tltcheck.harness.compare",
           "tltcheck.harness.properties", "tltcheck.exact.checker", "tltcheck.exact.game", "tltcheck.tlt.tree",
           "tltcheck.tlt.controller", "tltcheck.gridworld", "tltcheck.abstraction.dynamics",
           "tltcheck.abstraction.grid", "tltcheck.abstraction.regions", "tltcheck.abstraction.relation",
           "tltcheck.abstraction.transitions", "tltcheck.harness.clean", "tltcheck.harness.warmup")


class CaseTimeout(BaseException):
    """Raised by the per-case timer (a BaseException so that no ``except Exception`` swallows it)."""


def _on_alarm(signum, frame):
    raise CaseTimeout()


# ------------------------------------------------------------ the fork server
_server_lock = threading.Lock()


def _context():
    """The ``forkserver`` context, started with the preloaded modules and a fixed hash seed."""
    import multiprocessing as mp
    from multiprocessing import forkserver

    ctx = mp.get_context("forkserver")
    with _server_lock:
        ctx.set_forkserver_preload(list(PRELOAD))
        old = os.environ.get("PYTHONHASHSEED")
        os.environ["PYTHONHASHSEED"] = "0"  # string hashing (set order) the same on every run
        try:
            forkserver.ensure_running()
        finally:
            if old is None:
                os.environ.pop("PYTHONHASHSEED", None)
            else:
                os.environ["PYTHONHASHSEED"] = old
    return ctx


# ---------------------------------------------------------------- the case
def job_from_snapshot(snapshot: Mapping) -> Any:
    """Rebuild a job from ``{"job": "module:Class", "data": job.to_dict(), "plugins": [...]}``,
    after loading the plug-ins the parent loaded (refusing any that changed since)."""
    load_recorded(snapshot.get("plugins", ()))
    job = str(snapshot.get("job", ""))
    module, _, cls = job.partition(":")
    if not module.startswith("tltcheck.") or not cls:
        raise InvalidArgument(f"job {job!r} is not a tltcheck class")
    return getattr(importlib.import_module(module), cls).from_snapshot(snapshot["data"])


def snapshot_of(job: Any) -> dict:
    """What a case process receives: the job's class, its :meth:`to_dict` and the plug-ins
    this process loaded (:func:`tltcheck.plugins.records`), which it loads before its first case."""
    return {"job": f"{type(job).__module__}:{type(job).__qualname__}", "data": job.to_dict(),
            "plugins": plugin_records()}


def run_guarded(job: Any, index: int, payload: Any, on_start: Callable[[dict], None] | None = None) -> dict:
    """Describe and evaluate case ``index`` under the job's timer; the record (never raises for the case)."""
    t0 = time.perf_counter()
    signal.signal(signal.SIGALRM, _on_alarm)
    shrink = getattr(job, "shrink", {}) or {}

    def arm_shrink() -> float:
        # shrinking gets its own budget; the timer stays a little beyond the
        # shrinker's own deadline so that storing the shrunk case can finish
        budget = float(shrink.get("time_limit", 0.0))
        signal.setitimer(signal.ITIMER_REAL, budget + max(5.0, job.time_limit))
        return time.monotonic() + budget

    desc: dict = {}
    try:
        signal.setitimer(signal.ITIMER_REAL, job.time_limit)
        desc = job.describe_case(index, payload)
        if on_start is not None:
            on_start(desc)
        rec = job.evaluate_case(index, payload, arm_shrink)
        extra: dict = {}
    except CaseTimeout:
        rec, extra = {"index": int(index), "status": "timeout", **desc}, {"limit_s": job.time_limit}
    except MemoryError:
        rec, extra = {"index": int(index), "status": "memory", **desc}, {"limit_mib": job.memory_limit}
    except Exception as exc:
        rec, extra = {"index": int(index), "status": "error", **desc}, {
            "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=6)[-2000:]}
        if from_environment(exc):
            extra["cause"] = "environment"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    rec.update(extra)
    rec["seconds"] = round(time.perf_counter() - t0, 4)
    return rec


def from_environment(exc: BaseException) -> bool:
    """Whether a case's error comes from where it ran, not from the case: a bad
    environment variable, or a file the case could not write (a full disk). Such a
    record is kept but does not count as done: a resume runs the case again."""
    return isinstance(exc, (EnvironmentSettingError, OSError))


def check_environment() -> None:
    """Refuse, in the parent and before the first case, an environment variable that would
    make every case fail (``TLTCHECK_MEMORY_LIMIT_GB``, the size limits): one line, no records."""
    from ..exact.game import memory_limit_bytes
    from ..limits import LIMITS, limit

    memory_limit_bytes()
    for name in LIMITS:
        limit(name)


def superseded(rec: Mapping) -> bool:
    """A record that a later record of its index replaces (an error caused by the environment)."""
    return rec.get("cause") == "environment"


#: A command to a worker: the case's index, then its pickled payload.
_INDEX = struct.Struct("<q")
#: A frame is one byte naming its kind, then the pickled ``(index, body)``: a worker relays
#: ``start`` and ``done`` frames by their first byte, without unpickling the record.
_KINDS = {"start": b"s", "done": b"d", "end": b"e", "ready": b"r", "retire": b"x", "bundle": b"b"}
_KIND_OF = {v[0]: k for k, v in _KINDS.items()}
_LENGTH = struct.Struct("<I")


def _encode_frame(kind: str, index: int, body: Any) -> bytes:
    return _KINDS[kind] + pickle.dumps((index, body), protocol=pickle.HIGHEST_PROTOCOL)


def _send_frame(conn, kind: str, index: int, body: Any) -> None:
    conn.send_bytes(_encode_frame(kind, index, body))


def _read_frame(data: bytes) -> tuple[str, int, Any]:
    index, body = pickle.loads(memoryview(data)[1:])
    return _KIND_OF[data[0]], index, body


def _bundle(frames: list[bytes]) -> bytes:
    """Several frames as one message, in order (each after its length)."""
    return _KINDS["bundle"] + b"".join(_LENGTH.pack(len(f)) + f for f in frames)


def _frames(data: bytes) -> list[bytes]:
    """The frames of a message: itself, or those of a bundle."""
    if data[:1] != _KINDS["bundle"]:
        return [data]
    out, view, at = [], memoryview(data), 1
    while at < len(data):
        (n,) = _LENGTH.unpack_from(view, at)
        out.append(bytes(view[at + _LENGTH.size:at + _LENGTH.size + n]))
        at += _LENGTH.size + n
    return out


def _poller(*fds: int) -> "select.poll":
    """A poll object watching ``fds`` for input, made once: ``Connection.poll`` and
    ``multiprocessing.connection.wait`` build a selector on every call (tens of microseconds, a
    dozen times a case)."""
    p = select.poll()
    for fd in fds:
        p.register(fd, select.POLLIN)
    return p


def _poll_ms(seconds: float) -> int:
    """A poll timeout in whole milliseconds, rounded up (rounding down would spin before a deadline)."""
    return max(0, -int(-seconds * 1000 // 1))


def _host_main(job: Any, clean: "CleanState", msg: bytes, commands, conn, worker_pid: int) -> None:
    """A case process (forked from its worker): run the case in ``msg``, send ``start`` with its
    description and ``done`` with its record; then bring the process back to the clean state and,
    if it is (:meth:`~tltcheck.harness.clean.CleanState.restore`), say ``ready`` and run the next case
    its worker sends, else say ``retire`` with the reason and exit."""
    code = 0
    try:
        die_with_parent(worker_pid)
        clean.fork_started()
        while True:
            status = _host_case(job, clean, msg, conn)
            why = clean.restore() if status == "ok" else f"the case ended {status}"
            if why is not None:
                _send_frame(conn, "retire", -1, why)
                break
            _send_frame(conn, "ready", -1, None)
            try:
                msg = commands.recv_bytes()
            except (EOFError, OSError):
                break
    except BaseException:  # the worker records a case that dies without its record
        code = 70
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def _host_case(job: Any, clean: "CleanState", msg: bytes, conn) -> str:
    """One case in a case process: its record sent, its status returned (nothing of it kept)."""
    (index,) = _INDEX.unpack_from(msg)
    limit_memory(job.memory_limit)  # this case's growth, from what the process holds now
    payload = pickle.loads(memoryview(msg)[_INDEX.size:])
    clean.prepare()
    rec = run_guarded(job, index, payload, lambda d: _send_frame(conn, "start", index, d))
    _send_frame(conn, "done", index, rec)
    return str(rec.get("status"))


class _Host:
    """A case process seen from its worker: its pid, its command pipe and its messages."""

    def __init__(self, pid: int, commands, reader) -> None:
        self.pid, self.commands, self.reader = pid, commands, reader
        self.pidfd = os.pidfd_open(pid)
        self.messages = _poller(reader.fileno())
        self.either = _poller(reader.fileno(), self.pidfd)

    def close(self) -> dict:
        """Reap the process (it has exited or been killed); how it ended."""
        _, status = os.waitpid(self.pid, 0)
        os.close(self.pidfd)
        self.commands.close()
        self.reader.close()
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        return {"exitcode": -sig if sig else os.WEXITSTATUS(status),
                "signal": signal.Signals(sig).name if sig else None}


def _fork_host(job: Any, clean: "CleanState", msg: bytes, commands, me: int) -> _Host:
    from multiprocessing.connection import Pipe

    reader, writer = Pipe(duplex=False)
    host_r, host_w = Pipe(duplex=False)
    # the collector's counts the same at every fork: a case process collects at the same moments
    gc.collect()
    pid = os.fork()
    if pid == 0:
        reader.close()
        commands.close()
        host_w.close()
        _host_main(job, clean, msg, host_r, writer, me)
    writer.close()
    host_r.close()
    return _Host(pid, host_w, reader)


def _worker_main(commands, out, snapshot: dict, server_pid: int) -> None:
    """A worker: a clean process (forked from the fork server, it has built the job and made no formula
    of any case) that forks case processes, sends each case to one, relays that process's messages,
    and kills it at the case's hard deadline. It never works on a case itself, so every case process
    it forks starts from the same state, and one that has run cases runs another only once it is back
    in that state (:mod:`tltcheck.harness.clean`)."""
    from .clean import CleanState

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the run's process decides when to stop
    die_with_parent(server_pid)
    try:
        job = job_from_snapshot(snapshot)
    except TltcheckError as exc:  # a plug-in changed since the run started: every case records it
        _refuse_cases(commands, out, f"{type(exc).__name__}: {exc}")
    limit = hard_limit(job)
    me = os.getpid()
    clean = CleanState.take()
    if not snapshot.get("reuse", True):
        clean.reusable, clean.reason = False, "one case per process (asked for)"
    gc.collect()
    gc.freeze()
    host: _Host | None = None
    while True:
        # the payload is unpickled by the case process, not here: the worker's heap stays as it was
        msg, index = _next_command(commands, host)
        if host is not None:
            try:
                host.commands.send_bytes(msg)
            except OSError:  # it died between cases
                host.close()
                host = None
        fresh = host is None
        if host is None:
            host = _fork_host(job, clean, msg, commands, me)
        del msg
        held: list[bytes] = []  # the case's frames not sent yet
        info = _watch_case(host, out, time.monotonic() + limit, held)
        info["fresh"] = fresh
        if "retire" in info or "exitcode" in info:
            if "exitcode" not in info:
                info.update(host.close())
            host = None
        end = _encode_frame("end", index, info)
        out.send_bytes(_bundle([*held, end]) if held else end)


def _next_command(commands, host: "_Host | None" = None) -> tuple[bytes, int]:
    """The next case a worker is sent (its message and index). When the run closes the pipe, the
    worker exits, after its idle case process (told the same way) has exited and been reaped, so that
    the processes' times reach the fork server's children's times (``bench campaign`` reads them)."""
    try:
        msg = commands.recv_bytes()
    except (EOFError, OSError):
        msg = b""
    if not msg:
        if host is not None:
            host.commands.close()
            if host.either.poll(_poll_ms(WORKER_GRACE)):
                os.waitpid(host.pid, 0)
        os._exit(0)
    (index,) = _INDEX.unpack_from(msg)
    return msg, index


def _refuse_cases(commands, out, error: str) -> None:
    """A worker that cannot build its job answers each case it is sent with an error record naming why."""
    while True:
        _, index = _next_command(commands)
        _send_frame(out, "done", index, {"index": index, "status": "error", "error": error})
        _send_frame(out, "end", index, {"exitcode": 0, "signal": None, "killed": False})


def _watch_case(host: _Host, out, deadline: float, held: list[bytes]) -> dict:
    """Relay the case's messages until its process says ``ready`` or ``retire``, exits, or the
    case's deadline passes; how the case ended (``exitcode`` and ``signal`` when the process is gone).

    The ``start`` frame goes out at once (the run's process then holds the case's description even
    if this worker dies); the ``done`` frame is put in ``held``, to go out in one message with the
    case's ``end`` (the run's process wakes twice a case, not three times)."""
    reader = host.reader.fileno()
    start, done = _KINDS["start"][0], _KINDS["done"][0]
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            os.kill(host.pid, signal.SIGKILL)
            return {**host.close(), "killed": True}
        ready = {fd for fd, _ in host.either.poll(_poll_ms(remaining))}
        if reader in ready:
            try:
                data = host.reader.recv_bytes()
            except (EOFError, OSError):  # closed, or a message cut short by the process's death
                return {**host.close(), "killed": False}
            if data[0] == start:
                out.send_bytes(data)
                continue
            if data[0] == done:
                held.append(data)
                continue
            kind, _, body = _read_frame(data)
            if kind == "ready":
                return {"killed": False}
            if kind == "retire":
                return {"retire": body, "killed": False}
        elif host.pidfd in ready:
            try:  # messages sent just before the exit
                while host.messages.poll(0):
                    data = host.reader.recv_bytes()
                    if data[0] == start:
                        out.send_bytes(data)
                    elif data[0] == done:
                        held.append(data)
            except (EOFError, OSError):
                pass
            return {**host.close(), "killed": False}


def hard_limit(job: Any) -> float:
    """Seconds after which the parent kills a case (its own timer cannot interrupt Spot)."""
    fixed = getattr(job, "hard_limit", None)
    if isinstance(fixed, (int, float)):
        return float(fixed)
    shrink = getattr(job, "shrink", {}) or {}
    extra = float(shrink.get("time_limit", 0.0)) + max(5.0, job.time_limit) if shrink.get("enabled") else 0.0
    return job.time_limit + extra + max(5.0, 0.5 * job.time_limit)


_daemon = {"lock": threading.Lock(), "depth": 0, "was": None}


@contextmanager
def _daemonless():
    """Let a daemonic process (a Dask worker under its nanny) start worker processes while a
    runner runs: the runner kills its workers before returning. Dask runs chunks in threads,
    so a count, not a saved value, decides when the flag comes back."""
    import multiprocessing.process as mpp

    cfg = mpp.current_process()._config
    with _daemon["lock"]:
        if _daemon["depth"] == 0:
            _daemon["was"] = cfg.get("daemon")
            cfg["daemon"] = False
        _daemon["depth"] += 1
    try:
        yield
    finally:
        with _daemon["lock"]:
            _daemon["depth"] -= 1
            if _daemon["depth"] == 0:
                cfg["daemon"] = _daemon["was"]


#: Seconds past a case's hard deadline after which the run's process gives up on its worker
#: (the worker kills the case at the deadline itself; this only catches a worker that is stuck).
WORKER_GRACE = 10.0


class _Worker:
    """One worker process, seen from the run's process: the cases sent to it, in order."""

    def __init__(self, ctx, server_pid: int, snapshot: dict, limit: float):
        cmd_r, cmd_w = ctx.Pipe(duplex=False)
        out_r, out_w = ctx.Pipe(duplex=False)
        self.proc = ctx.Process(target=_worker_main, args=(cmd_r, out_w, snapshot, server_pid), daemon=True)
        self.proc.start()
        cmd_r.close()
        out_w.close()
        self.commands, self.out = cmd_w, out_r
        self.frames = _poller(out_r.fileno())
        self._exit = _poller(self.proc.sentinel)
        self.limit = limit
        self.queue: list[int] = []  # cases sent, the first one running
        self.desc: dict[int, dict] = {}
        self.started = time.monotonic()
        self.processes = 0  # case processes this worker forked
        self.retired: dict[str, int] = {}  # why case processes were not given another case
        # commands go out from a thread of their own: a payload larger than the pipe's buffer
        # (a comparison pair's abstraction) blocks its sender until the worker reads it, which the
        # worker does only after its current case, whose record it may be blocked writing to us
        # (a small command, while the pipe holds little, is written at once: handing every command
        # to the thread cost a thread switch a case)
        import queue

        self._capacity = _pipe_capacity(cmd_w.fileno())
        self._sizes: dict[int, int] = {}  # bytes of the commands of the cases in the queue
        self._handed = self._sent = 0  # commands given to the thread, and sent by it (each written by one thread)
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._sender = threading.Thread(target=self._send_all, name="tltcheck-worker-commands", daemon=True)
        self._sender.start()

    def _send_all(self) -> None:
        while True:
            msg = self._outbox.get()
            if msg is None:
                return
            try:
                self.commands.send_bytes(msg)
            except (OSError, ValueError):  # the worker is gone (or killed): the run's loop sees it
                return
            self._sent += 1

    def send(self, index: int, payload: Any) -> None:
        if not self.queue:
            self.started = time.monotonic()
        msg = _INDEX.pack(index) + pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
        # unread bytes in the pipe are at most the commands of the cases not yet ended: if this one
        # fits beside them, writing it cannot block (and nothing the thread holds may go first)
        unread = sum(self._sizes.values()) + len(msg) + _FRAME_MARGIN * (len(self._sizes) + 1)
        self.queue.append(index)
        self._sizes[index] = len(msg)
        if self._handed == self._sent and unread <= self._capacity:
            try:
                self.commands.send_bytes(msg)
            except OSError:  # the worker is gone: the run's loop sees it
                pass
            return
        self._handed += 1
        self._outbox.put(msg)

    def _ended(self) -> None:
        self._sizes.pop(self.queue.pop(0), None)

    def alive(self) -> bool:
        """``proc.is_alive()``, without building a selector while the process runs."""
        return not self._exit.poll(0) or self.proc.is_alive()

    @property
    def deadline(self) -> float:
        return self.started + self.limit + WORKER_GRACE

    def records(self, job: Any) -> list[dict]:
        """The final records of the cases that ended since the last call."""
        out = []
        try:
            while self.frames.poll(0):
                for frame in _frames(self.out.recv_bytes()):
                    rec = self._frame(job, *_read_frame(frame))
                    if rec is not None:
                        out.append(rec)
        except (EOFError, OSError):
            pass
        return out

    def _frame(self, job: Any, kind: str, index: int, body: Any) -> dict | None:
        """Take one frame of this worker's; the final record of a case, if it ends one."""
        if kind == "end":
            self.processes += bool(body.get("fresh"))
            if body.get("retire"):
                self.retired[body["retire"]] = self.retired.get(body["retire"], 0) + 1
        if not self.queue or index != self.queue[0]:
            return None  # a case this run already gave up on, or the end of one recorded
        if kind == "start":
            self.desc[index] = body
            return None
        # "done"; or "end" without "done": the case died or was killed
        rec = body if kind == "done" else self._lost(job, index, body)
        self._ended()
        self.desc.pop(index, None)
        self.started = time.monotonic()
        return rec

    def _lost(self, job: Any, index: int, info: dict) -> dict:
        desc = self.desc.get(index, {})
        if info.get("killed"):
            return {"index": index, "status": "timeout", **desc, "limit_s": job.time_limit, "killed": True}
        return {"index": index, "status": "crash", **desc, "exitcode": info.get("exitcode"),
                "signal": info.get("signal")}

    def close(self) -> None:
        """End the worker after its run: it exits once its pipe is closed (killed after a grace)."""
        self._outbox.put(None)
        self._sender.join(timeout=5)
        self.commands.close()
        self.proc.join(timeout=WORKER_GRACE)
        self.kill()

    def kill(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join()
        self._outbox.put(None)
        self._sender.join(timeout=5)
        self.commands.close()
        self.out.close()


#: Bytes a frame adds to its message (``Connection.send_bytes``'s header), counted generously.
_FRAME_MARGIN = 16


def _pipe_capacity(fd: int) -> int:
    """Bytes that can be written to the pipe ``fd`` without blocking when it is empty; the least a
    pipe holds (one page) where the size cannot be read."""
    import fcntl

    try:
        return int(fcntl.fcntl(fd, getattr(fcntl, "F_GETPIPE_SZ", 1032)))
    except OSError:
        return 4096


def _restart_server():
    from multiprocessing import forkserver

    try:
        forkserver._forkserver._stop()
    except Exception:  # pragma: no cover - already gone
        pass
    return _context(), _server_pid()


def _server_pid() -> int:
    from multiprocessing import forkserver

    return int(forkserver._forkserver._forkserver_pid)


#: Cases sent to a worker ahead of the one it runs, so that it forks the next case the moment the
#: last one ends, without waiting for the run's process to be scheduled.
AHEAD = 1


#: Workers kept between runs of the same job in one process (the chunks of a Dask worker), by the
#: job's snapshot: a worker is as clean after a run as before, since it never works on a case.
_IDLE: dict[str, list[_Worker]] = {}
_IDLE_LOCK = threading.Lock()


#: Whether a case process that is back in the clean state after a case runs the next one
#: (:mod:`tltcheck.harness.clean`); False forks a fresh process for every case, as does the
#: environment variable ``TLTCHECK_ONE_CASE_PER_PROCESS=1`` (``--one-case-per-process``).
REUSE = True


def _reuse(asked: bool | None) -> bool:
    if asked is not None:
        return bool(asked)
    return REUSE and os.environ.get("TLTCHECK_ONE_CASE_PER_PROCESS", "") not in ("1", "true", "yes")


def run_local(job: Any, indices: Iterable[int], on_result: Callable[[dict], None], workers: int | None = None,
              keep: bool = False, reuse: bool | None = None, stats: dict | None = None) -> None:
    """Run the cases ``indices`` of ``job`` in case processes forked from clean workers, with
    ``workers`` workers at once, calling ``on_result`` as each finishes.

    A case process that is back in the clean state after its case runs the
    worker's next case (unless ``reuse`` is False, default :data:`REUSE`);
    one that is not is replaced by a fresh fork. With ``keep``, the workers
    outlive the run, for the next run of the same job in this process.
    ``stats``, if given, receives ``cases``, ``processes`` (case processes
    forked) and ``retired`` (why processes were not reused, with counts).
    """
    ctx = _context()
    server = _server_pid()
    snapshot = {**snapshot_of(job), "reuse": _reuse(reuse)}
    tally = stats if stats is not None else {}
    tally.setdefault("cases", 0)
    tally.setdefault("processes", 0)
    tally.setdefault("retired", {})
    pending = iter(int(i) for i in indices)
    retry: list[int] = []  # sent to a worker that died before starting them
    tries: dict[int, int] = {}  # how often a case's worker died before the case started
    n_workers = max(1, int(workers or job.workers))
    limit = hard_limit(job)
    pool: list[_Worker] = []
    exhausted = False
    key = json.dumps(snapshot, sort_keys=True, default=str) if keep else None
    finished = False
    watched: tuple[list[_Worker], Any] | None = None  # the busy workers and a poll object on their pipes

    def start_worker() -> _Worker:
        nonlocal ctx, server
        with _IDLE_LOCK:
            idle = _IDLE.get(key, []) if key is not None else []
            while idle:
                w = idle.pop()
                if w.proc.is_alive():
                    return w
                w.kill()
        for attempt in range(4):
            try:
                return _Worker(ctx, server, snapshot, limit)
            except (EOFError, ConnectionError, BrokenPipeError) as exc:
                # the fork server is gone (killed from outside, or a fork failed):
                # start a fresh one, as clean as the first
                if attempt == 3:
                    raise TltcheckError(f"cannot start a worker process: the fork server failed "
                                        f"({type(exc).__name__}: {exc})") from None
                time.sleep(0.2 * (attempt + 1))
                ctx, server = _restart_server()
        raise AssertionError("unreachable")

    def next_index() -> int | None:
        nonlocal exhausted
        if retry:
            return retry.pop(0)
        if exhausted:
            return None
        i = next(pending, None)
        exhausted = i is None
        return i

    def lose(w: _Worker, status: str) -> None:
        """The worker is dead or stuck: its running case is lost, the cases queued behind it go to another."""
        running = w.queue[0] if w.queue else None
        if running is not None and (status == "timeout" or running in w.desc):
            code = w.proc.exitcode
            info = {"killed": True} if status == "timeout" else {
                "exitcode": code, "signal": signal.Signals(-code).name if code is not None and code < 0 else None}
            result({**w._lost(job, running, info), "worker_died": True})
            retry.extend(w.queue[1:])
        else:
            # a worker that dies before its case starts (it could not build the job): the case
            # goes to a fresh worker once, and is a crash the second time, so that a run always ends
            code = w.proc.exitcode
            for i in w.queue[:1]:
                tries[i] = tries.get(i, 0) + 1
                if tries[i] > 1:
                    result({"index": i, "status": "crash", "exitcode": code, "worker_died": True,
                               "signal": signal.Signals(-code).name if code is not None and code < 0 else None})
                else:
                    retry.append(i)
            retry.extend(w.queue[1:])
        w.kill()
        count(w)
        pool.remove(w)

    def count(w: _Worker) -> None:
        tally["processes"] += w.processes
        for why, n in w.retired.items():
            tally["retired"][why] = tally["retired"].get(why, 0) + n
        w.processes, w.retired = 0, {}

    def result(rec: dict) -> None:
        tally["cases"] += 1
        on_result(rec)

    with _daemonless():
        try:
            while True:
                while len(pool) < n_workers and (retry or not exhausted):
                    pool.append(start_worker())
                for w in pool:
                    while len(w.queue) <= AHEAD:
                        i = next_index()
                        if i is None:
                            break
                        w.send(i, job.case_payload(i))
                busy = [w for w in pool if w.queue]
                if not busy:
                    break
                if watched is None or watched[0] != busy:
                    watched = (busy, _poller(*[w.out.fileno() for w in busy], *[w.proc.sentinel for w in busy]))
                timeout = max(0.0, min(min(w.deadline for w in busy) - time.monotonic(), 0.5))
                watched[1].poll(_poll_ms(timeout))
                for w in busy:
                    for rec in w.records(job):
                        result(rec)
                    if not w.alive():
                        for rec in w.records(job):  # sent just before it died
                            result(rec)
                        lose(w, "crash")
                    elif w.queue and time.monotonic() > w.deadline:
                        lose(w, "timeout")
            finished = True
        finally:
            for w in pool:
                if finished and w.proc.is_alive():
                    w.records(job)  # the end frames that have arrived (the counts only)
                count(w)
                if finished and key is not None and w.proc.is_alive():
                    with _IDLE_LOCK:
                        _IDLE.setdefault(key, []).append(w)
                elif finished:
                    w.close()
                else:
                    w.kill()


def _dask_chunk(snapshot: dict, items: list[tuple[int, Any]]) -> list[dict]:
    """A Dask task: one chunk of cases, run in the same isolated processes as a local run."""
    job = job_from_snapshot(snapshot)
    payloads = dict(items)
    job.case_payload = payloads.__getitem__  # the payloads came with the task
    out: list[dict] = []
    # the worker stays for the next chunk of this job: one process start per Dask worker, not per chunk
    run_local(job, [i for i, _ in items], out.append, workers=1, keep=True)
    return out


def run_dask(job: Any, indices: Sequence[int], on_result: Callable[[dict], None], address: str,
             connect_timeout: float = 30.0) -> None:
    """Run ``indices`` on the Dask cluster at ``address``, in chunks of ``job.chunk`` cases."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise TltcheckError("--scheduler needs the 'dask' extra: pip install 'tltcheck[dask]'") from None
    if not connect_timeout > 0:
        raise InvalidArgument(f"--connect-timeout must be a positive number of seconds, not {connect_timeout!r}")
    try:
        client = Client(address, timeout=connect_timeout)
    except (OSError, TimeoutError, ValueError) as exc:  # ValueError: an address Dask cannot parse
        raise TltcheckError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        snapshot = snapshot_of(job)
        idx = list(indices)
        chunks = [idx[i:i + job.chunk] for i in range(0, len(idx), job.chunk)]
        futures = [client.submit(_dask_chunk, snapshot, [(i, job.case_payload(i)) for i in c], pure=False,
                                 key=f"tltcheck-{job.name}-{c[0]}-{os.getpid()}") for c in chunks]
        for fut in as_completed(futures):
            for rec in fut.result():
                on_result(rec)
    finally:
        client.close()


# ----------------------------------------------------------------- results
def read_results(path: str | Path, repair: bool = False) -> dict[int, dict]:
    """The finished cases of a results file, by index (an index written twice keeps its first
    record, unless that one is :func:`superseded`: then the next one).

    Only a torn *last* line (no newline: a kill in mid-write) is ignored, and
    with ``repair`` cut off. Any other line that is not a record is a
    :class:`ScenarioError` naming the file and the line, and nothing is changed.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "r.jsonl"
    >>> _ = p.write_text('{"index": 0, "status": "ok"}\\n{"index": 1, "sta')
    >>> sorted(read_results(p, repair=True)), p.read_text()
    ([0], '{"index": 0, "status": "ok"}\\n')
    >>> _ = p.write_text('{"index": 0}\\ngarbage\\n{"index": 2}\\n')
    >>> read_results(p, repair=True)
    Traceback (most recent call last):
    ...
    tltcheck.errors.ScenarioError: ...r.jsonl: line 2: not a result record (...); nothing was changed: repair or delete that line, or start over with --fresh
    """
    path = Path(path)
    out: dict[int, dict] = {}
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        return out
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read file: {exc.strerror or exc}") from None
    pos, lineno = 0, 0
    torn_at = None
    while pos < len(data):
        nl = data.find(b"\n", pos)
        lineno += 1
        if nl < 0:
            torn_at = pos  # torn last line: the only damage a kill can do
            break
        line = data[pos:nl]
        try:
            rec = json.loads(line)
            idx = rec["index"]
            if isinstance(idx, bool) or not isinstance(idx, int) or idx < 0:
                raise ValueError(f"index {idx!r} is not a case number")
        except (ValueError, KeyError, TypeError, RecursionError) as exc:
            msg = str(exc)[:80] if not isinstance(exc, KeyError) else "no field 'index'"
            raise ScenarioError(f"{path}: line {lineno}: not a result record ({msg}); nothing was changed: "
                                "repair or delete that line, or start over with --fresh") from None
        if idx not in out or superseded(out[idx]):
            out[idx] = rec
        pos = nl + 1
    if repair and torn_at is not None:
        fd = open_no_follow(path, os.O_WRONLY)  # never cut a file a link points to
        try:
            os.ftruncate(fd, torn_at)
            os.fsync(fd)
        finally:
            os.close(fd)
    return out


def canonical_results(path: str | Path) -> bytes:
    """The records of a results file, stripped of measurements, one per line in index order."""
    recs = read_results(path)
    return b"".join(json.dumps(strip_measurements(recs[i]), sort_keys=True).encode() + b"\n" for i in sorted(recs))


def plugin_change(before: Sequence[Mapping], now: Sequence[Mapping]) -> str | None:
    """The line that says how the plug-ins of stored results differ from those loaded now, or None.

    Examples
    --------
    >>> plugin_change([{"name": "d", "version": "sha256:1"}], [{"name": "d", "version": "sha256:2"}])
    'plug-in d changed since these results were written (version sha256:1, now sha256:2)'
    >>> plugin_change([], [{"name": "d", "version": "1.0"}])
    'plug-in d was not loaded when these results were written'
    """
    old = {str(p.get("name")): str(p.get("version")) for p in before if isinstance(p, Mapping)}
    new = {str(p.get("name")): str(p.get("version")) for p in now}
    for name in sorted(old.keys() | new.keys()):
        if name not in new:
            return f"plug-in {name} ({old[name]}) was loaded when these results were written, and is not now"
        if name not in old:
            return f"plug-in {name} was not loaded when these results were written"
        if old[name] != new[name]:
            return f"plug-in {name} changed since these results were written (version {old[name]}, now {new[name]})"
    return None


def job_fingerprint(content: Any) -> str:
    """Hash of what decides a job's records: its configuration, the tltcheck version, a hash of
    tltcheck's own source (:func:`~tltcheck.provenance.source_hash`: an edit between releases, or in
    an editable install, changes it too), the Spot version and the name and version of every
    plug-in loaded (docs/extending.md; none loaded: nothing is added).

    Examples
    --------
    >>> job_fingerprint({"a": 1}) == job_fingerprint({"a": 1}) != job_fingerprint({"a": 2})
    True
    """
    import spot

    from .. import __version__
    from ..provenance import source_hash

    d = {"content": content, "tltcheck": __version__, "source": source_hash(), "spot": spot.version()}
    used = fingerprint_records()
    if used:
        d["plugins"] = used
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


class ResultsStore:
    """An output directory owned by one run: lock, metadata, fingerprinted records.

    ``meta_name`` is the metadata file (``campaign.json``, ``compare.json``,
    ``run.json``), ``fingerprint`` the job's :func:`job_fingerprint`, ``source``
    the configuration file (for messages), ``owned`` the glob patterns
    (relative to ``directory``) that ``fresh`` removes besides the results,
    ``results_name`` the results file (``results.jsonl``; ``runs.jsonl`` for
    ``tltcheck run``). Neither the results nor the metadata file is ever
    opened through a symbolic link. Records of errors caused by the
    environment (:func:`from_environment`) are not returned as done.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with ResultsStore(d, "m.json", "f1", "<doc>") as st:
    ...     st.open({"format": "x"})
    ...     st.append({"index": 0, "status": "ok"})
    ...     ResultsStore(d, "m.json", "f1", "<doc>").__enter__()
    Traceback (most recent call last):
    ...
    tltcheck.errors.OutputError: ...: another tltcheck run is writing this directory (lock ....lock is held); wait for it to finish, or use another output directory
    >>> with ResultsStore(d, "m.json", "f2", "<doc>") as st:
    ...     st.open({"format": "x"})
    Traceback (most recent call last):
    ...
    tltcheck.errors.ScenarioError: <doc>: ...results.jsonl holds 1 record(s) of another configuration or version (of the job, of tltcheck's code or of Spot: fingerprint f1, now f2); use --fresh to start over, or another output directory
    """

    RESULTS = "results.jsonl"
    LOCK = ".lock"
    #: Seconds between two syncs of the results file (see :meth:`append`).
    SYNC_EVERY = 1.0

    def __init__(self, directory: str | Path, meta_name: str, fingerprint: str, source: str,
                 owned: Sequence[str] = (), results_name: str | None = None):
        self.directory = Path(directory)
        self.meta_path = self.directory / meta_name
        self.results_path = self.directory / (results_name or self.RESULTS)
        self.fingerprint = fingerprint
        self.source = source
        self.owned = tuple(owned)
        self._lock = None
        self._fd: int | None = None
        self._synced = time.monotonic()

    # ------------------------------------------------------------ locking
    def __enter__(self) -> "ResultsStore":
        from filelock import FileLock, Timeout

        make_dir(self.directory)
        lock_path = self.directory / self.LOCK
        refuse_link(lock_path)  # filelock opens its file with O_TRUNC: through a link it would empty the target
        lock = FileLock(str(lock_path), mode=0o644)
        try:
            lock.acquire(timeout=0)
        except Timeout:
            raise OutputError(f"{self.directory}: another tltcheck run is writing this directory (lock {lock_path} "
                              "is held); wait for it to finish, or use another output directory") from None
        except OSError as exc:
            raise OutputError(f"{lock_path}: cannot write file: {exc.strerror or exc}") from None
        self._lock = lock
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.close()
        finally:
            self._release()

    def _release(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    # ------------------------------------------------------------ records
    def open(self, meta: Mapping, fresh: bool = False) -> dict[int, dict]:
        """Check (or, with ``fresh``, clear) the directory, write ``meta``; the finished records."""
        if self._lock is None:
            raise RuntimeError("ResultsStore.open outside its `with` block")
        for p in (self.results_path, self.meta_path):
            refuse_link(p)  # before anything is read, cut or removed
        if fresh:
            for p in [self.results_path, self.meta_path]:
                p.unlink(missing_ok=True)
            for pattern in self.owned:
                for p in self.directory.glob(pattern):
                    if p.is_file() and p.resolve().parent.is_relative_to(self.directory.resolve()):
                        p.unlink()
        old: Any = None
        if not fresh and self.meta_path.exists():
            # a damaged metadata file is reported, never silently replaced
            old = read_data_file(self.meta_path, ScenarioError, kind="json")
            if not isinstance(old, dict):
                raise ScenarioError(f"{self.meta_path}: not a metadata record; use --fresh to start over")
        done = read_results(self.results_path, repair=True)
        foreign = [r for r in done.values() if r.get("fingerprint") != self.fingerprint]
        if foreign:
            other = foreign[0].get("fingerprint")
            changed = plugin_change(old.get("plugins", []) if isinstance(old, dict) else [], plugin_records())
            why = changed or (f"{self.results_path} holds {len(foreign)} record(s) of another configuration or "
                              f"version (of the job, of tltcheck's code or of Spot: fingerprint {other}, "
                              f"now {self.fingerprint})")
            raise ScenarioError(f"{self.source}: {why}; use --fresh to start over, or another output directory")
        again = sorted(i for i, r in done.items() if superseded(r))
        if again:
            print(f"{self.source}: {len(again)} record(s) of errors caused by the environment (field 'cause'), "
                  f"e.g. case {again[0]}, are run again", file=sys.stderr)
            done = {i: r for i, r in done.items() if not superseded(r)}
        extra = {"plugins": plugin_records()} if plugin_records() else {}
        write_json_atomic(self.meta_path, {**meta, **extra, "fingerprint": self.fingerprint})
        return done

    def append(self, rec: dict) -> dict:
        """Append ``rec`` (stamped with the fingerprint) as one line; returns the stored record.

        The line is written to the file at once (a run killed a moment later
        keeps it: the kernel holds it), and the file is synced at most every
        :attr:`SYNC_EVERY` seconds and when the store closes: one fsync per
        record (about 4 ms here) would cap a run at a few hundred records a
        second. A machine that loses power loses at most the last second of
        records, and resume cuts a torn last line and runs those cases again.
        """
        if self._lock is None:
            raise RuntimeError("ResultsStore.append outside its `with` block")
        rec = {**rec, "fingerprint": self.fingerprint}
        used = fingerprint_records()
        if used:  # a record names the plug-ins it was computed with
            rec["plugins"] = dict(used)
        line = (json.dumps(to_jsonable(rec), separators=(",", ":")) + "\n").encode("utf-8")
        if self._fd is None:  # opened once for the run, never through a symbolic link
            make_dir(self.directory)
            self._fd = open_no_follow(self.results_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        try:
            view = memoryview(line)
            while view:
                view = view[os.write(self._fd, view):]
            if time.monotonic() - self._synced >= self.SYNC_EVERY:
                self._sync()
        except OSError as exc:
            raise _cannot_write(self.results_path, exc) from None
        return rec

    def _sync(self) -> None:
        os.fsync(self._fd)
        self._synced = time.monotonic()

    def close(self) -> None:
        """Sync and close the results file (the store stays locked until its ``with`` block ends)."""
        if self._fd is not None:
            try:
                self._sync()
            except OSError as exc:
                raise _cannot_write(self.results_path, exc) from None
            finally:
                os.close(self._fd)
                self._fd = None


# ------------------------------------------------------------------ running
def run_and_record(job: Any, store: ResultsStore, todo: Iterable[int], done: dict[int, dict], *, total: int,
                   desc: str, unit: str, counter: str, counts: Callable[[dict], Any], progress: bool,
                   scheduler: str | None = None, connect_timeout: float = 30.0) -> int:
    """Run the cases ``todo`` of ``job`` (local processes, or Dask at ``scheduler``)
    and append every record to ``store`` the moment it arrives, so that a
    killed run keeps everything finished. ``done`` is updated in place; a
    progress bar shows how many records ``counts`` flags (failures,
    over-claims). Shared by campaigns and comparisons; returns that count."""
    check_environment()
    count = sum(1 for r in done.values() if counts(r))
    todo = list(todo) if scheduler else todo
    if done:  # a rerun says that it reuses earlier records (--fresh starts over)
        print(f"{desc}: resuming: {len(done)} of {total} done" if len(done) < total else
              f"{desc}: all {len(done)} of {total} already done (--fresh starts over)", file=sys.stderr)
    bar = None
    if progress and len(done) < total:
        from tqdm import tqdm

        # disable=None: no bar off a terminal (tqdm's TTY detection), so logs get no carriage returns
        bar = tqdm(total=total, initial=len(done), unit=unit, desc=desc, dynamic_ncols=True,
                   file=sys.stderr, smoothing=0.05, disable=None)
        bar.set_postfix({counter: count})

    def on_result(rec: dict) -> None:
        nonlocal count
        rec = store.append(rec)
        done[int(rec["index"])] = rec
        count += bool(counts(rec))
        if bar is not None:
            bar.update(1)
            bar.set_postfix({counter: count})

    try:
        if scheduler:
            if todo:
                run_dask(job, todo, on_result, scheduler, connect_timeout)
        else:
            run_local(job, todo, on_result)
    finally:
        if bar is not None:
            bar.close()
    return count
