"""The world's parameters, with the paper's names in comments (docs/paper-model.md, "Case-study world")."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class Range(Frozen):
    """A closed interval a scenario value is drawn from uniformly; min == max fixes it."""

    min: float = Field(ge=0)
    max: float = Field(ge=0)

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if self.min > self.max:
            raise ValueError(f"min ({self.min}) exceeds max ({self.max})")
        return self


class RoverConfig(Frozen):
    cruise_speed_mps: float = Field(0.5, gt=0)  # v, the mission (AUTO) speed
    max_speed_mps: float = Field(2.0, gt=0)  # the fastest GUIDED may ask for
    turn_rate_radps: float = Field(1.0, gt=0)  # omega, turning in place
    heading_tolerance_rad: float = Field(0.1, gt=0)  # turn in place until within this, then drive
    goal_radius_m: float = Field(0.2, gt=0)  # delivery goal reached within this
    arrive_radius_m: float = Field(0.2, gt=0)  # a GUIDED target counts as reached within this
    # The drive system comes up this late: a time, or a range drawn once per initial set.
    start_delay_s: Annotated[float, Field(ge=0)] | Range = 0.0


class AmbushConfig(Frozen):
    """The drone waits, hovering, near the delivery goal and pursues once the rover comes near."""

    goal_distance_m: Range = Range(min=2.0, max=6.0)  # where it waits: this far from the goal, any bearing
    trigger_radius_m: float = Field(10.0, gt=0)  # pursues once the rover is within this (horizontally)


class DroneConfig(Frozen):
    speed_mps: float = Field(0.5, gt=0)  # v_d
    turn_rate_radps: float = Field(0.4, gt=0)  # omega_d, about the vertical axis
    # Pursuit law (sim/pursuit.py): "pure" aims at the rover (the paper's drone); "lead" at where the
    # rover will be on its current velocity, looking at most lead_horizon_s ahead; "pn" proportional
    # navigation, turning at navigation_gain times the line-of-sight rate.
    pursuit: Literal["pure", "lead", "pn"] = "pure"
    lead_horizon_s: float = Field(3.0, ge=0)
    navigation_gain: float = Field(3.0, gt=0)  # N of proportional navigation (3 is the textbook choice)
    max_accel_mps2: float | None = Field(None, gt=0)  # None: reaches any speed within a step
    launch_s: Range = Range(min=0.0, max=0.0)  # takes off at this time; before, it sits on the ground, unseen
    start_distance_m: Range | None = None  # from the rover (or route); None: [world.scenarios] drone_distance_m
    start_from: Literal["rover", "route"] = "rover"  # "route": from a uniform point of the rover-goal segment
    bearing_offset_deg: Range | None = None  # of its start, from the first drone's; None: any bearing
    # The first drone only: its start bearing, seen from where start_distance_m is measured from, this far
    # off the bearing to the delivery goal, on either side at random; "any": a uniform bearing.
    start_bearing_off_goal_deg: Range | Literal["any"] = "any"
    ambush: AmbushConfig | None = None  # waits near the goal instead (start_* then unused)
    altitude_m: float = Field(1.7, ge=0)  # flies this high above the rover (logs)
    capture_radius_m: float = Field(0.15, gt=0)  # d_capture, judged horizontally (logs)
    launch_hover_s: Range = Range(min=0.0, max=0.0)  # hovers after launch before pursuing
    give_up_s: float = Field(15.0, gt=0)  # cautious mode: stops pursuit at this time (logs) and flies home
    parcel_preference: float = Field(0.5, ge=0, le=1)  # chance it goes for a released parcel instead


class BatteryConfig(Frozen):
    capacity: float = Field(600.0, gt=0)  # B_TOTAL
    discharge_per_s: float = Field(1.0, ge=0)  # phi (1 printed; 10 in the authors' code)


class SourceConfig(Frozen):
    """One sensor reporting the drone. Every default is perfect sensing, as the paper's Gazebo."""

    identified: bool = True  # False: anonymous detections (an obstacle sensor), to be associated
    range_m: float | None = Field(None, gt=0)  # reports a drone only within this slant range; None: any
    position_sigma_m: float = Field(0.0, ge=0)  # Gaussian noise on each reading, per axis
    rate_hz: float | None = Field(None, gt=0)  # None: a reading every world step
    dropout: float = Field(0.0, ge=0, lt=1)  # probability a reading is lost
    latency_s: float = Field(0.0, ge=0, le=10)  # a reading arrives this long after it was taken
    false_alarms_per_s: float = Field(0.0, ge=0)  # anonymous only: clutter, Poisson in time
    clutter_range_m: float = Field(30.0, gt=0)  # false alarms uniform within this box around the rover

    @model_validator(mode="after")
    def _clutter_is_anonymous(self) -> SourceConfig:
        if self.false_alarms_per_s and self.identified:
            raise ValueError("false alarms carry no identity: set identified = false for this source")
        return self


class SensingConfig(SourceConfig):
    """The primary source (named "sim": the drone's own identified position, as the paper read it)
    plus any further named ``sources``."""

    first_reading_s: Range = Range(min=0.0, max=0.0)  # no threat reading before this (logs: 2-17 s)
    sources: dict[str, SourceConfig] = {}

    @model_validator(mode="after")
    def _primary_name_free(self) -> SensingConfig:
        if "sim" in self.sources:
            raise ValueError("'sim' names the primary source (the [world.sensing] keys themselves)")
        return self


class ScenarioConfig(Frozen):
    """Geometry of the seeded initial sets (paper section 5.1; docs/paper-model.md, "Initial sets")."""

    drone_distance_m: Range = Range(min=2.5, max=20.0)
    goal_half_width_m: float = Field(5.0, gt=0)  # goal uniform in +-this square around the origin
    refuge_half_width_m: float = Field(10.0, gt=0)
    min_goal_distance_m: float = Field(1.0, ge=0)  # a goal closer than this is redrawn
    # Delivery geometry beyond the paper's square: when set, the goal (hideaway) lies this far from the
    # rover on a uniform bearing, instead of uniform in the square above.
    goal_distance_m: Range | None = None
    refuge_distance_m: Range | None = None


class HideawayConfig(Frozen):
    """Whether the hideaway protects. The paper's does not: a drone catches a rover parked in it."""

    protects: bool = False  # a rover within radius_m cannot be captured; drones lose it and hover
    radius_m: float = Field(1.0, gt=0)
    give_up_s: float | None = Field(None, gt=0)  # a drone that lost the rover this long flies home; None: hovers on


class WorldConfig(Frozen):
    dt_s: float = Field(0.1, gt=0, le=1.0)  # integration and telemetry step
    time_limit_s: float = Field(80.0, gt=0)  # one encounter lasts at most 80 s
    mode: Literal["persistent", "cautious"] = "persistent"
    rover: RoverConfig = RoverConfig()
    drone: DroneConfig = DroneConfig()
    # Several drones in one encounter: each [[world.drones]] entry is [world.drone] with its own
    # overrides; empty: the one [world.drone]. A capture by any one ends the encounter.
    drones: tuple[DroneConfig, ...] = ()
    battery: BatteryConfig = BatteryConfig()
    sensing: SensingConfig = SensingConfig()
    scenarios: ScenarioConfig = ScenarioConfig()
    hideaway: HideawayConfig = HideawayConfig()

    @model_validator(mode="before")
    @classmethod
    def _drones_extend_the_drone(cls, data: Any) -> Any:
        if not isinstance(data, dict) or not isinstance(data.get("drones"), (list, tuple)):
            return data
        base = data.get("drone", {})
        base = base.model_dump() if isinstance(base, BaseModel) else dict(base)
        merged = [_merged(base, entry) for entry in data["drones"]]
        return {**data, "drones": merged}

    def drone_configs(self) -> tuple[DroneConfig, ...]:
        """Every drone of the encounter, the first being drone 0 (MAVLink system 2)."""
        return self.drones or (self.drone,)


def _merged(base: dict[str, Any], entry: Any) -> Any:
    if isinstance(entry, BaseModel):
        entry = entry.model_dump()
    if not isinstance(entry, dict):
        return entry  # pydantic reports what is wrong with it
    out = dict(base)
    for key, value in entry.items():
        out[key] = _merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out
