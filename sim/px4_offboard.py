"""PX4's Offboard mode for the simulator's PX4 rover (a mixin of :class:`sim.px4_rover.Px4RoverAutopilot`).

Stated here from PX4's source, not from guardian:

- Any usable setpoint (SET_POSITION_TARGET_GLOBAL_INT or _LOCAL_NED) is the
  "offboard signal", in any mode; it drives the rover only in Offboard
  (``mavlink_receiver.cpp``: offboard_control_mode is published always, the
  trajectory setpoint only in NAVIGATION_STATE_OFFBOARD).
- A position needs x, y and z all given (none of the three ignore bits); the
  global message takes frames GLOBAL_INT (5), GLOBAL_RELATIVE_ALT_INT (6) and
  GLOBAL_TERRAIN_ALT_INT (11), anything else is "invalid coordinate frame".
  A velocity (vx, vy given) drives along it. Neither: the message is dropped.
- Switching to Offboard needs a setpoint newer than COM_OF_LOSS_T, else
  TEMPORARILY_REJECTED (``offboardCheck.cpp``; Commander's DO_SET_MODE).
- In Offboard, no setpoint for COM_OF_LOSS_T is the offboard-loss failsafe,
  with the action COM_OBL_RC_ACT (``commander_params.c``; ``failsafe.cpp``,
  ``fromOffboardLossActParam``): 3 Return, 6 Terminate and 7 Disarm as named;
  the others end in Hold here. Position, Altitude and Stabilized (0-2, the
  default 0) need RC, which this rover has none of, so PX4's failsafe
  framework falls through them to Hold (``failsafe/framework.cpp``, the
  action fall-through); Land (4) and Hold (5) stop a rover where it is.
- A position setpoint is driven at the rover's maximum speed, RO_SPEED_LIM
  (``RoverPositionSetpoint.msg``: cruising speed defaults to the maximum).
"""

from __future__ import annotations

import math

from sim.ardupilot_rover import RoverMode as Engine  # the engine's internal states, not PX4's numbers
from sim.link import Out, mavlink

#: POSITION_TARGET_TYPEMASK bits (common.xml).
X_IGNORE, Y_IGNORE, Z_IGNORE, VX_IGNORE, VY_IGNORE = 1, 2, 4, 8, 16
POSITION_IGNORE = X_IGNORE | Y_IGNORE | Z_IGNORE
#: SET_POSITION_TARGET_GLOBAL_INT frames PX4 converts to a local position.
OFFBOARD_GLOBAL_FRAMES = (5, 6, 11)  # MAV_FRAME_GLOBAL_INT, _RELATIVE_ALT_INT, _TERRAIN_ALT_INT
LOSS_RETURN, LOSS_TERMINATE, LOSS_DISARM = 3, 6, 7  # COM_OBL_RC_ACT values


class Px4Offboard:
    """Offboard setpoints, the mode, and its loss failsafe, over the engine's GUIDED state."""

    offboard = False  # in Offboard (the engine drives it as GUIDED)
    _setpoint_at = -math.inf  # when the last usable setpoint came (the offboard signal)
    _setpoint: tuple | None = None  # (kind, local position, vn, ve, degE7): the last one

    def offboard_signal(self) -> bool:
        return self.now - self._setpoint_at <= self.params["COM_OF_LOSS_T"]

    def _enter_offboard(self) -> tuple[int, list[Out]]:
        if not self.offboard_signal():
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, [
                self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "Mode not available: no offboard signal")]
        ok, out = self._set_mode(Engine.GUIDED)
        if not ok:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, out
        self.offboard = True
        self._drive_setpoint()
        return mavlink.MAV_RESULT_ACCEPTED, out

    def _drive_setpoint(self) -> None:
        kind, position, vn, ve, degE7 = self._setpoint
        self.speed = max(0.0, self.params["RO_SPEED_LIM"])
        self._guided_target(kind, position, vn, ve, degE7)

    def _take_setpoint(self, kind: str, position, vn: float, ve: float, degE7=None) -> list[Out]:
        self._setpoint_at = self.now
        self._setpoint = (kind, position, vn, ve, degE7)
        if self.offboard:
            self._drive_setpoint()
        return []

    @staticmethod
    def _setpoint_kind(type_mask: int) -> str | None:
        if not type_mask & POSITION_IGNORE:
            return "position"
        if not type_mask & (VX_IGNORE | VY_IGNORE):
            return "velocity"
        return None

    def _on_position_target_global(self, msg, channel) -> list[Out]:
        kind = self._setpoint_kind(msg.type_mask)
        if kind is None or (kind == "position" and msg.coordinate_frame not in OFFBOARD_GLOBAL_FRAMES):
            self.counters.ignored_target += 1
            return []
        # A position's velocity fields are ignored (NaN there is fine, as on PX4); a velocity must be finite.
        if kind == "position":
            position = self._global_target_point(msg)
            usable = position is not None
        else:
            position, usable = None, self._finite((msg.vx, msg.vy))
        if not usable:
            return []
        return self._take_setpoint(kind, position, msg.vx, msg.vy, (msg.lat_int, msg.lon_int))

    def _finite(self, values) -> bool:
        if all(math.isfinite(v) for v in values):
            return True
        self.counters.bad_fields += 1
        return False

    def _on_position_target_local(self, msg, channel) -> list[Out]:
        kind = self._setpoint_kind(msg.type_mask)
        if kind is None or msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            self.counters.ignored_target += 1
            return []
        if not self._finite((msg.x, msg.y) if kind == "position" else (msg.vx, msg.vy)):
            return []
        return self._take_setpoint(kind, (msg.x, msg.y) if kind == "position" else None, msg.vx, msg.vy)

    def _check_offboard_signal(self) -> list[Out]:
        """The offboard-loss failsafe, once per world step."""
        if not self.offboard or self.offboard_signal():
            return []
        action = int(self.params["COM_OBL_RC_ACT"])
        if action == LOSS_RETURN:
            self._set_mode(Engine.RTL)
            name = "Return"
        else:
            if action in (LOSS_TERMINATE, LOSS_DISARM):
                self.armed = False
            self._set_mode(Engine.HOLD)
            name = "Hold, disarmed" if not self.armed else "Hold"
        return [self._statustext(mavlink.MAV_SEVERITY_CRITICAL, f"Failsafe: offboard signal lost, {name}")]


__all__ = ["Px4Offboard"]
