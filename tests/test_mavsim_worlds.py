"""The efficacy suite's worlds over MAVLink: one system per drone, and only what the world would sense.

In memory, no sockets: the autopilot is driven through real MAVLink bytes
(tests/mavsim_support.py), and built from campaign files as ``guardian sim
--config FILE`` builds it (sim.serve.autopilot_for).
"""

import math
from pathlib import Path

import pytest
from guardian_sim_pair import GuardianSimPair
from mavsim_support import Gcs, autopilot, of_type, scenario

from sim import drone as drone_msgs
from sim.autopilot import SimOptions
from sim.campaign import load_campaign, run_encounter
from sim.config import WorldConfig
from sim.link import mavlink
from sim.scenarios import generate
from sim.serve import ConfigError, SimRun, autopilot_for, load_world

M = mavlink
EFFICACY = Path("config/campaigns/efficacy")
PAIR, FAST = EFFICACY / "pair.toml", EFFICACY / "fast.toml"


def from_system(messages, sysid, name):
    return [m for m in messages if m.get_srcSystem() == sysid and m.get_type() == name]


def served(path: Path, set_index: int, **options) -> Gcs:
    """A ground station on the autopilot `guardian sim --config PATH --set K --autostart` serves."""
    run = SimRun(config_path=path, set_index=set_index, autostart=True, options=SimOptions(**options))
    return Gcs(autopilot_for(run)[0])


def body_frame(ap, drone) -> tuple[float, float]:
    """Where ``drone`` is from the rover: forward, right (m), as OBSTACLE_DISTANCE_3D reports it."""
    rover = ap.rover
    c, s = math.cos(rover.heading), math.sin(rover.heading)
    dn, de = drone.n - rover.n, drone.e - rover.e
    return c * dn + s * de, -s * dn + c * de


def all_sensed(ap) -> bool:
    return all(drone_msgs.sensed(d, ap.rover, ap.config.sensing) for d in ap.drones)


def local_of(ap, position) -> tuple[float, float]:
    return ap.local(position.lat * 1e-7, position.lon * 1e-7)


# ---------------------------------------------------------------- one system per drone


def test_pair_world_serves_each_drone_as_its_own_system():
    gcs = served(PAIR, 0, remote_id=True)
    ap = gcs.ap
    assert len(ap.drones) == 2
    gcs.run_until(all_sensed, limit_s=60)  # drone 1 takes off at 17.5 s
    seen = gcs.advance(1.0)
    for index, sysid in enumerate((2, 3)):
        (heartbeat, *_) = from_system(seen, sysid, "HEARTBEAT")
        assert heartbeat.type == M.MAV_TYPE_QUADROTOR and heartbeat.system_status == M.MAV_STATE_ACTIVE
        last = from_system(seen, sysid, "GLOBAL_POSITION_INT")[-1]
        drone = ap.drones[index]
        assert local_of(ap, last) == pytest.approx((drone.n, drone.e), abs=0.02)
        assert last.relative_alt == round(drone.altitude * 1000)
    first, second = ap.drones
    assert math.dist((first.n, first.e), (second.n, second.e)) > 1.0  # so the checks above tell the two apart
    macs = {bytes(m.id_or_mac) for m in of_type(seen, "OPEN_DRONE_ID_LOCATION")}
    uas_ids = {bytes(m.uas_id).rstrip(b"\0") for m in of_type(seen, "OPEN_DRONE_ID_BASIC_ID")}
    assert len(macs) == 2 and uas_ids == {b"GUARDIAN-SIM-DRONE", b"GUARDIAN-SIM-DRONE-2"}


def test_obstacle_sensor_reports_every_drone_it_sees():
    gcs = served(PAIR, 0, obstacle=True)
    ap = gcs.ap
    gcs.run_until(all_sensed, limit_s=60)
    seen = gcs.advance(0.1)
    reports = of_type(seen, "OBSTACLE_DISTANCE_3D")
    truths = [v for drone in sorted(body_frame(ap, d) for d in ap.drones) for v in drone]
    assert len(reports) == 2
    assert [v for o in sorted(reports, key=lambda o: (o.x, o.y)) for v in (o.x, o.y)] == pytest.approx(truths, abs=1e-3)


def test_autostarted_pair_encounter_replays_the_campaigns_configuration_c():
    campaign = load_campaign(PAIR, sets=3)
    for k in range(campaign.sets):
        expected = run_encounter(campaign, k, "persistent", "C")
        gcs = served(PAIR, k)
        gcs.run_until(lambda ap: ap.outcome is not None, limit_s=campaign.world.time_limit_s + 10)
        outcome = gcs.ap.outcome
        assert (outcome["outcome"], outcome["t_s"]) == (expected.outcome, expected.end_time_s), k
        assert outcome["final_distance_m"] == pytest.approx(expected.final_distance_m, abs=1e-6)  # the nearest drone
        assert outcome["min_distance_m"] == pytest.approx(expected.min_distance_m, abs=1e-6)


# ---------------------------------------------------------------- only what the world senses


def test_a_drone_beyond_range_sends_no_position_until_it_comes_in_range():
    world = WorldConfig(time_limit_s=10_000, sensing={"range_m": 10.0})
    gcs = Gcs(autopilot(world, scenario=scenario(drone=(25.0, 0.0), goal=(40.0, 0.0)), autostart=True))
    ap = gcs.ap

    def slant(a) -> float:
        d, r = a.drone, a.rover
        return math.sqrt((d.n - r.n) ** 2 + (d.e - r.e) ** 2 + d.altitude**2)

    far = gcs.run_until(lambda a: slant(a) <= 10.0, limit_s=30)
    assert ap.now > 5.0 and from_system(far, 2, "HEARTBEAT")  # a live system, closing in, but unseen
    assert len(from_system(far, 2, "GLOBAL_POSITION_INT")) <= 1  # only the batch that crossed the range may hold one
    near = gcs.advance(1.0)
    positions = from_system(near, 2, "GLOBAL_POSITION_INT")
    assert len(positions) >= 9
    assert local_of(ap, positions[-1]) == pytest.approx((ap.drone.n, ap.drone.e), abs=0.02)


def test_a_grounded_drone_is_not_a_threat_position_before_its_launch():
    gcs = served(PAIR, 0, remote_id=True, obstacle=True)
    ap = gcs.ap
    launch = ap.scenario.other_drones[0].launch_s
    assert launch > 10.0
    before = gcs.run_until(lambda a: a.now >= launch - 0.5, limit_s=launch)
    heartbeats = from_system(before, 3, "HEARTBEAT")
    assert heartbeats and all(h.system_status == M.MAV_STATE_STANDBY
                              and not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED for h in heartbeats)
    for name in ("GLOBAL_POSITION_INT", "OPEN_DRONE_ID_LOCATION", "OPEN_DRONE_ID_BASIC_ID"):
        assert from_system(before, 3, name) == [], name
    assert from_system(before, 2, "GLOBAL_POSITION_INT")  # drone 0 took off at 1.2 s
    (obstacle,) = of_type(gcs.advance(0.1), "OBSTACLE_DISTANCE_3D")  # the rover's sensor sees drone 0 alone
    assert (obstacle.x, obstacle.y) == pytest.approx(body_frame(ap, ap.drones[0]), abs=1e-3)
    after = gcs.run_until(lambda a: a.drones[1].phase != "grounded", limit_s=2.0) + gcs.advance(1.0)
    positions = from_system(after, 3, "GLOBAL_POSITION_INT")
    assert positions and positions[-1].relative_alt == 1700
    assert from_system(after, 3, "HEARTBEAT")[-1].system_status == M.MAV_STATE_ACTIVE


def test_the_daemon_over_mavlink_sees_the_drones_the_campaigns_guardian_sees():
    campaign = load_campaign(PAIR)
    world = campaign.world_for("persistent")
    pair = GuardianSimPair(campaign.guardian_for("C"), world, generate(campaign.seed, 0, world), campaign.seed)
    launch = pair.autopilot.scenario.other_drones[0].launch_s
    pair.run_until_mission_loaded()
    pair.start_delivery()
    seen_before: set[str] = set()
    while pair.autopilot.world_state is None or pair.autopilot.world_state.t < launch - 0.2:
        pair.step()
        seen_before |= set(pair.service.core.threat_positions)
    seen_after: set[str] = set()
    while pair.autopilot.world_state.t < launch + 2.0:
        pair.step()
        seen_after |= set(pair.service.core.threat_positions)
    trace: list[dict] = []
    run_encounter(campaign, 0, "persistent", "C", trace)
    over_mavlink = {"drone": "mavlink:2", "drone2": "mavlink:3"}  # threat_id(k) in-process; system 2 + k here

    def in_process(start: float, end: float) -> set[str]:
        decisions = (r for r in trace if r["kind"] == "decision" and start <= r["t"] < end)
        return {over_mavlink[threat] for record in decisions for threat in record["threats"]}

    assert seen_before == in_process(0.0, launch - 0.2) == {"mavlink:2"}  # drone 1 still on the ground: unseen
    assert seen_after == in_process(launch - 0.2, launch + 2.0) == {"mavlink:2", "mavlink:3"}


def test_a_drone_waiting_on_the_ground_before_the_encounter_is_silent_but_alive():
    world = WorldConfig(time_limit_s=10_000, drone={"launch_s": {"min": 5.0, "max": 5.0}})
    gcs = Gcs(autopilot(world, scenario=scenario(drone=(8.0, -6.0), drone_launch_s=5.0)))
    seen = gcs.advance(3.0)
    assert gcs.ap.phase == "pre" and gcs.ap.drone.phase == "grounded" and gcs.ap.drone.altitude == 0.0
    assert from_system(seen, 2, "HEARTBEAT") and from_system(seen, 2, "GLOBAL_POSITION_INT") == []


# ---------------------------------------------------------------- --config FILE of a campaign


def test_a_campaign_file_gives_the_world_its_campaign_runs():
    world = load_world(FAST)
    campaign = load_campaign(FAST)
    assert world.config == campaign.world_for("persistent") and world.campaign_seed == 2017
    assert world.config.drone.speed_mps == 1.0 and world.config.time_limit_s == 200
    assert world.config.sensing.range_m == 30.0 and world.config.hideaway.protects
    assert load_world(FAST, "cautious").config.mode == "cautious"
    assert len(load_world(PAIR).config.drone_configs()) == 2
    assert load_world(Path("config/paper-2017.toml")).campaign_seed is None  # a preset still works


@pytest.mark.parametrize("seed", [None, 5])
def test_set_k_of_a_campaign_file_is_the_campaigns_set_k(seed):
    campaign = load_campaign(FAST)
    ap, used = autopilot_for(SimRun(config_path=FAST, set_index=4, seed=seed))
    assert used == (campaign.seed if seed is None else seed)
    assert ap.config == campaign.world_for("persistent")
    assert ap.scenario == generate(used, 4, ap.config)


def test_the_campaign_files_seed_is_the_default_and_seed_overrides_it(tmp_path):
    path = tmp_path / "seeded.toml"
    path.write_text(f'[campaign]\npreset = "{Path("config/paper-2017.toml").resolve()}"\nseed = 11\n'
                    '[world.drone]\nspeed_mps = 0.8\n')
    ap, seed = autopilot_for(SimRun(config_path=path, set_index=2))
    assert seed == 11 and ap.config.drone.speed_mps == 0.8
    assert ap.scenario == generate(11, 2, ap.config)
    assert autopilot_for(SimRun(config_path=path, set_index=2, seed=12))[1] == 12


def test_a_scenario_file_places_every_drone_of_the_world(tmp_path):
    path = tmp_path / "pair.toml"
    path.write_text('drone = [12.0, -5.0]\ngoal = [30.0, 4.0]\nrefuge = [-6.0, 2.0]\n'
                    '[[other_drones]]\nposition = [-10.0, 15.0]\nlaunch_s = 3.0\n')
    ap, _ = autopilot_for(SimRun(config_path=PAIR, scenario_path=path))
    assert [(d.n, d.e, d.phase) for d in ap.drones] == [(12.0, -5.0, "hover"), (-10.0, 15.0, "grounded")]
    with pytest.raises(ConfigError, match="places 2 drone"):
        autopilot_for(SimRun(config_path=FAST, scenario_path=path))
