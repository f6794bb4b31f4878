"""What guardian believes about its autopilot, wired into the service: its firmware, mode, health and clock's news.

The belief machines (guardian/beliefs/) only hold evidence; this mixin of
GuardianService acts on what they conclude: a HEARTBEAT the identity belief
let through picks the command profile and feeds the mode belief, whose
settled mode goes to the commander; a confirmed reboot reloads the mission;
an own state the core took counts as fresh telemetry; a lost heartbeat or
stale telemetry degrades guardian (and holds the rover, if so configured).

It is a mixin so that the service's state stays in one object that replay and
the daemon drive: it uses the service's ``config``, ``core``, ``decoder``,
``commander``, ``records`` and ``counters``, and its ``_decide``, ``_notice``,
``_advise`` and ``_start_downloads``. It imports nothing of guardian/service.py
(the import graph runs one way: service -> autopilot_beliefs).
"""

from __future__ import annotations

from guardian.beliefs.mode import ModeBelief, ModeReading
from guardian.events import OwnState
from guardian.mavlink.codec import AutopilotStatus
from guardian.mavlink.parameters import ParameterCheck
from guardian.mavlink.profiles import CommandProfile, autopilot_name, choose_profile


class AutopilotBeliefWiring:
    def _own_state(self, state: OwnState, now: float) -> None:
        self._decide(state, now)
        if self.core.own is state:  # the core took it: only then is it telemetry
            self.own.fire("accepted", now)
            self.counters["own_states"] += 1
        else:
            self.own.fire("refused", now)

    @property
    def last_own_at(self) -> float | None:
        return self.own.last_at

    @property
    def first_own_at(self) -> float | None:
        return self.own.first_at

    def _belief_reports(self, reports: list[dict], now: float) -> None:
        """Every change of belief, logged; those that matter said on the link too, and acted on."""
        t = self.decoder.autopilot_t
        for report in reports:
            self.records.append({**report, "link_t": now, "t": t})
            what = (report["belief"], report["what"])
            if what == ("clock", "rebooted"):
                self.records.append({"kind": "autopilot_rebooted", "link_t": now, "t": t})
                self._notice("autopilot rebooted; reloading mission", now, "warning")
                self._start_downloads(now)
                if self.streams is not None:
                    self.streams.restart()
            elif what == ("home", "moved"):
                self.records.append({"kind": "home_moved", "link_t": now, "t": t,
                                     "from_origin_m": report["from_origin_m"]})
            elif what == ("identity", "changed"):
                self._notice(f"autopilot identity changed to {report['new']}", now, "critical")
                self.autopilot_status = None  # what it is, and its mode, start afresh
                self.mode = ModeBelief(self.config.daemon.beliefs.mode_confirm_s, self.rejected)
                if self.advisory is not None and self.advisory.startswith("no command profile"):
                    self.advisory = None  # the new identity is judged at its first heartbeat
            elif what == ("battery", "jumped"):
                self._notice(f"battery {report['old']:.0f} % -> {report['new']:.0f} %, held for long enough",
                             now, "warning")

    def _autopilot_status(self, status: AutopilotStatus, now: float) -> None:
        """A HEARTBEAT from the autopilot guardian believes in (the identity belief let it through)."""
        self.last_heartbeat_at = now
        self.counters["autopilot_heartbeats"] += 1
        if self.started_at is None:
            self.started_at = now
            self._start_downloads(now)
            if self.advisory is not None:
                self._advise(self.advisory, now, "notice")  # as asked: worth a line, not an alarm
        profile = choose_profile(status.autopilot, status.vehicle_type)
        if profile is None:
            self.autopilot_status = status
            if self.advisory is None:
                self.advisory = f"no command profile for {autopilot_name(status.autopilot, status.vehicle_type)}"
                self.counters["unsupported_autopilot"] += 1
                self._advise(self.advisory, now, "critical")
            return  # its mode numbers mean something else: the commander must not read them
        if profile is not self.profile:
            self._use_profile(profile, now)
        self.mode.expected = self.commander.requested_mode
        # Confirmation windows run on the autopilot's clock, which counts its heartbeats (a simulator
        # run faster than real time sends them faster), not on the link's.
        self.mode.heartbeat(ModeReading(status.mode, status.armed), self.decoder.clock.extrapolate(now))
        self._mode_settled(status, now)

    def _use_profile(self, profile: CommandProfile, now: float) -> None:
        """Command this autopilot as its firmware wants (the first HEARTBEAT, or a new identity's)."""
        # A new commander, also for another firmware after an identity change: what the old one held was
        # in the old firmware's numbers.
        self.profile = profile
        self.commander = profile.commander(self.commanding_config, self.to_global, self.rejected)
        self._commands_logged = 0
        if self.streams is not None:
            self.streams.stream_groups, self.streams.rates_hint = profile.stream_groups, profile.rates_hint
        link = self.config.daemon.link
        checks = dict(profile.parameters)
        if self.commanding_config.offboard and profile.offboard_parameters is not None:
            checks |= profile.offboard_parameters(self.commanding_config.setpoint_period_s)
        self.parameters = ParameterCheck(checks, link.system_id, link.autopilot_component,
                                         bytewise=profile.param_bytewise) if checks else None
        self.records.append({"kind": "profile", "link_t": now, "t": self.decoder.autopilot_t, "name": profile.name})

    def _mode_settled(self, status: AutopilotStatus | None, now: float) -> None:
        """Hand what the mode belief now holds to the commander, if it changed."""
        self.commander.set_mode_unsettled(self.mode.unsettled, now)
        believed = self.mode.believed
        previous = self.autopilot_status
        if believed is not None and (previous is None or (previous.mode, previous.armed) != (believed.mode,
                                                                                                believed.armed)):
            kind = status or previous
            self.autopilot_status = AutopilotStatus(believed.mode, believed.armed, kind.autopilot, kind.vehicle_type)
            if believed.armed and previous is not None and not previous.armed:
                self.core.navigation = None  # armed again: send whatever the current behaviour asks for
                self._disarmed_said = False
            self.commander.on_status(self.autopilot_status, now)
        self._belief_reports(self.mode.take_reports(), now)
        self.commander.pump(now)

    def autopilot_there(self, now: float) -> bool:
        """Whether the autopilot was heard from within ``link_timeout_s`` (any of its messages)."""
        return self.last_autopilot_at is not None and now - self.last_autopilot_at <= \
            self.config.daemon.safety.link_timeout_s

    def _check_health(self, now: float) -> None:
        if self.started_at is None:
            return
        safety = self.config.daemon.safety
        problem = None
        if self.last_autopilot_at is not None and now - self.last_autopilot_at > safety.link_timeout_s:
            problem = f"autopilot silent for {now - self.last_autopilot_at:.1f} s"
        elif self.last_heartbeat_at is not None and now - self.last_heartbeat_at > safety.heartbeat_timeout_s:
            problem = f"autopilot heartbeat lost for {now - self.last_heartbeat_at:.1f} s"
        elif self.own.state == "STALE" or (self.own.state == "NONE" and now - self.started_at > safety.stale_telemetry_s):
            problem = "own-state telemetry stale"  # refused own states count as none (guardian/beliefs/own_position.py)
        if problem and self.degraded is None:
            self.degraded = problem
            self.records.append({"kind": "degraded", "link_t": now, "t": self.decoder.autopilot_t, "reason": problem})
            self._notice(f"degraded: {problem}", now, "critical")
            if safety.degraded_action == "hold" and self.advisory is None and self.profile is not None:
                self.commander.hold_now(self.decoder.autopilot_t, now, problem)
        elif problem is None and self.degraded is not None:
            self.records.append({"kind": "recovered", "link_t": now, "t": self.decoder.autopilot_t})
            self._notice("telemetry back; guardian resumes", now, "notice")
            self.degraded = None
            self.core.navigation = None  # re-send whatever the current behaviour asks for

