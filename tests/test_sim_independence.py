"""The simulator is guardian's test oracle: it must state each firmware's numbers itself.

If sim/ imported guardian's mode tables or command rules, a wrong mode number in guardian would be wrong in the
simulated autopilot too, and every test would pass. Conversions of units and the link machinery may be shared;
what a firmware's numbers mean may not.
"""

import ast
from pathlib import Path

SIM = Path(__file__).resolve().parent.parent / "sim"
#: guardian modules that hold a firmware's mode numbers or command rules.
FIRMWARE_KNOWLEDGE = ("guardian.mavlink.profiles", "guardian.mavlink.commander",
                      "guardian.mavlink.commands")


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def test_no_sim_module_imports_a_mode_table_or_command_rule_from_guardian():
    offenders = {
        f"{path.relative_to(SIM.parent)}: {name}"
        for path in sorted(SIM.rglob("*.py"))
        for name in imported_modules(path)
        if any(name == known or name.startswith(known + ".") for known in FIRMWARE_KNOWLEDGE)
    }
    assert offenders == set()
    assert len(list(SIM.rglob("*.py"))) > 10  # it looked at the simulator


def test_the_sims_rover_modes_agree_with_guardians_profile():
    """Both copies, each written from ArduPilot's Rover/mode.h: they must agree, or one of them is wrong."""
    from guardian.mavlink.profiles.ardupilot_rover import RoverMode as GuardianRoverMode
    from sim.ardupilot_rover import RoverMode as SimRoverMode

    assert {m.name: int(m) for m in SimRoverMode} == {m.name: int(m) for m in GuardianRoverMode}
