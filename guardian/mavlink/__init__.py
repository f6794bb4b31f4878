"""MAVLink conventions shared by guardian and the simulator's MAVLink side.

``units``: one function per unit conversion at the MAVLink edge (degE7, mm,
cm, cdeg, geodetic <-> local NED). ``ardupilot``: what an ArduPilot Rover
autopilot expects and reports (mode numbers, type masks, magic values).
Nothing here does I/O or reads a clock.
"""
