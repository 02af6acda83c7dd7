"""Plain, JSON-ready records, and writing them safely (docs/semantics.md §8).

Examples
--------
>>> import numpy as np
>>> to_jsonable({"n": np.int64(3), "set": np.array([True, False]), "t": (1, 2)})
{'n': 3, 'set': [True, False], 't': [1, 2]}
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import OutputError

__all__ = ["MEASURED_FIELDS", "strip_measurements", "to_jsonable", "read_data_file", "write_json_atomic", "write_text_atomic",
           "write_files_atomic", "append_jsonl", "refuse_link", "open_no_follow", "machine_info", "mask_to_list", "make_dir",
           "OutputError"]


def _cannot_write(path: Path, exc: OSError, what: str = "file") -> OutputError:
    return OutputError(f"{path}: cannot write {what}: {exc.strerror or exc}")


def make_dir(path: str | Path) -> Path:
    """``mkdir -p path``, raising :class:`OutputError` that names ``path``.

    Examples
    --------
    >>> make_dir("/proc/no/such/dir")
    Traceback (most recent call last):
    ...
    tltcheck.errors.OutputError: /proc/no/such/dir: cannot write directory: No such file or directory
    """
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"{path}: cannot write directory: a file of that name is in the way") from None
    except OSError as exc:
        raise _cannot_write(path, exc, "directory") from None
    return path


_PLAIN = frozenset((str, int, float, bool, type(None)))


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars and arrays, tuples, sets and dataclasses to JSON types."""
    t = type(obj)  # the plain types first, exactly: a record is mostly these (runs once per record field)
    if t in _PLAIN:
        return obj
    if t is dict:
        return {k if type(k) is str else str(k): to_jsonable(v) for k, v in obj.items()}
    if t is list:
        return [to_jsonable(v) for v in obj]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if hasattr(obj, "to_dict"):
            return to_jsonable(obj.to_dict())
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, (set, frozenset)):
        return sorted(to_jsonable(v) for v in obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


def mask_to_list(mask: np.ndarray) -> list[int]:
    """Sorted state indices of a boolean mask, as Python ints."""
    return np.flatnonzero(mask).tolist()


def write_json_atomic(path: str | Path, data: Any, indent: int | None = 1) -> None:
    """Write JSON to ``path`` through a temporary file and a rename, so that a
    reader never sees a half-written file."""
    text = json.dumps(to_jsonable(data), indent=indent) + "\n"
    write_text_atomic(path, text)


def _link_error(path: Path) -> OutputError:
    return OutputError(f"{path}: is a symbolic link; tltcheck writes no output through a link "
                       "(remove it, or use another output directory)")


def refuse_link(path: str | Path) -> None:
    """Raise :class:`OutputError` if ``path`` is a symbolic link (an output file is never
    written through one: it could point anywhere outside the output directory).

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp()); (d / "r.jsonl").symlink_to("/etc/passwd")
    >>> refuse_link(d / "r.jsonl")
    Traceback (most recent call last):
    ...
    tltcheck.errors.OutputError: .../r.jsonl: is a symbolic link; tltcheck writes no output through a link (remove it, or use another output directory)
    """
    if Path(path).is_symlink():
        raise _link_error(Path(path))


def open_no_follow(path: str | Path, flags: int, mode: int = 0o666) -> int:
    """``os.open`` with ``O_NOFOLLOW`` (no race between a check and the open); a link is
    :class:`OutputError`, as is any other failure, naming ``path``."""
    path = Path(path)
    try:
        return os.open(path, flags | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), mode)
    except OSError as exc:
        import errno

        if exc.errno == errno.ELOOP and path.is_symlink():
            raise _link_error(path) from None
        raise _cannot_write(path, exc) from None


def append_jsonl(path: str | Path, record: Any) -> None:
    """Append one record as a line, flushed and synced, so that a killed run
    keeps every line it finished. Never through a symbolic link (:func:`refuse_link`)."""
    path = Path(path)
    make_dir(path.parent)
    line = (json.dumps(to_jsonable(record), separators=(",", ":")) + "\n").encode("utf-8")
    fd = open_no_follow(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
    try:
        view = memoryview(line)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    except OSError as exc:
        raise _cannot_write(path, exc) from None
    finally:
        os.close(fd)


#: Fields of a record that measure the run (time, machine, memory), not the case.
MEASURED_FIELDS = frozenset({"seconds", "timings", "check_timings", "peak_mib", "peak_scope", "machine"})


def _measured(key: str) -> bool:
    # every duration is named ``seconds`` or ``*_seconds`` (e.g. the Spot cross-check's ``spot_seconds``)
    return key in MEASURED_FIELDS or key.endswith("_seconds")


def strip_measurements(rec: Any) -> Any:
    """``rec`` without the fields of :data:`MEASURED_FIELDS` and the durations
    (``*_seconds``), at any depth: what must be the same on every run of a job.

    Examples
    --------
    >>> strip_measurements({"index": 0, "seconds": 1.5, "exact": {"n": 2, "spot_seconds": 0.2, "timings": {"solve": 0.1}}})
    {'index': 0, 'exact': {'n': 2}}
    """
    if isinstance(rec, dict):
        return {k: strip_measurements(v) for k, v in rec.items() if not _measured(k)}
    if isinstance(rec, list):
        return [strip_measurements(v) for v in rec]
    return rec


def machine_info() -> dict:
    """What a benchmark record says about the machine it ran on."""
    import numpy

    info = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "numpy": numpy.__version__,
    }
    try:
        import spot

        info["spot"] = spot.version()
    except Exception:  # pragma: no cover - spot is a dependency
        pass
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def write_text_atomic(path: str | Path, text: str | bytes) -> None:
    """Write text (or bytes) through a temporary file and a rename; never through a
    symbolic link (:func:`refuse_link`)."""
    write_files_atomic({path: text})


def write_files_atomic(files: Mapping[str | Path, str | bytes]) -> None:
    """Write a set of files as a unit: every file to a temporary file beside it
    first, then all renamed into place. When any write fails (a full disk),
    every temporary file is removed and no file of the set is replaced, so an
    old set is never left half updated. Never through a symbolic link.

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> write_files_atomic({d / "a.md": "# a\\n", d / "a.json": b"{}"})
    >>> sorted(p.name for p in d.iterdir())
    ['a.json', 'a.md']
    """
    staged: list[tuple[str, Path]] = []
    try:
        for path, content in files.items():
            path = Path(path)
            make_dir(path.parent)
            if path.is_dir() and not path.is_symlink():
                raise OutputError(f"{path}: cannot write file: it is a directory")
            refuse_link(path)
            data = content.encode("utf-8") if isinstance(content, str) else bytes(content)
            try:
                fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
            except OSError as exc:
                raise _cannot_write(path, exc) from None
            staged.append((tmp, path))
            try:
                # mkstemp makes the file 0600; a result file gets the mode any new file gets (0666 less the umask)
                os.fchmod(fd, 0o666 & ~_umask())
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data)
            except OSError as exc:
                # name the file asked for, not the temporary one
                raise _cannot_write(path, exc) from None
        for tmp, path in staged:
            refuse_link(path)  # a link made meanwhile would be replaced, not followed: refuse it all the same
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise _cannot_write(path, exc) from None
    finally:
        for tmp, _ in staged:
            if os.path.lexists(tmp):
                os.unlink(tmp)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def read_data_file(path: str | Path, error: type[Exception], kind: str | None = None) -> Any:
    """Read a JSON or TOML data file (by suffix, or ``kind``), raising ``error``
    with a message that names the file (and the line, for a syntax error).

    Every data file of tltcheck (scenarios, corpora, campaigns, witnesses,
    cases) is read through here, so they all fail the same clear way.

    Examples
    --------
    >>> read_data_file("no/such/file.toml", ValueError)
    Traceback (most recent call last):
    ...
    ValueError: no/such/file.toml: cannot read file: No such file or directory
    """
    import tomllib

    path = Path(path)
    kind = kind or ("json" if path.suffix == ".json" else "toml")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read file: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a UTF-8 text file") from None
    if kind == "json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise error(f"{path}: not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None
        except RecursionError:
            raise error(f"{path}: not valid JSON: nested too deeply (tltcheck docs limits)") from None
        except ValueError as exc:  # e.g. an integer of more than 4300 digits
            raise error(f"{path}: not valid JSON: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{path}: not valid TOML: nested too deeply (tltcheck docs limits)") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise error(f"{path}: not valid TOML: {exc}") from None
