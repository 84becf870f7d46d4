"""What the launcher, the bot and the simulated world all use.

Node scaffolding (backend registry, parameters, diagnostics, health, run_node, errors, config
paths) and the data contract between them (plan dataclasses, RASP motor files, config loading).
Nothing here imports speer_launcher, speer_bot or speer_sim.
"""
