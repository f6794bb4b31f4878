"""The wheel is the package: built from the sources, installed into a fresh venv, run outside the checkout."""

import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUILD_TIMEOUT_S = 300  # an isolated build fetches setuptools from the package index
RUN_TIMEOUT_S = 240


def test_a_built_wheel_installed_in_a_fresh_venv_runs_the_demo_from_an_empty_folder(tmp_path):
    sources = tmp_path / "src"  # a copy: building writes build/ and *.egg-info beside the sources
    sources.mkdir()
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md"):
        shutil.copy(ROOT / name, sources / name)
    for folder in ("guardian", "sim", "config"):
        shutil.copytree(ROOT / folder, sources / folder, ignore=shutil.ignore_patterns("__pycache__"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--disable-pip-version-check",
                    "-w", str(tmp_path / "dist"), str(sources)], check=True, timeout=BUILD_TIMEOUT_S)
    (wheel,) = (tmp_path / "dist").glob("rover_guardian-*.whl")

    # The venv sees this interpreter's packages (the dependencies, not downloaded again), but its own
    # site-packages, where the wheel goes, come first: guardian is imported from the wheel.
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=True)  # no pip of its own: this one installs into it (--python)
    bin_dir = env_dir / "bin"
    clean = {key: value for key, value in os.environ.items() if key not in ("PYTHONPATH", "PYTHONHOME")}
    subprocess.run([sys.executable, "-m", "pip", "--python", bin_dir / "python", "install", "--quiet", "--no-deps",
                    "--no-index", "--disable-pip-version-check", str(wheel)], check=True, env=clean,
                   timeout=RUN_TIMEOUT_S)

    empty = tmp_path / "elsewhere"
    empty.mkdir()
    where = subprocess.run(
        [bin_dir / "python", "-c", "import guardian, guardian.resources as r; "
         "print(guardian.__file__); print(r.config_root()); print(r.shipped_file('guardian'))"],
        cwd=empty, env=clean, capture_output=True, text=True, check=True, timeout=RUN_TIMEOUT_S,
    ).stdout.split()
    assert all(line.startswith(str(env_dir)) for line in where), where  # the wheel's, not the checkout's
    assert where[1].endswith("guardian/_config") and where[2].endswith("_config/guardian.toml")

    demo = subprocess.run([bin_dir / "guardian", "demo", "--speed", "50"], cwd=empty, env=clean,
                          capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert demo.returncode == 0, demo.stdout + demo.stderr
    assert "outcome" in demo.stdout and (empty / "runs/demo/decisions.jsonl").exists()
