"""The journal: ``DIR/journal.jsonl``, the append-only record of finished runs that makes a
killed sweep resumable (rerun the same command: the runs already in it are skipped)."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from quadmj.experiments.records import valid_record


class Journal:
    """``DIR/journal.jsonl``: one line ``{"key": ..., "record": {...}}`` per finished run.

    Lines are written whole and flushed after every run (a killed process loses nothing that
    returned) and fsynced at least every second; on opening, a line that does not parse (a write
    cut short) is dropped and the file rewritten without it, atomically.
    """

    SYNC_S = 1.0

    def __init__(self, path: Path):
        self.path = path
        self.records: dict[str, dict[str, Any]] = {}
        good: list[str] = []
        dirty = False
        if path.exists():
            raw = path.read_bytes()
            for line in raw.split(b"\n"):
                if not line.strip():
                    continue
                try:
                    item = json.loads(line)
                    key, rec = item["key"], item["record"]
                    if not isinstance(key, str) or not valid_record(rec):
                        raise ValueError
                except (ValueError, KeyError, TypeError):
                    dirty = True
                    continue
                self.records[key] = rec
                good.append(line.decode())
            if raw and not raw.endswith(b"\n"):
                dirty = True
        if dirty:
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text("".join(g + "\n" for g in good), encoding="utf-8")
            os.replace(tmp, path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(path, "a", encoding="utf-8")  # noqa: SIM115 (closed in close())
        self._synced = time.monotonic()

    def append(self, key: str, record: Mapping[str, Any]) -> None:
        self.records[key] = dict(record)
        self._fh.write(json.dumps({"key": key, "record": record}, allow_nan=True) + "\n")
        self._fh.flush()
        if time.monotonic() - self._synced > self.SYNC_S:
            os.fsync(self._fh.fileno())
            self._synced = time.monotonic()

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
