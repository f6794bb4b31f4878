"""MAVLink conventions shared by guardian and the simulator's MAVLink side.

``units``: one function per unit conversion at the MAVLink edge (degE7, mm,
cm, cdeg, geodetic <-> local NED). ``profiles``: one command profile per
firmware (``ardupilot_rover``, ``px4_rover``: mode numbers, type masks, magic
values, what each expects and reports). Nothing here does I/O or reads a clock.
"""
