"""Typed, frozen configuration loaded from TOML.

Every parameter the paper names keeps its name in a comment. A bad value is
refused at load time with the file, the dotted key and the reason
(:class:`ConfigError`). A file may ``extends = "other.toml"`` (relative to
itself) and override only what differs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

# The file-reading half lives in guardian/config_files.py; its names are part of this module's interface.
from guardian.config_files import ConfigError, Frozen, deep_merge, read_toml, validate  # noqa: F401
# The daemon's sections live in guardian/config_daemon.py; their names are part of this module's interface.
from guardian.config_daemon import (  # noqa: F401
    BeliefsConfig, CommandConfig, DaemonConfig, LatLon, LinkConfig, Px4CommandConfig, SafetyConfig, SigningConfig,
    StreamsConfig)
from guardian.events import Behaviour


class WindowConfig(Frozen):
    """How a slope factor samples its signal and fits a slope (paper eq. 5, and the slopes inside eq. 8 and 10)."""

    samples: int = Field(5, ge=2, le=1000)  # five consecutive samples in the paper
    period_s: float = Field(1.0, gt=0)  # one sample per second in the paper
    window: Literal["sliding", "block"] = "sliding"  # block = non-overlapping, as the authors' code
    # "ols": least-squares slope against time (what the authors' code computed);
    # "as-printed": eq. 5 exactly, dividing by the spread of the values instead of the times.
    slope: Literal["ols", "as-printed"] = "ols"
    # "seconds": t_i in seconds; "sample_index": t_i = 1..n as the paper's mu_t = 3 implies.
    time_axis: Literal["seconds", "sample_index"] = "seconds"


class SlopeFactorConfig(WindowConfig):
    enabled: bool = True
    weight: float = Field(25.0, ge=0)  # w_i in eq. 1 (0.25 printed; 25 in the authors' code)
    beta: float = Field(1.0, ge=0)  # normalising coefficient
    # The authors' windows saw the reading jump from 0 (no reading yet) to its first value.
    startup_jump: bool = False
    # With startup_jump: how many zero samples precede the first reading in its window (0: the reading
    # opens the window); None: samples - 1, so the first reading closes a window of zeros.
    startup_zeros: int | None = Field(None, ge=0)

    @model_validator(mode="after")
    def _zeros_fit_the_window(self) -> SlopeFactorConfig:
        if self.startup_zeros is not None and self.startup_zeros >= self.samples:
            raise ValueError(f"startup_zeros ({self.startup_zeros}) must leave the first reading a slot "
                             f"of the window's {self.samples}")
        return self


class DistanceFactorConfig(SlopeFactorConfig):
    beta: float = Field(1 / 14, ge=0)  # beta_d = 1/14, on s(t) = 100 / d(t)


class SoundFactorConfig(SlopeFactorConfig):
    beta: float = Field(1 / 8, ge=0)  # beta_p = 1/8, on p(t) = 60 / d(t)


class ApproachSpeedConfig(SlopeFactorConfig):
    beta: float = Field(0.25, ge=0)  # beta_v = 1/4
    period_s: float = Field(2.0, gt=0)  # v(t) from distance samples 2 s apart
    # "receding": v = (d(t2) - d(t1)) / period as the paper prints it (positive while the threat draws away);
    # "closing": v = (d(t1) - d(t2)) / period, positive while it draws near.
    speed_sign: Literal["receding", "closing"] = "receding"
    # What the distance change is divided by to make v; None: period_s, the samples' true spacing. The authors'
    # code divided by 2 s (the printed eq. 9) whatever the spacing its loop sampled at (config/paper-2017.toml).
    speed_divisor_s: float | None = Field(None, gt=0)


class BatteryFactorConfig(Frozen):
    enabled: bool = True
    weight: float = Field(25.0, ge=0)  # w_b
    beta: float = Field(0.01, ge=0)  # beta_b = 1/100, applied to b(t) = 100 - remaining %


class ClosingFactorConfig(Frozen):
    """r_c, not in the paper: how soon the tracked threat could reach the rover (guardian/risk/prediction.py).

    Off by default, so the paper's presets keep the paper's four factors.
    r_c = beta * max(0, 1 - T / horizon_s), T the predicted time to capture
    (``intercept``) or the time to closest approach when the predicted miss
    distance is within capture_radius_m (``cpa``). Needs a velocity, so tracking.
    """

    enabled: bool = False
    weight: float = Field(25.0, ge=0)
    beta: float = Field(1.0, ge=0)
    model: Literal["intercept", "cpa"] = "intercept"
    horizon_s: float = Field(10.0, gt=0)
    capture_radius_m: float = Field(0.5, ge=0)  # the paper's d_capture is 0.15 m; a margin for error
    horizontal: bool = True  # judged in the north-east plane, as the paper's capture (logs)
    # intercept only: the threat's speed is max(its track's, this). A hovering drone's track says
    # nothing of how fast it can go once it moves; 0 takes the track's speed as it is.
    min_threat_speed_mps: float = Field(0.0, ge=0)
    # ... but only for a threat at least this high above the rover: a drone standing on the ground
    # (landed, having given up) is not coming for it until it takes off, and then its track shows it.
    airborne_height_m: float = Field(0.5, ge=0)
    # ... nor for one whose track flies away from the rover faster than this (a drone that gave up
    # and flies home): its own speed and course say enough.
    receding_mps: float = Field(0.2, ge=0)
    # intercept only: "current" judges the rover on its own velocity; "still" asks how soon the
    # threat could be where the rover is now. A fleeing rover outruns its threat, so on its own
    # velocity the risk would vanish the moment it flees and return the moment it stops fleeing.
    rover_motion: Literal["current", "still"] = "current"


class RiskConfig(Frozen):
    distance: DistanceFactorConfig = DistanceFactorConfig()  # r_d
    sound: SoundFactorConfig = SoundFactorConfig()  # r_p
    approach_speed: ApproachSpeedConfig = ApproachSpeedConfig()  # r_v
    battery: BatteryFactorConfig = BatteryFactorConfig()  # r_b
    closing: ClosingFactorConfig = ClosingFactorConfig()  # r_c, from tracks; not in the paper
    threat_timeout_s: float = Field(5.0, gt=0)  # a threat unseen this long stops counting
    # Threats kept at once, the nearest to the rover first, with tracking on or off: a flood of forged
    # reports (10,000 ADS-B addresses) then costs no more memory, nor time per decision, than this many.
    max_threats: int = Field(32, ge=1, le=10_000)
    # Tracking off: a report further from its threat's last one than the threat could have flown at this
    # speed (plus 3 sigma of its source) is kept as a separate threat, so a forged far report never moves
    # a near one away. (Tracking on, the Kalman gate decides.)
    max_threat_speed_mps: float = Field(50.0, gt=0)


PAPER_THRESHOLD_NAMES = {"flee": "gamma_flee", "protean": "gamma_prot", "refuge": "gamma_ref"}


class Thresholds(Frozen):
    flee: float | None = 20.0  # gamma_flee (0.2 printed, 20 on the authors' x100 scale)
    protean: float | None = 30.0  # gamma_prot
    refuge: float | None = 40.0  # gamma_ref
    thanatosis: float | None = None
    autotomy: float | None = None
    evade: float | None = None  # not in the paper: guardian/evasion's predictive escape

    def of(self, behaviour: Behaviour) -> float | None:
        return getattr(self, behaviour.value)

    @model_validator(mode="after")
    def _paper_order(self) -> Thresholds:
        # The paper requires gamma_flee <= gamma_prot <= gamma_ref.
        chain = [(paper_name, getattr(self, name)) for name, paper_name in PAPER_THRESHOLD_NAMES.items()]
        present = [(n, v) for n, v in chain if v is not None]
        for (lo_name, lo), (hi_name, hi) in zip(present, present[1:]):
            if lo > hi:
                raise ValueError(f"{lo_name} ({lo}) must not exceed {hi_name} ({hi})")
        return self


#: The paper's configurations (section 5.1): A = flee, protean, refuge; B = flee; C = none.
CONFIGURATIONS: dict[str, tuple[Behaviour, ...]] = {
    "A": (Behaviour.FLEE, Behaviour.PROTEAN, Behaviour.REFUGE),
    "B": (Behaviour.FLEE,),
    "C": (),
}


#: A campaign configuration that keeps the preset's own trigger.enabled (thanatosis, autotomy, ...).
PRESET_CONFIGURATION = "preset"


class DwellBackoffConfig(Frozen):
    """Against chattering: a response left and re-entered over and over at the edge of its threshold.

    A response entered again within ``window_s`` of the rover leaving it must run ``factor`` times
    the dwell it had to run the time before, up to ``max_dwell_s``; entered after a quiet
    ``window_s``, it starts again at ``min_dwell_s``. The retry backoff of networking (RFC 6298
    section 5.5 doubles its timer on every loss) put to a state machine: each re-entry says that
    leaving was premature. ``factor`` 1 is off (the paper's fixed dwell).
    """

    factor: float = Field(1.0, ge=1.0)
    window_s: float = Field(30.0, gt=0)
    max_dwell_s: float = Field(60.0, gt=0)


class TriggerConfig(Frozen):
    enabled: tuple[Behaviour, ...] = CONFIGURATIONS["A"]
    thresholds: Thresholds = Thresholds()
    # Time a behaviour runs before risk may change it (the paper re-evaluates "after some time").
    min_dwell_s: float = Field(0.0, ge=0)
    # De-escalate only once risk is this far below the threshold that raised it.
    hysteresis: float = Field(0.0, ge=0)
    dwell_backoff: DwellBackoffConfig = DwellBackoffConfig()

    @field_validator("enabled")
    @classmethod
    def _responses_only(cls, enabled: tuple[Behaviour, ...]) -> tuple[Behaviour, ...]:
        if Behaviour.GOAL in enabled:
            raise ValueError("'goal' is the task, not a response; list responses only")
        if len(set(enabled)) != len(enabled):
            raise ValueError("a behaviour is listed twice")
        return enabled

    @model_validator(mode="after")
    def _enabled_have_thresholds(self) -> TriggerConfig:
        for behaviour in self.enabled:
            if self.thresholds.of(behaviour) is None:
                raise ValueError(f"behaviour '{behaviour}' is enabled but thresholds.{behaviour} is not set")
        backoff = self.dwell_backoff
        if backoff.factor > 1.0 and self.min_dwell_s <= 0.0:
            raise ValueError("dwell_backoff.factor multiplies min_dwell_s, which is 0: set min_dwell_s > 0")
        if backoff.factor > 1.0 and backoff.max_dwell_s < self.min_dwell_s:
            raise ValueError(f"dwell_backoff.max_dwell_s ({backoff.max_dwell_s:g} s) is below min_dwell_s "
                             f"({self.min_dwell_s:g} s)")
        return self


class ProteanConfig(Frozen):
    """Protean flight: sub-goals on randomized headings that avoid the pursuer (Araiza-Illan 2012)."""

    step_m: float = Field(2.0, gt=0)  # distance to each sub-goal
    max_deviation_deg: float = Field(90.0, ge=0, le=180)  # random spread around the goal bearing
    avoid_cone_deg: float = Field(45.0, ge=0, lt=180)  # never head within this of the pursuer
    replan_s: float = Field(3.0, gt=0)  # a fresh sub-goal at least this often
    arrive_m: float = Field(0.3, gt=0)
    # The authors' code doubled the escape speed each time proteanism was re-triggered (up to
    # 2^15 x): a defect, kept only to explain their logs; off in every shipped preset.
    speed_doubling: bool = False
    max_doublings: int = Field(15, ge=0, le=30)


class EvadeConfig(Frozen):
    """The predictive escape, behaviour ``evade`` (guardian/evasion; not in the paper).

    The rover model is the simulator's (sim/vehicles.py step_rover): it turns in place until
    within heading_tolerance_rad of its target's bearing, then drives straight.
    """

    speed_mps: float | None = Field(None, gt=0)  # escape speed; None: behaviours.max_speed_mps
    turn_rate_radps: float = Field(1.0, gt=0)  # the rover's turn rate in place (omega)
    heading_tolerance_rad: float = Field(0.1, ge=0, lt=math.pi)  # it drives once this close to the bearing
    # Assumed top speed of a threat: the models use max(observed speed, this), since a hovering
    # drone's track says nothing about how fast it can go.
    threat_speed_mps: float = Field(1.0, gt=0)
    # None: a threat turns instantly (a multirotor); else it needs |angle| / rate to turn its velocity.
    threat_turn_rate_radps: float | None = Field(None, gt=0)
    race_margin_s: float = Field(1.0, ge=0)  # the rover must arrive this much earlier than any threat
    # A race already being run (to the goal or a hideaway) is kept while the lead stays above
    # race_margin_s minus this (beyond the margin: a race predicted lost by a little is still run,
    # the models being cautious): a lead wobbling about the margin must not flip the rover between
    # the goal and a heading every decision.
    race_hysteresis_s: float = Field(0.5, ge=0)
    race_sample_m: float = Field(0.5, gt=0)  # spacing of the points the race is judged at along a path
    capture_radius_m: float = Field(0.5, ge=0)  # a threat this close to a point has reached it (race test)
    safe_separation_m: float = Field(2.0, gt=0)  # a heading whose predicted separation falls below is unsafe
    headings: int = Field(72, ge=36, le=3600)  # candidate headings, evenly spaced (72: every 5 degrees)
    horizon_s: float = Field(8.0, gt=0)  # how far ahead each heading is rolled out
    step_s: float = Field(0.25, gt=0)  # time step of the rollout
    leg_m: float = Field(20.0, gt=0)  # the GoTo target lies this far along the chosen heading
    replan_s: float = Field(1.0, ge=0)  # a choice is held this long unless it becomes unsafe
    # A held choice is re-checked this often, not at every own-state message: a check costs as much
    # as a whole rollout (numpy's per-call overhead), and at 2 m/s 0.5 s is 1 m of road.
    check_s: float = Field(0.5, ge=0)
    switch_margin_m: float = Field(0.5, ge=0)  # hysteresis: a new heading must be this much safer
    refuge_radius_m: float = Field(1.0, gt=0)  # within this of a hideaway the rover is inside it
    refuge_stay_m: float = Field(15.0, ge=0)  # inside a hideaway, stay while any threat is this close
    # Whether the hideaways (rally points) shelter the rover: a threat cannot reach it inside. Where
    # they do not (the paper's world, where a drone catches a rover parked in its hideaway), evade
    # never drives to one: only the goal and the heading bands.
    refuges_shelter: bool = True

    @model_validator(mode="after")
    def _step_within_horizon(self) -> EvadeConfig:
        if self.step_s > self.horizon_s:
            raise ValueError(f"step_s ({self.step_s}) must not exceed horizon_s ({self.horizon_s})")
        return self


class BehaviourConfig(Frozen):
    cruise_speed_mps: float = Field(0.5, gt=0)  # v, the rover's task speed
    escape_speed_factor: float = Field(2.0, gt=0)  # responses run at 2v
    max_speed_mps: float = Field(2.0, gt=0)  # the fastest the rover may be asked for (GUIDED)
    protean: ProteanConfig = ProteanConfig()
    autotomy_allowed: bool = True  # may the guardian release the parcel at all
    # "nearest": the paper's refuge (the nearest hideaway, wherever the pursuer is).
    # "reachable": only a hideaway the rover is nearer to than the pursuer, not behind it;
    # the paper saw refuge-seeking lead rovers towards the drone.
    refuge_choice: Literal["nearest", "reachable"] = "nearest"
    evade: EvadeConfig = EvadeConfig()  # the predictive escape (guardian/evasion), behaviour "evade"

    @field_validator("evade")
    @classmethod
    def _evade_within_max_speed(cls, evade: EvadeConfig, info: ValidationInfo) -> EvadeConfig:
        max_speed = info.data.get("max_speed_mps")  # absent when max_speed_mps itself was refused
        if evade.speed_mps is not None and max_speed is not None and evade.speed_mps > max_speed:
            raise ValueError(f"speed_mps ({evade.speed_mps}) must not exceed behaviours.max_speed_mps ({max_speed})")
        return evade

    @property
    def escape_speed_mps(self) -> float:
        """The speed of flee, protean, refuge and autotomy: the paper's 2v."""
        return self.cruise_speed_mps * self.escape_speed_factor

    @property
    def evade_speed_mps(self) -> float:
        return self.max_speed_mps if self.evade.speed_mps is None else self.evade.speed_mps


#: Assumed 1-sigma position noise per source (m); a message stating its accuracy overrides it.
DEFAULT_MEASUREMENT_SIGMA_M: dict[str, float] = {
    "mavlink": 1.5,  # GLOBAL_POSITION_INT of a GNSS-fused autopilot
    "adsb": 15.0,  # ADS-B position (NACp 8-9 is better than 93 m / 30 m at 95 %)
    "remote_id": 5.0,  # Remote ID without a stated accuracy
    "obstacle": 0.5,  # a short-range obstacle sensor (OBSTACLE_DISTANCE_3D)
    "sim": 0.5,  # the simulator's drone readings
}


class AdaptiveNoiseConfig(Frozen):
    """sigma_a scaled by the innovations: by (fading NIS average / nis_threshold), within [1, max_scale].

    Defaults from bench/tracking.py's sweep (guardian/tracking/motion.py says why this scheme).
    """

    fading: float = Field(0.5, ge=0, lt=1)  # weight of the past in the NIS average
    nis_threshold: float = Field(1.5, gt=0)  # NIS average at which the scaling starts (3 dof: mean 3)
    max_scale: float = Field(2.5, ge=1)  # sigma_a is scaled by at most this


class ImmConfig(Frozen):
    """The two-mode IMM alternative (a quiet and a manoeuvring constant-velocity filter)."""

    quiet_sigma_mps2: float = Field(0.3, gt=0)  # sigma_a of the constant-velocity mode
    manoeuvre_sigma_mps2: float = Field(2.0, gt=0)  # sigma_a of the manoeuvring mode
    quiet_stay_probability: float = Field(0.95, gt=0, lt=1)  # per step, of flying on steadily
    manoeuvre_stay_probability: float = Field(0.97, gt=0, lt=1)  # per step, of manoeuvring on (a turn lasts seconds)


class TrackingConfig(Frozen):
    """Kalman-filtered threat tracks (guardian/tracking). Off by default: the paper read exact positions."""

    enabled: bool = False
    acceleration_sigma_mps2: float = Field(1.0, gt=0)  # sigma_a: Q_discrete_white_noise var = sigma_a^2
    # Drones manoeuvre gently in height (2D + altitude); None: as horizontal.
    vertical_acceleration_sigma_mps2: float | None = Field(0.1, gt=0)
    manoeuvre: Literal["adaptive", "imm", "none"] = "adaptive"
    adaptive: AdaptiveNoiseConfig = AdaptiveNoiseConfig()
    imm: ImmConfig = ImmConfig()
    # Per source name (ThreatPosition.source / ThreatDetection.source); keys given are merged over the defaults.
    measurement_sigma_m: dict[str, float] = Field(default_factory=lambda: dict(DEFAULT_MEASUREMENT_SIGMA_M))
    default_sigma_m: float = Field(1.0, gt=0)  # for a source not listed
    initial_velocity_sigma_mps: float = Field(5.0, gt=0)  # velocity unknown at a track's first detection
    confirm_m: int = Field(3, ge=1)  # M-of-N: a track is confirmed after M hits ...
    confirm_n: int = Field(5, ge=1)  # ... within its first N chances
    # An anonymous track not confirmed within this long is dropped: a backstop for the silent
    # scans an obstacle sensor never reports, until its scan period is learnt (guardian/tracking/tracker.py).
    tentative_max_age_s: float = Field(1.5, gt=0)
    deletion_time_s: float = Field(5.0, gt=0)  # deleted after this long with no update
    max_position_sigma_m: float = Field(25.0, gt=0)  # ... or when the position is this uncertain
    gate_chi2: float = Field(16.27, gt=0)  # squared Mahalanobis gate: chi-square, 3 dof, P = 0.999
    # A confirmed track on the ground (at most still_max_height_m above home) whose velocity is not
    # significantly different from zero (v' P_v^-1 v below this chi-square, 3 dof; 7.81 is P = 0.95)
    # reports zero velocity, so a landed drone read through noise does not look like one on the move.
    # Airborne tracks keep their velocity: the test would hide the first second of a chase. None:
    # every track's filter velocity as it is.
    still_chi2: float | None = Field(None, gt=0)
    still_max_height_m: float = Field(0.5, ge=0)  # as risk.closing.airborne_height_m's default
    max_range_m: float = Field(10_000.0, gt=0)  # a position further from home is refused as absurd

    @field_validator("measurement_sigma_m", mode="before")
    @classmethod
    def _merge_defaults(cls, given: Any) -> Any:
        return {**DEFAULT_MEASUREMENT_SIGMA_M, **given} if isinstance(given, dict) else given

    @field_validator("measurement_sigma_m")
    @classmethod
    def _positive_sigmas(cls, sigmas: dict[str, float]) -> dict[str, float]:
        for source, sigma in sigmas.items():
            if not (sigma > 0 and math.isfinite(sigma)):
                raise ValueError(f"sigma of source '{source}' must be a positive finite number (got {sigma})")
        return sigmas

    @model_validator(mode="after")
    def _m_of_n(self) -> TrackingConfig:
        if self.confirm_m > self.confirm_n:
            raise ValueError(f"confirm_m ({self.confirm_m}) must not exceed confirm_n ({self.confirm_n})")
        return self

    def sigma_for(self, source: str) -> float:
        return self.measurement_sigma_m.get(source, self.default_sigma_m)


class GuardianConfig(Frozen):
    risk: RiskConfig = RiskConfig()
    trigger: TriggerConfig = TriggerConfig()
    behaviours: BehaviourConfig = BehaviourConfig()
    tracking: TrackingConfig = TrackingConfig()
    daemon: DaemonConfig = DaemonConfig()

    def advisory(self) -> GuardianConfig:
        """This configuration with daemon.commands.advisory on: guardian decides but never commands."""
        daemon = self.daemon
        commands = daemon.commands.model_copy(update={"advisory": True})
        return self.model_copy(update={"daemon": daemon.model_copy(update={"commands": commands})})

    def with_configuration(self, name: str) -> GuardianConfig:
        """The trigger restricted to the paper's configuration A, B or C; PRESET keeps the preset's own."""
        if name == PRESET_CONFIGURATION:
            return self
        if name not in CONFIGURATIONS:
            raise ConfigError("<configuration>", "configuration",
                              f"unknown '{name}', expected one of {sorted(CONFIGURATIONS)} or '{PRESET_CONFIGURATION}'")
        trigger = self.trigger.model_copy(update={"enabled": CONFIGURATIONS[name]})
        return self.model_copy(update={"trigger": TriggerConfig.model_validate(trigger.model_dump())})


# ------------------------------------------------------------------ loading

GUARDIAN_SECTIONS = frozenset(GuardianConfig.model_fields)


def split_sections(data: dict[str, Any], source: str, allowed_extra: frozenset[str]) -> tuple[dict, dict]:
    """Separate the guardian's sections from the others a preset may carry (e.g. ``world``)."""
    ours, extra = {}, {}
    for key, value in data.items():
        if key in GUARDIAN_SECTIONS:
            ours[key] = value
        elif key in allowed_extra:
            extra[key] = value
        else:
            raise ConfigError(source, key, "unknown key")
    return ours, extra


def load_config(path: str | Path, allowed_extra: frozenset[str] = frozenset({"world"})) -> tuple[GuardianConfig, dict]:
    """Load a preset: the guardian's configuration, plus the raw extra sections it carries."""
    source = str(path)
    ours, extra = split_sections(read_toml(path), source, allowed_extra)
    return validate(GuardianConfig, ours, source), extra
