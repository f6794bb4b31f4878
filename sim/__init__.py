"""The bundled kinematic world: a Jackal-like delivery rover and a pursuing drone.

Sans-I/O and seeded: ``World(config).initial(scenario)`` and
``World.step(state, control, rng)``. Nothing here imports ``guardian``.
"""
