"""package.xml files are valid for catkin_pkg (what colcon and rosdep parse) and say what we need."""

from __future__ import annotations

from pathlib import Path

from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parent.parent


def test_speer_package_xml_is_valid_format_3_ament_python() -> None:
    pkg = parse_package(str(REPO / "package.xml"))
    pkg.validate()
    assert pkg.name == "speer" and pkg.package_format == 3
    assert pkg.get_build_type() == "ament_python"
    exec_deps = {d.name for d in pkg.exec_depends}
    assert {"rclpy", "sensor_msgs", "diagnostic_msgs", "python3-numpy", "python3-serial"} <= exec_deps
    assert "speer_msgs" in {d.name for d in pkg.build_depends} & exec_deps
    assert {"python3-pytest"} <= {d.name for d in pkg.test_depends}


def test_speer_msgs_package_xml_is_an_interface_package() -> None:
    pkg = parse_package(str(REPO / "msg_defs" / "package.xml"))
    pkg.validate()
    assert pkg.name == "speer_msgs" and pkg.get_build_type() == "ament_cmake"
    assert "rosidl_interface_packages" in {g.name for g in pkg.member_of_groups}
    assert "rosidl_default_generators" in {d.name for d in pkg.buildtool_depends}


def test_every_interface_file_is_built_and_every_field_documented() -> None:
    cmake = (REPO / "msg_defs" / "CMakeLists.txt").read_text()
    files = sorted(p for d in ("msg", "srv", "action") for p in (REPO / "msg_defs" / d).iterdir())
    assert files
    for path in files:
        assert f'"{path.parent.name}/{path.name}"' in cmake, f"{path.name} not in rosidl_generate_interfaces"
        for line in path.read_text().splitlines():
            text = line.strip()
            if not text or text.startswith("#") or text == "---" or "=" in text.split("#")[0]:
                continue
            ftype, fname = text.split()[:2]
            if ftype in ("bool", "string") or ftype.startswith(("std_msgs/Header", "sensor_msgs/", "builtin_")):
                continue
            if ftype in ("InhibitState", "BotFlightState", "LandingSite", "LaunchSolution", "IgnitionPlan"):
                continue
            assert "#" in line, f"{path.name}: field {fname} has no unit/frame comment"


def test_ray_cast_srv_states_the_frame_the_server_answers_in() -> None:
    """RayCast.srv said "launch frame" while sim_world_node casts in its terrain frame (the launch
    frame turned by the launcher's azimuth): a sensor backend following the comment would cast
    wrong rays at any azimuth but 0."""
    from speer_sim.nodes.sim_world_node import TERRAIN_FRAME

    text = (REPO / "msg_defs" / "srv" / "RayCast.srv").read_text()
    fields = [line for line in text.splitlines() if line.split() and line.split()[0].startswith("geometry_msgs/")]
    assert len(fields) == 3 and all(f"{TERRAIN_FRAME} frame" in line for line in fields)
    assert "launch frame," not in text and "azimuth" in text
