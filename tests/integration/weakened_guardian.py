"""``guardian`` with one belief protection switched off, for test_forged_live.py to see its case fail.

    python tests/integration/weakened_guardian.py identity|mode|battery|signing run ...

Each is the old behaviour the protection replaced, patched in this process only (a test cannot
monkeypatch the daemon it starts):

- identity: every HEARTBEAT's claim of what the autopilot is, believed (one claiming another type
  made guardian advisory);
- mode: a mode guardian did not ask for, believed from one HEARTBEAT (one claiming MANUAL: "a person
  took over", guardian stands back);
- battery: any battery level, believed;
- signing: a signed stream's timestamp kept even from a packet whose signature is wrong, as pymavlink's
  check_signature does (the 2**48 - 1 poison makes every genuine packet a replay).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def without_identity() -> None:
    from guardian.beliefs.identity import IdentityBelief

    observe = IdentityBelief.observe
    IdentityBelief.observe = lambda self, identity, now: observe(self, identity, now) or True


def without_mode() -> None:
    from guardian.beliefs.mode import ModeBelief

    ModeBelief.candidate_confirmed = lambda self, reading, now: reading is None or reading == self.candidate
    heartbeat = ModeBelief.heartbeat

    def believed_at_once(self, reading, now):
        heartbeat(self, reading, now)
        if self.state == "CHANGING":
            self.fire("tick", None, now)  # confirmed there and then, not at the next poll

    ModeBelief.heartbeat = believed_at_once


def without_battery() -> None:
    from guardian.beliefs.battery import BatteryBelief

    BatteryBelief.plausible = lambda self, source, pct, now: True


def without_signing_order() -> None:
    from guardian.mavlink import signing

    check = signing.SigningState.check

    def stored_first(self, packet, msg_id, system, component, signed, *args, **kwargs):
        verdict = check(self, packet, msg_id, system, component, signed, *args, **kwargs)
        if signed and verdict == signing.BAD_SIGNATURE:
            link_id, timestamp = signing.signature_fields(packet)
            stream = (system, component, link_id)
            if stream in self.streams:
                self.streams[stream] = max(self.streams[stream], timestamp)
        return verdict

    signing.SigningState.check = stored_first


WEAKEN = {"identity": without_identity, "mode": without_mode, "battery": without_battery,
          "signing": without_signing_order}

if __name__ == "__main__":
    protection = sys.argv.pop(1)
    WEAKEN[protection]()
    print(f"weakened guardian: the {protection} protection is off", file=sys.stderr)
    from guardian.cli import main

    sys.argv[0] = "guardian"
    main()
