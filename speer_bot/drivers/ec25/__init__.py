"""Quectel EC25 LTE modem (Sixfab HAT): AT parser, `ec25_serial` and `sim` backends.

bot_node reads signal and registration with `MODEM_BACKENDS.create(name, **params)` and
`read_status()`; the emulator is `python -m speer_sim.emulators.ec25`.
"""
