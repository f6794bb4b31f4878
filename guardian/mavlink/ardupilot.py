"""Kept for importers of ``guardian.mavlink.ardupilot``: ArduPilot Rover's numbers now live in its command
profile, :mod:`guardian.mavlink.profiles.ardupilot_rover`."""

from guardian.mavlink.profiles.ardupilot_rover import *  # noqa: F401,F403
from guardian.mavlink.profiles.ardupilot_rover import (  # noqa: F401
    ACC_IGNORE, AX_IGNORE, AY_IGNORE, AZ_IGNORE, FORCE_ARM_MAGIC, FORCE_DISARM_MAGIC, FORCE_SET, POS_IGNORE,
    POSITION_ONLY, ROVER_TYPES, UNSIGNED_ALLOWED_MSG_IDS, VEL_IGNORE, VELOCITY_ONLY, VX_IGNORE, VY_IGNORE,
    VZ_IGNORE, X_IGNORE, Y_IGNORE, YAW_IGNORE, YAW_RATE_IGNORE, Z_IGNORE, GuidedTarget)
