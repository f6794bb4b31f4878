"""A tune file: the preset tuned, its search space, the campaigns that score it, seeds and objective.

Every mistake is refused before anything runs, with the file, the dotted key and the reason
(:class:`guardian.config.ConfigError`): a search-space key the preset does not have, an empty
range, a range whose ends the preset itself refuses, a held-out seed that is a training seed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, model_validator

from guardian.config import ConfigError, Frozen, GuardianConfig, deep_merge, load_config, read_toml, validate
from sim.campaign import Campaign, load_campaign

Objective = Literal["weighted", "pareto"]


class DimensionSection(Frozen):
    """One searched key as written: a range (log-scaled on request, with an optional step) or choices."""

    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = Field(None, gt=0)
    choices: tuple[Any, ...] | None = None

    @model_validator(mode="after")
    def _range_or_choices(self) -> DimensionSection:
        if self.choices is not None:
            if self.low is not None or self.high is not None:
                raise ValueError("give either choices or low and high, not both")
            if not self.choices:
                raise ValueError("empty choices")
            return self
        if self.low is None or self.high is None:
            raise ValueError("needs low and high (or choices)")
        if not self.low < self.high:
            raise ValueError(f"empty range: low ({self.low}) must be below high ({self.high})")
        if self.log and self.low <= 0:
            raise ValueError(f"a log range needs low > 0 (got {self.low})")
        if self.log and self.step is not None:
            raise ValueError("a log range takes no step")
        return self


@dataclass(frozen=True)
class Dimension:
    """A searched key: ints when low, high (and step) are written as integers; floats; or choices."""

    kind: Literal["int", "float", "choice"]
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple[Any, ...] = ()

    def holds(self, value: Any) -> bool:
        """Whether ``value`` is a point of this dimension (the base preset's, to start the study from)."""
        if self.kind == "choice":
            return value in self.choices
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if self.kind == "int" and not float(value).is_integer():
            return False
        return self.low <= value <= self.high

    def ends(self) -> tuple[Any, ...]:
        """The values a trial could draw at the edges (each must be a valid preset value)."""
        if self.kind == "choice":
            return self.choices
        if self.kind == "int":
            return int(self.low), int(self.high)
        return self.low, self.high


class TuneSection(Frozen):
    name: str | None = None  # the study's name in the storage [default: the tune file's name]
    base: str  # the preset tuned, relative to the tune file; the best preset extends it
    campaigns: tuple[str, ...] = Field(min_length=1)  # campaign files that score a trial, relative to the tune file
    configuration: str = "preset"  # the campaigns' configuration ([campaign.presets]) that runs the tuned preset
    seed: int = Field(ge=0)  # the training seed: every trial runs these sets
    sets: int = Field(ge=1, le=1_000_000)
    held_out_seed: int = Field(ge=0)  # the best and the base presets are compared on it, never trained on
    held_out_sets: int = Field(ge=1, le=1_000_000)
    # weighted: escapable + undelivered_weight * undelivered + delivery_weight * delivery;
    # pareto: (escapable + undelivered_weight * undelivered, delivery), two objectives.
    objective: Objective = "weighted"
    # Weight on the median clear-path delivery time (s) of all campaigns pooled: what false alarms cost the task.
    delivery_weight: float = Field(0.05, ge=0)
    # Weight on each encounter that ended at the time limit, neither delivered nor captured: without
    # it a preset that parks the rover in a hideaway for good would score as well as one that escapes
    # and delivers, since the clear-path median counts delivered encounters only.
    undelivered_weight: float = Field(0.5, ge=0)
    sampler_seed: int | None = 0  # Optuna's TPE sampler; None: a fresh seed each run
    space: dict[str, dict[str, Any]] = Field(min_length=1)  # dotted preset key -> Dimension


@dataclass(frozen=True)
class TunePlan:
    """A checked tune file: everything a study needs."""

    source: str
    name: str
    base: Path
    base_config: GuardianConfig
    campaigns: tuple[Campaign, ...]  # as loaded on the training seed and sets, only the tuned configuration
    campaign_files: tuple[Path, ...]
    configuration: str
    seed: int
    sets: int
    held_out_seed: int
    held_out_sets: int
    objective: Objective
    delivery_weight: float
    undelivered_weight: float
    sampler_seed: int | None
    space: dict[str, Dimension]

    def base_point(self) -> dict[str, Any] | None:
        """The base preset's own values of the tuned keys, if each lies in the space; else None."""
        defaults = self.base_config.model_dump()
        point = {}
        for key, dimension in self.space.items():
            value = defaults
            for part in key.split("."):
                value = value[part]
            if not dimension.holds(value):
                return None
            point[key] = int(value) if dimension.kind == "int" else value
        return point

    def trial_campaigns(self, overrides: dict[str, Any]) -> list[Campaign]:
        """The training campaigns with the tuned configuration's preset changed by ``overrides``."""
        return [with_preset(c, self.configuration, self.configuration, overrides, self.source) for c in self.campaigns]

    def held_out_campaigns(self, overrides: dict[str, Any], tuned_name: str = "tuned") -> list[Campaign]:
        """Each campaign on the held-out seed, with the base preset and the tuned one side by side."""
        out = []
        for path in self.campaign_files:
            campaign = load_campaign(path, sets=self.held_out_sets, seed=self.held_out_seed)
            tuned = with_preset(campaign, self.configuration, tuned_name, overrides, self.source)
            out.append(replace(tuned, configurations=(self.configuration, tuned_name),
                               presets=campaign.presets + tuned.presets[-1:]))
        return out


def with_preset(campaign: Campaign, configuration: str, name: str, overrides: dict[str, Any],
                source: str) -> Campaign:
    """``campaign`` running only ``name``: its ``configuration`` preset with the dotted ``overrides`` applied."""
    presets = dict(campaign.presets)
    if configuration not in presets:
        raise ConfigError(source, "tune.configuration",
                          f"'{configuration}' is not a [campaign.presets] entry of {campaign.source}")
    merged = deep_merge(presets[configuration].model_dump(), nested(overrides))
    tuned = validate(GuardianConfig, merged, f"{source} (trial values {overrides})")
    others = tuple((n, g) for n, g in campaign.presets if n != name)
    return replace(campaign, configurations=(name,), presets=others + ((name, tuned),))


def nested(dotted: dict[str, Any]) -> dict[str, Any]:
    """{"a.b.c": 1} -> {"a": {"b": {"c": 1}}}."""
    out: dict[str, Any] = {}
    for key, value in dotted.items():
        *path, leaf = key.split(".")
        node = out
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def load_tune(path: str | Path) -> TunePlan:
    path = Path(path)
    source = str(path)
    data = read_toml(path)
    unknown = sorted(set(data) - {"tune"})
    if unknown:
        raise ConfigError(source, unknown[0], "unknown key (a tune file has one [tune] table)")
    section = validate(TuneSection, data.get("tune", {}), source, "tune")
    if section.held_out_seed == section.seed:
        raise ConfigError(source, "tune.held_out_seed", f"is the training seed ({section.seed}): the held-out "
                          "comparison must run on sets no trial was scored on")
    base = path.parent / section.base
    base_config, _ = load_config(base)
    space = {key: _dimension(key, spec, source) for key, spec in section.space.items()}
    defaults = base_config.model_dump()
    for key, dimension in space.items():
        _check_key(defaults, key, source)
        for value in dimension.ends():  # a range the preset refuses at an end would fail trials, not the file
            try:
                validate(GuardianConfig, deep_merge(defaults, nested({key: value})), source)
            except ConfigError as error:
                raise ConfigError(source, f"tune.space.{key}", f"the preset refuses {value!r}: {error.reason}") from None
    files = tuple(path.parent / name for name in section.campaigns)
    campaigns = tuple(
        with_preset(load_campaign(f, sets=section.sets, seed=section.seed), section.configuration,
                    section.configuration, {}, source)
        for f in files
    )
    return TunePlan(
        source=source, name=section.name or path.stem, base=base, base_config=base_config, campaigns=campaigns,
        campaign_files=files, configuration=section.configuration, seed=section.seed, sets=section.sets,
        held_out_seed=section.held_out_seed, held_out_sets=section.held_out_sets, objective=section.objective,
        delivery_weight=section.delivery_weight,
        undelivered_weight=section.undelivered_weight, sampler_seed=section.sampler_seed, space=space,
    )


def _dimension(key: str, spec: dict[str, Any], source: str) -> Dimension:
    section = validate(DimensionSection, spec, source, f"tune.space.{key}")
    if section.choices is not None:
        return Dimension("choice", choices=section.choices)
    # TOML tells 10 from 10.0: a range written in integers is searched in integers.
    integer = all(isinstance(spec.get(end), int) and not isinstance(spec.get(end), bool) for end in ("low", "high")) \
        and not isinstance(spec.get("step"), float)
    return Dimension("int" if integer else "float", section.low, section.high, section.log, section.step)


def _check_key(defaults: dict[str, Any], key: str, source: str) -> None:
    node: Any = defaults
    for depth, part in enumerate(key.split(".")):
        if not isinstance(node, dict) or part not in node:
            known = ", ".join(sorted(node)) if isinstance(node, dict) else "none: it is a value"
            where = ".".join(key.split(".")[:depth]) or "the preset"
            raise ConfigError(source, f"tune.space.{key}", f"unknown config key (keys of {where}: {known})")
        node = node[part]
    if isinstance(node, dict):
        raise ConfigError(source, f"tune.space.{key}", "is a table, not a value: name one of its keys")
