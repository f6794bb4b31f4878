"""``python -m guardian.cli``: the same as the ``guardian`` command."""

from guardian.cli import main

main()
