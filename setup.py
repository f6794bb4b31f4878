"""Build hook: ship the repository's config/ (presets, campaign and tune files) inside the wheel.

config/ stays at the top of the repository, where the project's layout wants it; at build time
it is copied whole to guardian/_config/, where guardian.resources finds it with importlib.resources.
Everything else about the package is declared in pyproject.toml.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

CONFIG = Path(__file__).resolve().parent / "config"


class BuildWithConfig(build_py):
    def run(self):
        super().run()
        # An editable install reads config/ from the checkout itself (guardian.resources.CHECKOUT).
        if getattr(self, "editable_mode", False) or not CONFIG.is_dir():
            return
        target = Path(self.build_lib) / "guardian" / "_config"
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(CONFIG, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


setup(cmdclass={"build_py": BuildWithConfig})
