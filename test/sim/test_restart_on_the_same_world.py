"""A launcher restarted on a world that already ran finds the hardware as its dead predecessor left it:
the sim backends adopt the world's launcher state (/sim/launcher_joints), as the real devices keep
theirs (the Tic holds the spring energized, its command timeout latched; the Maestro keeps its last
pulses). The nodes then report it and move nothing unasked: the spring loaded WARN until detension
brings it to zero, the turning wheels ramped to a stop."""

from __future__ import annotations

import math
from typing import Any

import pytest

from speer_common.health import Level


def _params(d: dict[str, Any]) -> list[Any]:
    from rclpy.parameter import Parameter

    return [Parameter(k, value=v) for k, v in d.items()]


def test_a_restarted_preload_and_spin_adopt_the_worlds_loaded_spring_and_turning_wheels(
    ros_context: Any, executor: Any, make_node: Any, spin_until: Any
) -> None:
    from std_srvs.srv import Trigger

    from speer_launcher.nodes.preload_node import PreloadNode
    from speer_launcher.nodes.spin_node import SpinNode
    from speer_sim.backends.spin import plant_of
    from speer_sim.nodes.sim_world_node import SimWorldNode

    world = SimWorldNode(context=ros_context, parameter_overrides=_params({"tick_hz": 20.0}))
    world.world.set_preload(0.060)  # what the dead launcher left: 60 mm in the spring, wheels at speed
    world.world.set_wheels(8.0, 6.0)
    world.tick()  # the world ran on with them: once they rest, its latched launcher state says so
    world.tick()
    executor.add_node(world)
    preload = PreloadNode(context=ros_context, namespace="/launcher", parameter_overrides=_params(
        {"max_speed_steps_s": 16000.0, "max_accel_steps_s2": 64000.0, "backoff_speed_steps_s": 16000.0,
         "control_rate_hz": 20.0}))
    executor.add_node(preload)
    spin = SpinNode(context=ros_context, namespace="/launcher")
    executor.add_node(spin)

    # the spring: adopted at the world's count, holding, reported, nothing commanded
    spin_until(lambda: preload.dev.world.heard and math.isfinite(preload.ctrl.compression_m()), 10.0,
               "the preload node to read the adopted Tic")
    assert preload.ctrl.compression_m() * 1e3 == pytest.approx(60.0, abs=0.05)
    assert preload.dev.model.energized and preload.ctrl.left_loaded()
    spin_until(lambda: preload.diagnostics.health.level == Level.WARN, 5.0, "the loaded-spring WARN")
    assert "spring loaded 60.00 mm: detension required" in preload.diagnostics.health.message
    assert world.world.compression_m == pytest.approx(0.060, abs=1e-6)  # nothing moved

    # the wheels: found turning by their feedback with nothing commanded, ramped to a stop, said so
    plant = plant_of(spin)
    spin_until(lambda: plant.world is not None and plant.world.heard, 10.0, "the sim wheels to hear the world")
    assert plant.adopted and abs(plant.speeds()[0]) > 7.0
    spin_until(lambda: spin.core.found_note != "", 10.0, "the spin node to find the wheels turning")
    assert "found wheels turning at start" in spin.core.found_note
    spin_until(lambda: max(abs(w) for w in world.world.wheels) < 0.05, 15.0, "the wheels ramped to a stop")
    spin_until(lambda: spin.core.found_note.endswith("ramped to a stop"), 5.0, "the stop reported")

    # the operator's safing: detension brings the spring to zero under control, the world follows
    client = make_node("operator")
    detension = client.create_client(Trigger, "/launcher/preload/detension")
    spin_until(detension.service_is_ready, 10.0, "detension service")
    fut = detension.call_async(Trigger.Request())
    spin_until(fut.done, 30.0, "detension")
    assert fut.result().success, fut.result().message
    assert abs(preload.ctrl.compression_m()) < 2e-4 and not preload.ctrl.left_loaded()
    spin_until(lambda: world.world.compression_m < 2e-4, 5.0, "the world's spring at zero")
    spin_until(lambda: preload.diagnostics.health.level == Level.OK, 5.0, "the WARN cleared")


def test_a_launcher_started_beside_a_fresh_world_finds_nothing_to_adopt(
    ros_context: Any, executor: Any, spin_until: Any
) -> None:
    from speer_launcher.nodes.preload_node import PreloadNode
    from speer_sim.nodes.sim_world_node import SimWorldNode

    world = SimWorldNode(context=ros_context, parameter_overrides=_params({"tick_hz": 20.0}))
    executor.add_node(world)
    preload = PreloadNode(context=ros_context, namespace="/launcher")
    executor.add_node(preload)
    spin_until(lambda: preload.dev.world.heard and preload.ctrl.status is not None, 10.0, "the first Tic read")
    assert preload.dev.adopted_m == 0.0 and preload.ctrl.compression_m() == 0.0
    assert not preload.ctrl.left_loaded()


def test_the_loaded_spring_found_just_after_a_read_error_is_still_logged(ros_context: Any, capfd: Any) -> None:
    """A Tic that answers only after a few failed reads (powering up): the read errors repeat at every
    poll and are throttled, but the once-only 'found at start' must reach the operator's log even when
    it comes a poll after the last of them (rcutils writes the log to stderr: read it there)."""
    from speer_launcher.nodes.preload_node import PreloadNode

    preload = PreloadNode(context=ros_context, namespace="/launcher")
    preload.ctrl.errors.append(("BackendError", "sim Tic: powering up"))
    preload._dispatch()
    preload.ctrl.errors.append(("BackendError", "sim Tic: powering up"))
    preload._dispatch()
    preload.ctrl.errors.append(("SpringLoadedAtStart", "found at start: spring loaded 60.00 mm"))
    preload._dispatch()
    preload.destroy_node()
    err = capfd.readouterr().err
    assert err.count("]: sim Tic: powering up\n") == 1, err  # the repeat is throttled
    assert "found at start: spring loaded 60.00 mm" in err, err


def test_a_restarted_sim_rover_reports_the_heading_the_world_was_turned_to(
    ros_context: Any, executor: Any, make_node: Any, spin_until: Any
) -> None:
    from speer_sim.backends.vehicle import SimRover
    from speer_sim.nodes.sim_world_node import SimWorldNode

    world = SimWorldNode(context=ros_context, parameter_overrides=_params({"tick_hz": 20.0}))
    world.world.set_azimuth(-0.1892)  # the dead launcher had turned the rover onto its site
    world.tick()
    executor.add_node(world)
    rover = SimRover(make_node("sequencer_like"))
    # the world's state at its construction (heading 0) may arrive first: the rover follows its reports
    spin_until(lambda: rover.heading_rad() is not None and abs(rover.heading_rad() + 0.1892) < 1e-9, 10.0,
               "the sim rover to hear the world's turned heading")
    rover.turn_to(-0.05)  # its own command is the newer: reported at once
    assert rover.heading_rad() == pytest.approx(-0.05)
