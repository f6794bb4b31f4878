"""Every message guardian reads, with field values drawn from their whole ranges (NaN and inf for floats):
the service never raises, its core time never runs backwards, and it still works afterwards."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig
from guardian.mavlink.codec import WANTED_MESSAGE_IDS
from guardian.service import GuardianService

from .mavlink_helpers import global_position, heartbeat, home_position, random_message

SEEDS = 3  # 40 ran clean when this was written; raise it to search harder


@pytest.mark.parametrize("tracking", [False, True], ids=["latest-readings", "tracked"])
@pytest.mark.parametrize("seed", range(SEEDS))
def test_random_field_values_never_break_the_service(seed, tracking):
    rng = np.random.default_rng(seed)
    classes = [mavlink.mavlink_map[i] for i in sorted(WANTED_MESSAGE_IDS)]
    config = GuardianConfig.model_validate({"tracking": {"enabled": tracking}})
    service = GuardianService(config, np.random.default_rng(0))
    senders = [mavlink.MAVLink(None, srcSystem=s, srcComponent=c) for s, c in ((1, 1), (2, 1), (255, 190), (1, 191))]
    autopilot = senders[0]
    service.receive(bytes(heartbeat().pack(autopilot)), 0.0)
    service.receive(bytes(home_position().pack(autopilot)), 0.0)
    service.receive(bytes(home_position().pack(autopilot)), 0.0)  # two agreeing reports: home is believed
    last_t = -math.inf
    for k in range(1500):
        now = k * 0.01
        message = random_message(rng, classes[rng.integers(len(classes))])
        sender = senders[rng.integers(len(senders))]
        try:
            packet = bytes(message.pack(sender))
        except Exception:  # pymavlink cannot pack some draws (out-of-range floats in a packed int): not a packet
            continue
        service.receive(packet, now)
        if k % 10 == 0:
            # A sane own state now and then, so that what follows is judged against a located rover.
            service.receive(bytes(global_position(int(now * 1000) + 60_000, 1.0, 2.0).pack(autopilot)), now)
            service.poll(now)
        service.take_outgoing()
        service.take_records()
        if service.core.own is not None:
            assert service.core.own.t >= last_t
            last_t = service.core.own.t
    # Still alive: a sane heartbeat and position are taken as ever.
    service.receive(bytes(heartbeat().pack(autopilot)), 20.0)
    before = service.counters["own_states"]
    # A steady clock far behind whatever the fuzz left: a reboot once it has held for a second, so it counts.
    for k in range(6):
        service.receive(bytes(global_position(250 * k, 1.0, 2.0).pack(autopilot)), 20.0 + 0.25 * k)
    assert service.counters["own_states"] >= before + 1
