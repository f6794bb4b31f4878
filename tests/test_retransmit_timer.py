"""RFC 6298's retransmission timeout in the commander: the estimator, Karn's algorithm, backoff, the bounds."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.events import GoTo, ReleaseParcel
from guardian.mavlink.codec import AutopilotStatus
from guardian.mavlink.commands import RTT_GRANULARITY_S, RetransmitTimer
from guardian.mavlink.profiles.ardupilot_rover import RoverMode
from sim.faults import FaultConfig
from sim.guardian_pair import GuardianSimPair
from sim.link_campaign import READY_WAIT_S, link_seed
from sim.scenarios import generate

from .test_commander import ARDUPILOT_ROVER, FLEE, ack, commander, feedback, sent
from .test_link_campaign import CAMPAIGN

SET_MODE, SPEED, GRIPPER = mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_DO_GRIPPER


def test_before_any_sample_the_rto_is_the_configured_wait():
    timer = RetransmitTimer(0.5, 0.2)
    assert timer.rto == 0.5 and timer.srtt is None and timer.rttvar is None


def test_the_first_sample_sets_srtt_and_half_of_it_as_rttvar():
    timer = RetransmitTimer(0.5, 0.01)
    timer.sample(0.08)  # RFC 6298 2.2: SRTT = R, RTTVAR = R/2, RTO = SRTT + max(G, 4 RTTVAR)
    assert timer.srtt == pytest.approx(0.08) and timer.rttvar == pytest.approx(0.04)
    assert timer.rto == pytest.approx(0.08 + 0.16)
    timer = RetransmitTimer(0.5, 0.01)
    timer.sample(0.02)  # 4 RTTVAR = 0.04 is under the clock granularity G (one poll): G counts
    assert timer.rto == pytest.approx(0.02 + RTT_GRANULARITY_S)


def test_later_samples_update_rttvar_with_the_old_srtt_then_srtt():
    timer = RetransmitTimer(2.0, 0.01)
    timer.sample(0.2)
    timer.sample(0.6)  # RFC 6298 2.3
    rttvar = 0.75 * 0.1 + 0.25 * abs(0.2 - 0.6)
    srtt = 0.875 * 0.2 + 0.125 * 0.6
    assert timer.rttvar == pytest.approx(rttvar) and timer.srtt == pytest.approx(srtt)
    assert timer.rto == pytest.approx(srtt + 4 * rttvar)


def test_the_rto_stays_within_its_bounds():
    timer = RetransmitTimer(0.5, 0.2)
    timer.sample(0.001)
    assert timer.rto == 0.2  # a fast link: the floor
    timer = RetransmitTimer(0.5, 0.2)
    timer.sample(3.0)
    assert timer.rto == 0.5  # a slow one: never over the configured wait


def test_backoff_doubles_a_wait_within_the_bounds():
    timer = RetransmitTimer(0.5, 0.1)
    assert timer.backed_off(0.1) == pytest.approx(0.2)
    assert timer.backed_off(0.2) == pytest.approx(0.4)
    assert timer.backed_off(0.4) == 0.5  # RFC 6298 5.5, within the bound
    assert timer.backed_off(0.5) == 0.5
    assert timer.rto == 0.5  # the timer's own RTO moves only with samples


def fast_link(c, rtt=0.02, commands=8):
    """A few commands ACKed at their first send after ``rtt``: the timer has learnt the link."""
    t = 0.0
    for _ in range(commands):
        c.apply([ReleaseParcel()], 10.0, t)
        assert [m[0] for m in sent(c)] == [GRIPPER]
        c.on_ack(ack(GRIPPER), t + rtt)
        t += 1.0
    return t


def test_on_a_fast_link_an_unanswered_command_is_resent_sooner_but_not_before_the_floor():
    c = commander(ack_timeout_s=0.5, ack_timeout_min_s=0.2, ack_attempts=4)
    t = fast_link(c)
    assert c.ack_timer.rto == 0.2
    c.apply([ReleaseParcel()], 10.0, t)
    assert sent(c) == [(GRIPPER, 0.0, 0)]
    c.poll(t + 0.1)
    assert sent(c) == []  # the floor: no resend before 0.2 s
    c.poll(t + 0.2)
    assert sent(c) == [(GRIPPER, 0.0, 1)]  # not 0.5 s later as with a fixed wait


def test_successive_timeouts_back_off_and_the_last_send_waits_the_whole_ack_timeout():
    c = commander(ack_timeout_s=0.5, ack_timeout_min_s=0.2, ack_attempts=4)
    t = fast_link(c)
    c.apply([ReleaseParcel()], 10.0, t)
    assert sent(c) == [(GRIPPER, 0.0, 0)]
    sends = []
    for k in range(1, 40):
        now = round(t + 0.1 * k, 6)  # the service polls every 0.1 s
        c.poll(now)
        sends += [(round(now - t, 6), m[2]) for m in sent(c)]
        if c.records[-1].ack is not None:
            break
    # 0.2 s, then 0.4, then 0.8 bounded to 0.5; the last send waits ack_timeout_s as before
    assert sends == [(0.2, 1), (0.6, 2), (1.1, 3)]
    assert c.records[-1].ack == "TIMEOUT" and c.records[-1].ack_t == pytest.approx(t + 1.6)
    # The backoff was that command's: the next one starts from the measured RTO (loss, not a slower link)
    assert c.ack_timer.rto == 0.2
    c.apply([ReleaseParcel()], 10.0, t + 2.0)
    sent(c)
    c.poll(t + 2.2)
    assert sent(c) == [(GRIPPER, 0.0, 1)]


def test_karn_an_ack_after_a_resend_is_not_measured():
    c = commander(ack_timeout_s=0.5, ack_timeout_min_s=0.2)
    c.apply([ReleaseParcel()], 10.0, 0.0)
    c.poll(0.5)
    assert sent(c) == [(GRIPPER, 0.0, 0), (GRIPPER, 0.0, 1)]
    c.on_ack(ack(GRIPPER), 0.55)  # the first send's late ACK or the second's quick one: nobody can tell
    assert c.records[-1].ack == "ACCEPTED" and c.ack_timer.srtt is None and c.ack_timer.rto == 0.5
    c.apply([ReleaseParcel()], 10.0, 1.0)
    c.on_ack(ack(GRIPPER), 1.05)  # a first send's ACK is
    assert c.ack_timer.srtt == pytest.approx(0.05)


def test_the_floor_equal_to_the_wait_keeps_the_fixed_wait_of_before():
    c = commander(ack_timeout_s=0.5, ack_timeout_min_s=0.5)
    t = fast_link(c)
    c.apply([ReleaseParcel()], 10.0, t)
    sent(c)
    c.poll(t + 0.4)
    assert sent(c) == []
    c.poll(t + 0.5)
    assert sent(c) == [(GRIPPER, 0.0, 1)]


def echoed_targets(c, delay, n=8):
    """GUIDED targets echoed ``delay`` after their first send, one a second: the confirmation timer learns."""
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(SET_MODE), 0.02)
    c.on_ack(ack(SPEED), 0.04)
    c.on_status(AutopilotStatus(RoverMode.GUIDED, True, *ARDUPILOT_ROVER), 0.05)
    c.on_position_target(feedback(c, (3.0, 4.0)), 0.02 + delay)
    for k in range(1, n):
        target = (3.0 + k, 4.0)
        c.apply([GoTo(target, 1.0, FLEE.behaviour)], 10.0 + k, float(k))
        c.on_position_target(feedback(c, target), k + delay)
    sent(c)


def test_a_lost_guided_target_is_resent_on_the_measured_echo_time_not_target_confirm_s():
    c = commander(target_confirm_s=1.0, ack_timeout_min_s=0.2)
    echoed_targets(c, delay=0.15)
    rto = c.confirm_timer.rto
    assert 0.2 <= rto < 0.5
    c.apply([GoTo((20.0, 4.0), 1.0, FLEE.behaviour)], 20.0, 10.0)
    assert [m[0] for m in sent(c)] == ["SET_POSITION_TARGET_GLOBAL_INT"]
    c.poll(10.0 + rto - 0.05)
    assert sent(c) == []
    c.poll(10.0 + rto + 0.05)
    assert [m[0] for m in sent(c)] == ["SET_POSITION_TARGET_GLOBAL_INT"]  # lost: sent again well before 1 s


def test_a_target_echoed_only_after_a_resend_is_not_measured():
    c = commander(target_confirm_s=1.0)
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(SET_MODE), 0.1)
    c.on_ack(ack(SPEED), 0.2)
    c.on_status(AutopilotStatus(RoverMode.GUIDED, True, *ARDUPILOT_ROVER), 0.3)
    c.poll(1.1)
    assert [m[0] for m in sent(c)][-1] == "SET_POSITION_TARGET_GLOBAL_INT"
    c.on_position_target(feedback(c, (3.0, 4.0)), 1.2)
    assert c.target_pending is None and c.confirm_timer.srtt is None and c.confirm_timer.rto == 1.0


@pytest.mark.parametrize("latency_s, srtt", [(0.0, 0.0), (0.1, 0.2)])
def test_the_services_home_request_measures_the_link_before_any_threat(latency_s, srtt):
    world = CAMPAIGN.world_for("persistent")
    pair = GuardianSimPair(CAMPAIGN.guardian_for("A"), world, generate(CAMPAIGN.seed, 0, world), CAMPAIGN.seed,
                           faults=FaultConfig(latency_s=latency_s), fault_seed=link_seed(CAMPAIGN.seed, 0))
    while not pair.guardian_ready() and pair.now < READY_WAIT_S:
        pair.step()
    timer = pair.service.commander.ack_timer
    assert timer.srtt == pytest.approx(srtt, abs=0.03)  # the HOME_POSITION request's ACK, sent once
    assert timer.rto == pytest.approx(max(0.2, min(0.5, srtt + max(RTT_GRANULARITY_S, 2 * srtt))), abs=0.1)
