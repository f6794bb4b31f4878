"""Reading configuration files: TOML with ``extends`` chains, merged, validated into pydantic models.

A bad value is refused with the file, the dotted key and the reason (:class:`ConfigError`).
guardian/config.py and guardian/config_daemon.py define the models; this module knows nothing of
them but their common base, :class:`Frozen`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError


class Frozen(BaseModel):
    """Every configuration model: immutable, unknown keys refused, no NaN or infinity."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class ConfigError(ValueError):
    """A configuration file or value that cannot be used."""

    def __init__(self, source: str, key: str, reason: str):
        self.source, self.key, self.reason = source, key, reason
        super().__init__(f"{source}: {key}: {reason}")


def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML file as a dict, with ``extends`` chains merged (the child wins)."""
    path = Path(path)
    return _read_toml(path, seen=())


def _read_toml(path: Path, seen: tuple[Path, ...]) -> dict[str, Any]:
    resolved = path.resolve()
    if resolved in seen:
        raise ConfigError(str(path), "extends", "files extend each other in a loop")
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError(str(path), "<file>", "no such file") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(str(path), "<file>", f"not valid TOML: {error}") from None
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ConfigError(str(path), "extends", "must be a file name")
    base = _read_toml(path.parent / parent, seen + (resolved,))
    return deep_merge(base, data)


def deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def validate(model: type[BaseModel], data: dict[str, Any], source: str, prefix: str = "") -> Any:
    """``model.model_validate(data)``, turning the first failure into a :class:`ConfigError`."""
    try:
        return model.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        key = ".".join(str(part) for part in (prefix, *first["loc"]) if part != "")
        reason = first["msg"]
        if first["type"] == "extra_forbidden":
            reason = "unknown key"
        elif "input" in first and not isinstance(first["input"], dict):
            reason = f"{reason} (got {first['input']!r})"
        raise ConfigError(source, key or "<root>", reason) from None
