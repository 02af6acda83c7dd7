"""Which code computed a record: content hashes of tltcheck's own source.

A version number says which release made a result, but not which code: an
editable install, a checkout between releases or a local patch all run
code the version does not name. The results store's fingerprint
(:func:`tltcheck.harness.runner.job_fingerprint`) and the abstraction cache's
key (:func:`tltcheck.abstraction.store.cache_key`) therefore include a hash
of the source files themselves, read from where Python imports them (so an
editable install hashes the working tree). A change of any byte of those
files, a comment included, changes the hash: a resume is then refused and a
cached abstraction rebuilt, which costs a rebuild but never mixes or serves
records of two implementations.

Examples
--------
>>> len(source_hash()) == 16 and source_hash() == source_hash()
True
>>> source_hash("abstraction") != source_hash()
True
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

__all__ = ["source_hash", "files_hash", "PACKAGE_DIR"]

#: The directory Python imports tltcheck from (the working tree of an editable install).
PACKAGE_DIR = Path(__file__).resolve().parent


def files_hash(root: Path, files: list[Path] | None = None) -> str:
    """SHA-256 (16 hex digits) of the ``*.py`` files under ``root`` (or of ``files``):
    their paths relative to ``root`` and their bytes, in path order.

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp()); _ = (d / "a.py").write_text("x = 1\\n")
    >>> h = files_hash(d); _ = (d / "a.py").write_text("x = 1  # a comment\\n")
    >>> files_hash(d) != h
    True
    """
    root = Path(root)
    paths = sorted(files if files is not None else root.rglob("*.py"))
    h = hashlib.sha256()
    for p in paths:
        if "__pycache__" in p.parts:
            continue
        h.update(str(p.relative_to(root)).encode() + b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


@lru_cache(maxsize=None)
def source_hash(subpackage: str | None = None) -> str:
    """Hash of the source of tltcheck (or of one of its subpackages, e.g.
    ``"abstraction"``), computed once per process (the whole package: 105 files, 3 to 25 ms measured
    at load 14 on 2 cores, once the files are in the page cache)."""
    return files_hash(PACKAGE_DIR / subpackage if subpackage else PACKAGE_DIR)
