"""JSON-lines decision logs: one self-contained record per line, flushed as it is written.

A reader skips a last line cut short by a crash (and any other line that is
not a JSON object), reporting its line number, and returns everything else.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO


class DecisionLog:
    def __init__(self, handle: TextIO):
        self.handle = handle

    @classmethod
    def open(cls, path: str | Path) -> DecisionLog:
        return cls(open(path, "a", encoding="utf-8"))

    def write(self, record: dict[str, Any]) -> None:
        self.handle.write(json.dumps(record, separators=(",", ":"), allow_nan=False) + "\n")
        self.handle.flush()

    def close(self) -> None:
        self.handle.close()


@dataclass(frozen=True, slots=True)
class BadLine:
    line: int
    reason: str


def read_decisions(path: str | Path) -> tuple[list[dict[str, Any]], list[BadLine]]:
    records: list[dict[str, Any]] = []
    bad: list[BadLine] = []
    with open(path, encoding="utf-8", errors="replace") as handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as error:
                bad.append(BadLine(number, f"not JSON ({error.msg})"))
                continue
            if not isinstance(record, dict):
                bad.append(BadLine(number, "not a JSON object"))
                continue
            records.append(record)
    return records, bad
