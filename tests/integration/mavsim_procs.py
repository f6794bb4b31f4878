"""Start ``guardian sim`` as a process for a test, and always stop it.

The sim is run as ``python -m guardian.cli sim`` from this checkout (not the
installed console script), on loopback, with port 0 so the system picks free
ports; the sim prints the ports it got on stderr and then ``ready``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from guardian.demo import DemoError, sim_endpoints  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 15.0


@dataclass
class SimProcess:
    proc: subprocess.Popen
    endpoints: list[str]
    stderr_lines: list[str] = field(default_factory=list)

    def port(self, kind: str) -> int:
        for name in self.endpoints:
            if name.startswith(kind + ":"):
                return int(name.rsplit(":", 1)[1])
        raise AssertionError(f"no {kind} endpoint in {self.endpoints}")

    def wait_stdout(self, timeout: float) -> str:
        """Wait for the process to exit by itself; its stdout."""
        self.proc.wait(timeout=timeout)
        return self.proc.stdout.read()


@contextmanager
def running_sim(*args: str, start_timeout: float = START_TIMEOUT_S):
    proc = subprocess.Popen(
        [sys.executable, "-m", "guardian.cli", "sim", *args],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    sim = SimProcess(proc, [])
    try:
        try:
            sim.endpoints = sim_endpoints(proc, sim.stderr_lines.append, start_timeout)
        except DemoError as error:
            raise AssertionError(f"{error}: {''.join(sim.stderr_lines)}") from None
        yield sim
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None and not stream.closed:
                try:
                    stream.close()
                except OSError:
                    pass


def write_scenario(path: Path, drone=(150.0, 150.0), goal=(4.0, 3.0), refuge=(-5.0, 2.0)) -> Path:
    path.write_text(f"drone = [{drone[0]}, {drone[1]}]\ngoal = [{goal[0]}, {goal[1]}]\nrefuge = [{refuge[0]}, {refuge[1]}]\n")
    return path
