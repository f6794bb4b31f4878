"""``guardian check``: what a rover's MAVLink link gives guardian, and whether guardian could protect it.

The daemon runs for a few seconds in advisory mode (it commands nothing; it may
ask for telemetry streams, as it always does), then :func:`readiness` reads
what its service saw. Ready means guardian could protect the rover: the
autopilot is one it can command, its own position arrives at the rate guardian
asks for, home and a delivery goal are known, and the link is not degraded.
Everything else it found (refuges, threats in view, signing, what guardian
believes about the autopilot and every input it refused, by reason) is reported
as notes.
"""

from __future__ import annotations

import math

from guardian.mavlink.profiles import autopilot_name, choose_profile
from guardian.service import GuardianService

MIN_RATE_SPAN_S = 0.5  # a shorter run of own states is too short to time
OWN_STATE_GAP_S = 1.0  # silent this long at the end: the stream has stopped


def readiness(service: GuardianService, seconds: float) -> dict:
    """The check's findings from a service that ran for ``seconds``; JSON-ready."""
    config = service.config.daemon
    link = config.link
    counters, core, decoder = service.counters, service.core, service.decoder
    problems: list[str] = []
    status = service.autopilot_status
    if status is None:
        autopilot = f"no HEARTBEAT from system {link.system_id} component {link.autopilot_component}"
        problems.append(autopilot)
    else:
        profile = choose_profile(status.autopilot, status.vehicle_type)
        kind = profile.name if profile is not None else autopilot_name(status.autopilot, status.vehicle_type)
        mode = profile.mode_name(status.mode) if profile is not None else f"custom mode {status.mode}"
        autopilot = (f"{kind}, {'armed' if status.armed else 'disarmed'}, {mode}, "
                     f"{counters['autopilot_heartbeats'] / seconds:.1f} Hz heartbeat")
        if profile is None:
            problems.append(f"no command profile for {kind}: guardian could only advise")
    wanted_hz = config.streams.position_hz
    own_count = counters["own_states"]
    own_hz = own_count / seconds
    first, last = service.first_own_at, service.last_own_at
    if own_count >= 2 and last - first >= MIN_RATE_SPAN_S:
        # Between the first and the last own state: a stream guardian had to ask for is judged as it flows.
        own_hz = (own_count - 1) / (last - first)
    if last is not None and service.polled_at is not None and service.polled_at - last > OWN_STATE_GAP_S:
        problems.append(f"own position stopped {service.polled_at - last:.1f} s before the end")
    own_state = f"GLOBAL_POSITION_INT at {own_hz:.1f} Hz"
    if core.own is not None and core.own.battery_pct is not None:
        own_state += f", battery {core.own.battery_pct:.0f} %"
    if own_hz < 0.5 * wanted_hz:
        problems.append(f"own position at {own_hz:.1f} Hz, under half of {wanted_hz:g} Hz")
    home = decoder.home
    if home is None:
        problems.append("no HOME_POSITION")
    if core.goal is None:
        problems.append("no delivery goal (no mission waypoint, and daemon.goal is not set)")
    if service.degraded is not None:
        problems.append(f"degraded: {service.degraded}")
    settings = service.parameters
    if settings is not None:
        problems += list(settings.problems.values())  # a setting that stops the rover driving (the profile's)
    own = core.own.position if core.own is not None else None
    threats = {threat_id: round(math.dist(p[:2], own[:2]), 1) if own is not None else None
               for threat_id, p in core.threat_positions.items()}
    asked = [] if service.streams is None else [w for w in service.streams.watched.values() if w.asked]
    streams = {w.name: {"asked": w.asked, "answer": w.answer,
                        "last_window_hz": None if w.measured_hz is None else round(w.measured_hz, 2)} for w in asked}
    rejected = dict(service.rejected) | dict(core.rejected)  # the beliefs', commander's and downloads' too
    for key in ("bad_data", "unknown_message_id", "unsigned_or_badly_signed", "garbage_bytes",
                "notices_held_back", "decision_records_held_back"):  # floods: what the budgets held back
        if counters[key]:
            rejected[key] = counters[key]
    for role, reader in service.links.items():  # what each link refused, by cause (guardian/mavlink/links.py)
        rejected |= {f"{role}_link_{cause}": n for cause, n in sorted(reader.refused.items())}
    return {
        "ready": not problems,
        "problems": problems,
        "seconds": seconds,
        "autopilot": autopilot,
        "own_state": own_state,
        "streams_asked": streams,
        "settings": {} if settings is None else dict(settings.values),
        "streams_hint": "" if service.profile is None else service.profile.stream_hint({w.msg_id: w.hz for w in asked}),
        "home": None if home is None else [round(home.lat_deg, 7), round(home.lon_deg, 7), round(home.alt_m, 1)],
        "mission": None if core.goal is None else {"goal_north_east_m": [round(v, 1) for v in core.goal]},
        "refuges": len(core.refuges),
        "threats": threats,
        "signing": signing_summary(service),
        "beliefs": beliefs(service),
        "rejected": rejected,
    }


def beliefs(service: GuardianService) -> dict:
    """What guardian believes about its autopilot, state by state (guardian/beliefs/)."""
    decoder = service.decoder
    battery = decoder.battery
    mode = service.mode.believed
    return {
        "identity": decoder.identity.state,
        "mode": decoder.identity.state if mode is None else
        f"{service.commander.mode_name(mode.mode)}, {'armed' if mode.armed else 'disarmed'} ({service.mode.state})",
        "clock": f"{decoder.clock.state}, {decoder.reboots} reboot(s)",
        "home": decoder.places.state,
        "battery": f"{battery.state}, from {battery.source(service.polled_at or 0.0) or 'no streamed source yet'}",
        # Targets are confirmed by it (the profile says what streams it); without it they are only resent.
        "target_feedback": "POSITION_TARGET_GLOBAL_INT seen" if service.commander.feedback_seen else "none seen",
    }


def format_readiness(report: dict) -> str:
    home = report["home"]
    goal = report["mission"]["goal_north_east_m"] if report["mission"] else None
    threats = ", ".join(f"{tid} at {d} m" if d is not None else tid for tid, d in report["threats"].items())
    rejected = ", ".join(f"{k} {v}" for k, v in sorted(report["rejected"].items()))
    asked = ", ".join(f"{name} ({s['answer'] or 'no answer yet'})" for name, s in report["streams_asked"].items())
    lines = [
        f"autopilot: {report['autopilot']}",
        f"own state: {report['own_state']}",
        f"asked for: {asked or 'nothing (all arrived unasked)'}",
        *([f"           {report['streams_hint']} on this port would send them unasked"]
          if report["streams_hint"] else []),
        *([f"settings:  {', '.join(f'{k} = {v:g}' for k, v in report['settings'].items())}"]
          if report["settings"] else []),
        f"home:      {'-' if home is None else f'{home[0]:.7f}, {home[1]:.7f}, {home[2]:.1f} m'}",
        f"goal:      {'-' if goal is None else f'{goal[0]:.1f} m north, {goal[1]:.1f} m east of home'}",
        f"refuges:   {report['refuges']} rally point(s)",
        f"threats:   {threats or 'none in view'}",
        f"signing:   {report['signing']}",
        f"beliefs:   {'; '.join(f'{name} {value}' for name, value in report['beliefs'].items())}",
        f"rejected:  {rejected or 'nothing'}",
    ]
    if report["ready"]:
        lines.append(f"ready:     yes (after {report['seconds']:g} s)")
    else:
        lines.append(f"ready:     no (after {report['seconds']:g} s)")
        lines += [f"  - {problem}" for problem in report["problems"]]
    return "\n".join(lines)


__all__ = ["format_readiness", "readiness"]


def signing_summary(service) -> str:
    """Whether the link is signed and, if so, what the signing state holds: the autopilot's link id, the streams."""
    state = service.signing
    if state is None:
        return "off"
    link = service.config.daemon.link
    pinned = state.pinned_link_id(link.system_id, link.autopilot_component)
    autopilot = "autopilot not heard signed yet" if pinned is None else f"autopilot signs on link id {pinned}"
    signing = service.config.daemon.signing
    unsigned = [name for name in service.links if not signing.requires_signed(name)]
    required = f", unsigned accepted on {' and '.join(unsigned)}" if unsigned else ""
    return f"signed ({autopilot}; {len(state.streams)} of {state.max_streams} streams{required})"
