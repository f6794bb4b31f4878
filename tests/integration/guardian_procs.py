"""Start ``guardian run`` as a process for a test, and always stop it (SIGTERM, then SIGKILL).

Its log (stderr) is read as it comes: ``link_endpoint`` finds there the port a
link asked for as port 0 really got, so no test probes for a free port.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from guardian.demo import DemoError, daemon_endpoint
from guardian.logs.decisions import read_decisions

REPO = Path(__file__).resolve().parents[2]


@contextmanager
def running_daemon(connect: str, log_dir: Path, *args: str):
    proc = subprocess.Popen(
        [sys.executable, "-m", "guardian.cli", "run", "--connect", connect, "--log-dir", str(log_dir), *args],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    proc.log_lines = []  # stderr, line by line, as it comes
    reader = threading.Thread(target=lambda: proc.log_lines.extend(iter(proc.stderr.readline, "")), daemon=True)
    reader.start()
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
        reader.join(5)
        proc.stderr.close()


def link_endpoint(proc: subprocess.Popen, role: str, timeout: float = 15.0) -> str:
    """The endpoint the daemon's ``role`` link is on, as it logged it (a listener's real port)."""
    try:
        return daemon_endpoint(proc.log_lines, role, proc, timeout)
    except DemoError as error:
        raise AssertionError(f"{error}: {''.join(proc.log_lines)}") from None


def wait_for_records(log_dir: Path, predicate, timeout: float, proc: subprocess.Popen | None = None) -> list[dict]:
    """Poll the daemon's decision log until ``predicate(records)`` holds; the records then."""
    path = log_dir / "decisions.jsonl"
    deadline = time.monotonic() + timeout
    while True:
        records = read_decisions(path)[0] if path.exists() else []
        if predicate(records):
            return records
        if proc is not None and proc.poll() is not None:
            time.sleep(0.2)  # the rest of its log
            raise AssertionError(f"guardian exited with {proc.returncode}: {''.join(getattr(proc, 'log_lines', []))}")
        if time.monotonic() > deadline:
            kinds = sorted({r.get("kind") for r in records})
            raise AssertionError(f"condition not met within {timeout} s; record kinds so far: {kinds}")
        time.sleep(0.1)


def kinds(records: list[dict], kind: str) -> list[dict]:
    return [r for r in records if r.get("kind") == kind]
