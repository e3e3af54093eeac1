"""The JSONL results store of batch runs (sweeps): one JSON object per line, each with its run
``key``, appended, flushed and fsynced as soon as the run finishes. A rerun resumes: the keys
already in the file are skipped; a last line without its newline, left by a killed run, is
ignored and overwritten by the next record."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

__all__ = ["scan", "load_results", "sweep_results", "JsonlAppender", "check_writable"]


def scan(path: Path) -> tuple[list[dict[str, Any]], int]:
    """The complete records of a JSONL file and the byte length they take (a last line
    without its newline, left by a killed run, is not counted)."""
    if not path.exists():
        return [], 0
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    records = []
    for n, line in enumerate(data[:end].splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            raise ValueError(f"results file {path} line {n} is not valid JSON") from None
        if not isinstance(rec, dict) or not isinstance(rec.get("key"), str):
            raise ValueError(f"results file {path} line {n} is not a sweep result (no 'key')")
        records.append(rec)
    return records, end


def load_results(path: str | Path) -> list[dict[str, Any]]:
    """The records of a sweep's JSONL file in file order, the last one per key (a truncated
    last line is ignored). Raises ValueError for a line that is not a sweep result."""
    records, _ = scan(Path(path))
    last = {rec["key"]: i for i, rec in enumerate(records)}
    return [rec for i, rec in enumerate(records) if last[rec["key"]] == i]


def sweep_results(sweep: Any, path: str | Path) -> list[dict[str, Any]]:
    """:func:`load_results` of ``path`` restricted to the runs of ``sweep`` (a results file may
    also hold runs of other grids)."""
    keys = {r.key for r in sweep.runs}
    return [r for r in load_results(path) if r["key"] in keys]


class JsonlAppender:
    """Appends one JSON line per record, flushed and fsynced at once; opens the file at the
    first record (dropping a partial last line left by a killed run)."""

    def __init__(self, path: Path, valid_bytes: int) -> None:
        self.path = path
        self.valid_bytes = valid_bytes
        self.fd: int | None = None

    def write(self, record: dict[str, Any]) -> None:
        data = (json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n").encode()
        if self.fd is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT, 0o644)
            os.ftruncate(self.fd, self.valid_bytes)
            os.lseek(self.fd, 0, os.SEEK_END)
        view = memoryview(data)
        while view:
            view = view[os.write(self.fd, view):]
        os.fsync(self.fd)

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def check_writable(path: Path) -> None:
    """Raise ValueError unless ``path`` is a file (or a new file) this process may write."""
    if path.is_dir():
        raise ValueError(f"results file {path} is a directory")
    folder = next((p for p in (path.parent, *path.parent.parents) if p.exists()), Path("."))
    if not os.access(path if path.exists() else folder, os.W_OK):
        raise ValueError(f"results file {path} is not writable")
