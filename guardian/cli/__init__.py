"""The ``guardian`` command line: a thin shell over the cores, one room per family of commands."""

from guardian.cli.root import main
from guardian.cli import campaigns, logs, onboard, simulator  # noqa: F401,E402  (each registers its commands)
from guardian.cli.logs import EXIT_SKIPPED

__all__ = ["EXIT_SKIPPED", "main"]
