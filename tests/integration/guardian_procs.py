"""Start ``guardian run`` as a process for a test, and always stop it (SIGTERM, then SIGKILL)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from guardian.logs.decisions import read_decisions

REPO = Path(__file__).resolve().parents[2]


@contextmanager
def running_daemon(connect: str, log_dir: Path, *args: str):
    proc = subprocess.Popen(
        [sys.executable, "-m", "guardian.cli", "run", "--connect", connect, "--log-dir", str(log_dir), *args],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        proc.stderr.close()


def wait_for_records(log_dir: Path, predicate, timeout: float, proc: subprocess.Popen | None = None) -> list[dict]:
    """Poll the daemon's decision log until ``predicate(records)`` holds; the records then."""
    path = log_dir / "decisions.jsonl"
    deadline = time.monotonic() + timeout
    while True:
        records = read_decisions(path)[0] if path.exists() else []
        if predicate(records):
            return records
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"guardian exited with {proc.returncode}: {proc.stderr.read()}")
        if time.monotonic() > deadline:
            kinds = sorted({r.get("kind") for r in records})
            raise AssertionError(f"condition not met within {timeout} s; record kinds so far: {kinds}")
        time.sleep(0.1)


def kinds(records: list[dict], kind: str) -> list[dict]:
    return [r for r in records if r.get("kind") == kind]
