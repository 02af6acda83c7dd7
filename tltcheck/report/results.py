"""Reading result files (``results.jsonl`` of comparisons and campaigns) for the reports.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = (d / "results.jsonl").write_text('{"index": 0, "status": "ok", "runs": []}\\n')
>>> [r["_kind"] for r in load_results([d])]
['compare']
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

from ..errors import ScenarioError
from ..harness.runner import superseded

__all__ = ["load_results"]


def load_results(paths: Iterable[str | Path]) -> list[dict]:
    """Records of the given result files (a ``results.jsonl`` or a directory holding one).

    Each record gets ``_source`` (the file) and ``_kind`` (``compare`` or
    ``campaign``). A torn last line (a run killed while writing) is ignored.

    Raises
    ------
    ScenarioError
        naming the file, when it is missing or a line is not a result record.
    """
    out: list[dict] = []
    seen_files: set[Path] = set()
    for p in paths:
        path = Path(p)
        if path.is_dir():
            path = path / "results.jsonl"
        if not path.exists():
            raise ScenarioError(f"{path}: no such results file")
        if path.resolve() in seen_files:  # the same file named twice is read once
            continue
        seen_files.add(path.resolve())
        seen_index: dict = {}
        try:
            lines = path.read_bytes().split(b"\n")
        except OSError as exc:
            raise ScenarioError(f"{path}: cannot read file: {exc.strerror or exc}") from None
        complete = lines[:-1]  # the part after the last newline is empty or torn
        if not any(line.strip() for line in complete):
            raise ScenarioError(f"{path}: no result records (the file is empty"
                                + (", or holds only an unfinished line)" if lines[-1].strip() else ")"))
        for n, line in enumerate(complete, 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except (ValueError, RecursionError):
                raise ScenarioError(f"{path}: line {n}: not valid JSON") from None
            if not isinstance(rec, dict) or "index" not in rec or "status" not in rec:
                raise ScenarioError(f"{path}: line {n}: field 'index'/'status': not a result record")
            key = json.dumps(rec["index"])
            if key in seen_index:
                # written twice (two runs at once, before the lock): counted once, the first record,
                # unless that one was an error caused by the environment, which a resume runs again
                if not superseded(seen_index[key]):
                    continue
                out.remove(seen_index[key])
            seen_index[key] = rec
            rec["_source"] = str(path)
            rec["_line"] = n
            rec["_kind"] = "compare" if "runs" in rec or "system_kind" in rec else "campaign"
            out.append(rec)
    return out


