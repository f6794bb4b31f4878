"""The presets and campaign files guardian ships, found whether it runs from a checkout or a wheel.

A checkout has them in the repository's top-level ``config/``; a wheel carries the same tree as
package data, ``guardian/_config/`` (setup.py copies it there at build time), read through
``importlib.resources``. Files refer to each other by relative paths (``extends``, a campaign's
``preset``), which hold in both, since the tree is copied whole.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

SHIPPED = "_config"  # the folder inside the package
CHECKOUT = Path(__file__).resolve().parents[1] / "config"


def config_root() -> Path:
    """The folder of shipped presets: the wheel's package data, else the checkout's config/."""
    shipped = files("guardian") / SHIPPED
    # pip unpacks wheels into folders, so the package data is a real directory, which other
    # processes (the demo's simulator and daemon) can be handed by path.
    if isinstance(shipped, Path) and shipped.is_dir():
        return shipped
    return CHECKOUT


def shipped_file(name: str | Path) -> Path:
    """A file given by path if it exists there, else a shipped one by name.

    ``guardian``, ``guardian.toml``, ``config/guardian.toml``: the preset; ``campaigns/paper``,
    ``config/campaigns/efficacy/fast.toml``: campaign files (so the defaults that name
    ``config/...`` work outside a checkout). A name matching nothing is returned as given, for the
    reader to refuse with its "no such file".
    """
    path = Path(name)
    if path.exists() or path.is_absolute():
        return path
    parts = path.parts[1:] if path.parts[:1] == ("config",) else path.parts
    if not parts:
        return path
    relative = Path(*parts)
    root = config_root()
    for candidate in (relative, relative.with_name(relative.name + ".toml"),
                      Path("campaigns") / relative, Path("campaigns") / relative.with_name(relative.name + ".toml")):
        if (root / candidate).is_file():
            return root / candidate
    return path
