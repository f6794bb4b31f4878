"""Bad configuration is refused at load with the file, the key and the reason."""

from pathlib import Path

import pytest

from guardian.config import ConfigError, GuardianConfig, load_config
from sim.campaign import load_campaign

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, key, reason",
    [
        ("[risk.distance]\nbta = 0.1\n", "risk.distance.bta", "unknown key"),
        ("[trigger.thresholds]\nflee = 35\nprotean = 30\n", "trigger.thresholds", "gamma_flee (35.0) must not exceed gamma_prot (30.0)"),
        ("[risk.sound]\nweight = 'heavy'\n", "risk.sound.weight", "valid number"),
        ("[behaviours]\ncruise_speed_mps = -0.5\n", "behaviours.cruise_speed_mps", "greater than 0"),
        ("[trigger]\nenabled = ['flee', 'dance']\n", "trigger.enabled.1", "'dance'"),
        ("[trigger]\nenabled = ['thanatosis']\n", "trigger", "thresholds.thanatosis is not set"),
        ("[risk.battery]\nweight = nan\n", "risk.battery.weight", "finite number"),
        ("[radar]\nrange = 3\n", "radar", "unknown key"),
        ("[tracking]\nconfirm_m = 6\n", "tracking", "confirm_m (6) must not exceed confirm_n (5)"),
        ("[tracking]\ngate_chi2 = 0\n", "tracking.gate_chi2", "greater than 0"),
        ("[tracking]\ndeletion_time_s = -5\n", "tracking.deletion_time_s", "greater than 0"),
        ("[tracking.measurement_sigma_m]\nadsb = -3\n", "tracking.measurement_sigma_m", "source 'adsb'"),
        ("[tracking]\nmanoeuvre = 'guess'\n", "tracking.manoeuvre", "'adaptive', 'imm' or 'none'"),
        ("[tracking]\nenable = true\n", "tracking.enable", "unknown key"),
        ("[tracking.adaptive]\nmax_scale = 0.5\n", "tracking.adaptive.max_scale", "greater than or equal to 1"),
        ("[risk.closing]\nhorizon_s = 0\n", "risk.closing.horizon_s", "greater than 0"),
        ("[daemon.streams]\nposition_hz = 0\n", "daemon.streams.position_hz", "greater than 0"),
        ("[daemon.streams]\nposition_hz = 400\n", "daemon.streams.position_hz", "less than or equal to 50"),
        ("[daemon.commands]\nadvisory = 'maybe'\n", "daemon.commands.advisory", "valid boolean"),
        ("[daemon.commands.px4]\noffboard = 'yes please'\n", "daemon.commands.px4.offboard", "valid boolean"),
        ("[daemon.commands.px4]\nsetpoint_hz = 2\n", "daemon.commands.px4.setpoint_hz", "greater than 2"),
        ("[daemon.commands.px4]\nsetpoint_hz = 20\n", "daemon.commands.px4.setpoint_hz", "less than or equal to 10"),
        ("[daemon.commands.px4]\nstream = true\n", "daemon.commands.px4.stream", "unknown key"),
        ("[daemon.commands]\nack_timeout_min_s = 0\n", "daemon.commands.ack_timeout_min_s", "greater than 0"),
        ("[daemon.commands]\nack_timeout_min_s = 0.6\n", "daemon.commands", "(0.6) must not exceed ack_timeout_s (0.5)"),
        ("[daemon.commands]\nack_timeout_min_s = 0.4\ntarget_confirm_s = 0.3\n", "daemon.commands", "target_confirm_s (0.3)"),
        ("[daemon.commands]\nack_timeout_max_s = 1\n", "daemon.commands.ack_timeout_max_s", "unknown key"),
    ],
)
def test_guardian_config_errors_name_file_key_and_reason(tmp_path, text, key, reason):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    error = caught.value
    assert error.source == str(path) and error.key == key and reason in error.reason
    assert str(path) in str(error) and key in str(error)


@pytest.mark.parametrize(
    "text, key, reason",
    [
        ("[world.rover]\ncruise_speed_mps = -1\n", "world.rover.cruise_speed_mps", "greater than 0"),
        ("[world.drone]\nlaunch_hover_s = { min = 5, max = 2 }\n", "world.drone.launch_hover_s", "exceeds max"),
        ("[campaign]\nsets = 0\n", "campaign.sets", "greater than or equal to 1"),
        ("[campaign]\nconfigurations = ['A', 'Z']\n", "campaign.configurations", "unknown configuration 'Z'"),
        ("[campaign]\nmodes = ['lazy']\n", "campaign.modes.0", "persistent"),
        ("[campaign]\npreset = 'missing.toml'\n", "<file>", "no such file"),
    ],
)
def test_campaign_and_world_errors(tmp_path, text, key, reason):
    with pytest.raises(ConfigError) as caught:
        load_campaign(write(tmp_path, text))
    assert caught.value.key == key and reason in caught.value.reason


def test_broken_toml_is_reported_not_raised_raw(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(write(tmp_path, "[risk\n"))


def test_extends_merges_and_the_child_wins(tmp_path):
    write(tmp_path, "[trigger.thresholds]\nflee = 10\nprotean = 30\n", "base.toml")
    child = write(tmp_path, 'extends = "base.toml"\n[trigger.thresholds]\nprotean = 15\n', "child.toml")
    config, _ = load_config(child)
    assert (config.trigger.thresholds.flee, config.trigger.thresholds.protean) == (10, 15)


def test_extends_loop_is_refused(tmp_path):
    write(tmp_path, 'extends = "b.toml"\n', "a.toml")
    write(tmp_path, 'extends = "a.toml"\n', "b.toml")
    with pytest.raises(ConfigError, match="loop"):
        load_config(tmp_path / "a.toml")


def test_shipped_presets_load_with_the_papers_numbers():
    code, _ = load_config(ROOT / "config/paper-2017.toml")
    printed, _ = load_config(ROOT / "config/paper-as-printed.toml")
    assert code.risk.distance.weight == 25 and code.trigger.thresholds.flee == 20
    assert code.risk.distance.window == "block" and code.risk.approach_speed.startup_jump
    assert printed.risk.distance.weight == 0.25 and printed.trigger.thresholds.flee == 0.2
    assert printed.risk.distance.slope == "as-printed"
    campaign = load_campaign(ROOT / "config/campaigns/paper.toml")
    assert campaign.world.battery.discharge_per_s == 10 and campaign.world.rover.start_delay_s.max > 0
    _, first_model = load_config(ROOT / "config/paper-2017-uncalibrated.toml")
    assert first_model["world"]["rover"]["start_delay_s"] == 13.0
    assert (campaign.sets, campaign.modes, campaign.configurations) == (150, ("persistent", "cautious"), ("A", "B", "C"))


def test_configurations_restrict_the_trigger():
    assert GuardianConfig().with_configuration("B").trigger.enabled == ("flee",)
    assert GuardianConfig().with_configuration("C").trigger.enabled == ()
    with pytest.raises(ConfigError, match="unknown 'D'"):
        GuardianConfig().with_configuration("D")



def test_tracking_sigmas_given_are_merged_over_the_defaults(tmp_path):
    config, _ = load_config(write(tmp_path, "[tracking.measurement_sigma_m]\nsim = 0.3\n"))
    assert config.tracking.sigma_for("sim") == 0.3 and config.tracking.sigma_for("adsb") == 15.0
    assert config.tracking.sigma_for("somebody") == config.tracking.default_sigma_m


def test_sensing_config_errors_name_the_key(tmp_path):
    path = write(tmp_path, "[campaign]\npreset = '" + str(ROOT / "config/paper-2017.toml") + "'\n"
                 "[world.sensing]\nfalse_alarms_per_s = 1.0\n")
    with pytest.raises(ConfigError) as caught:
        load_campaign(path)
    assert caught.value.key == "world.sensing" and "identified = false" in caught.value.reason


def test_guardian_preset_and_campaigns_that_use_it():
    ours, extra = load_config(ROOT / "config/guardian.toml")
    assert extra == {}  # no world: it is for rovers
    assert ours.risk.distance.window == "sliding" and not ours.risk.approach_speed.startup_jump
    assert ours.trigger.min_dwell_s > 0 and ours.behaviours.refuge_choice == "reachable"
    assert ours.trigger.enabled == ("evade",) and ours.tracking.enabled and ours.risk.closing.enabled
    fixed, _ = load_config(ROOT / "config/paper-fixed.toml")  # what guardian.toml extends
    assert fixed.trigger.enabled == ("flee", "protean", "refuge") and not fixed.tracking.enabled
    mixed = load_campaign(ROOT / "config/campaigns/guardian-vs-paper.toml")
    assert mixed.guardian == fixed  # A, B, C from paper-fixed.toml, and guardian's own as "preset" ...
    (name, preset), = mixed.presets
    assert name == "preset" and preset.trigger == ours.trigger and not preset.behaviours.evade.refuges_shelter
    # ... in the paper's world as first modelled, which guardian was tuned on
    assert mixed.world == load_campaign(ROOT / "config/campaigns/efficacy/paper.toml").world.model_copy(
        update={"mode": mixed.world.mode})
    for name in ("paper-noisy", "paper-logged-artefacts-only"):
        assert load_campaign(ROOT / f"config/campaigns/{name}.toml").sets == 150


def test_the_rover_template_states_the_daemon_defaults_as_they_are():
    """config/rover.toml writes every daemon setting out at its default: it must load to guardian.toml's config."""
    template, _ = load_config(ROOT / "config" / "rover.toml")
    preset, _ = load_config(ROOT / "config" / "guardian.toml")
    assert template == preset


def test_campaign_presets_and_drones_refuse_bad_entries_by_key(tmp_path):
    paper = str(ROOT / "config/paper-2017.toml")
    no_file = write(tmp_path, f"[campaign]\npreset = '{paper}'\nconfigurations = ['C', 'mine']\n"
                              "[campaign.presets]\nmine = { behaviours = { max_speed_mps = 1.0 } }\n")
    with pytest.raises(ConfigError) as caught:
        load_campaign(no_file)
    assert caught.value.key == "campaign.presets.mine" and "file" in caught.value.reason
    unknown = write(tmp_path, f"[campaign]\npreset = '{paper}'\nconfigurations = ['C', 'mine']\n")
    with pytest.raises(ConfigError) as caught:
        load_campaign(unknown)
    assert caught.value.key == "campaign.configurations" and "'mine'" in caught.value.reason
    drones = write(tmp_path, f"[campaign]\npreset = '{paper}'\n[[world.drones]]\nspeed_mps = 1.0\n"
                             "[[world.drones]]\nspeed_mps = -1.0\n")
    with pytest.raises(ConfigError) as caught:
        load_campaign(drones)
    assert caught.value.key == "world.drones.1.speed_mps"
    backwards = write(tmp_path, f"[campaign]\npreset = '{paper}'\n[world.drone]\nlaunch_s = {{ min = 30.0, max = 0.0 }}\n")
    with pytest.raises(ConfigError) as caught:
        load_campaign(backwards)
    assert caught.value.key == "world.drone.launch_s" and "exceeds" in caught.value.reason
