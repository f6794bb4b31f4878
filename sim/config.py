"""The world's parameters, with the paper's names in comments (PAPER_MODEL.md, "Case-study world")."""

from __future__ import annotations

from typing import Literal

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
    start_delay_s: float = Field(0.0, ge=0)  # drive system comes up this late (the logs imply ~13 s)


class DroneConfig(Frozen):
    speed_mps: float = Field(0.5, gt=0)  # v_d
    turn_rate_radps: float = Field(0.4, gt=0)  # omega_d, about the vertical axis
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
    """Geometry of the seeded initial sets (paper section 5.1; PAPER_MODEL.md)."""

    drone_distance_m: Range = Range(min=2.5, max=20.0)
    goal_half_width_m: float = Field(5.0, gt=0)  # goal uniform in +-this square around the origin
    refuge_half_width_m: float = Field(10.0, gt=0)
    min_goal_distance_m: float = Field(1.0, ge=0)  # a goal closer than this is redrawn


class WorldConfig(Frozen):
    dt_s: float = Field(0.1, gt=0, le=1.0)  # integration and telemetry step
    time_limit_s: float = Field(80.0, gt=0)  # one encounter lasts at most 80 s
    mode: Literal["persistent", "cautious"] = "persistent"
    rover: RoverConfig = RoverConfig()
    drone: DroneConfig = DroneConfig()
    battery: BatteryConfig = BatteryConfig()
    sensing: SensingConfig = SensingConfig()
    scenarios: ScenarioConfig = ScenarioConfig()
