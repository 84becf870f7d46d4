"""The launcher graph as data: which nodes, which class and executable, which backend, which params.

Pure (no rclpy): `load_graph()` reads config/bringup.yaml (or a given file), checks every entry and
every backend name against the node's known backends when it starts. Why one file: a bench engineer
swaps one device to its real backend (`-b rangefinder=sf11_serial`) without touching the others,
and the composed and the separate-process bring-up read the same description.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from speer_common.composed_executor import EXECUTORS
from speer_common.errors import StartupError
from speer_common.paths import config_dir


class GraphError(StartupError):
    """The bring-up description is malformed (unknown key, missing class, unknown node)."""


@dataclass(frozen=True)
class NodeEntry:
    name: str  # key in the file, e.g. "rangefinder"
    cls: str  # "module:Class" of the rclpy Node subclass (composition)
    executable: str  # `ros2 run speer <executable>` (separate processes)
    backend: str = ""  # "" = the node has no backend parameter
    params_file: str = ""  # YAML params file, relative to the config dir
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Graph:
    namespace: str
    executor_threads: int
    nodes: tuple[NodeEntry, ...]
    executor: str = "events"  # speer_common/composed_executor.py: events | threads

    def names(self) -> list[str]:
        return [n.name for n in self.nodes]


ENTRY_KEYS = {"class", "executable", "backend", "params_file", "parameters", "enabled"}


def load_graph(
    path: str | Path | None = None,
    backends: dict[str, str] | None = None,
    params: dict[str, dict[str, Any]] | None = None,
) -> Graph:
    """Read the bring-up file; `backends` overrides per-node backends (name -> backend), `params`
    adds or overrides per-node parameters (name -> {key: value})."""
    p = Path(path) if path else config_dir() / "bringup.yaml"
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise GraphError(f"cannot read bring-up file {p}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise GraphError(f"bring-up file {p} is not valid YAML: {exc}") from exc
    if not isinstance(data, dict) or not isinstance(data.get("nodes"), dict):
        raise GraphError(f"bring-up file {p}: needs a 'nodes:' mapping")
    backends = dict(backends or {})
    params = dict(params or {})
    unknown = (set(backends) | set(params)) - set(data["nodes"])
    if unknown:
        raise GraphError(f"override for unknown node(s) {sorted(unknown)}; nodes: {', '.join(data['nodes'])}")
    entries = []
    for name, raw in data["nodes"].items():
        if not isinstance(raw, dict):
            raise GraphError(f"bring-up file {p}: node {name!r} must be a mapping")
        extra = set(raw) - ENTRY_KEYS
        if extra:
            raise GraphError(f"bring-up file {p}: node {name!r} has unknown keys {sorted(extra)}")
        if not raw.get("enabled", True):
            continue
        for key in ("class", "executable"):
            if not isinstance(raw.get(key), str) or (key == "class" and ":" not in raw[key]):
                raise GraphError(
                    f"bring-up file {p}: node {name!r} needs '{key}'" + (" as module:Class" if key == "class" else "")
                )
        node_params = raw.get("parameters") or {}
        if not isinstance(node_params, dict):
            raise GraphError(f"bring-up file {p}: node {name!r} parameters must be a mapping")
        entries.append(
            NodeEntry(
                name=name,
                cls=raw["class"],
                executable=raw["executable"],
                backend=str(backends.get(name, raw.get("backend", "")) or ""),
                params_file=str(raw.get("params_file", "") or ""),
                parameters={**node_params, **params.get(name, {})},
            )
        )
    # The link node has no device of its own, but it holds the key that arms the bot: it must know when
    # the launcher it serves drives real hardware, to refuse the committed test key there.
    real = ",".join(f"{e.name}={e.backend}" for e in entries if e.backend and e.backend != "sim")
    entries = [
        replace(e, parameters={"real_backends": real, **e.parameters}) if e.name == "ground_link" and real else e
        for e in entries
    ]
    threads = data.get("executor_threads", 8)
    if not isinstance(threads, int) or not 2 <= threads <= 64:
        raise GraphError(f"bring-up file {p}: executor_threads must be an integer in [2, 64], got {threads!r}")
    executor = data.get("executor", "events")
    if executor not in EXECUTORS:
        raise GraphError(f"bring-up file {p}: executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    ns = data.get("namespace", "launcher")
    if not isinstance(ns, str) or not ns.strip("/"):
        raise GraphError(f"bring-up file {p}: namespace must be a non-empty string")
    return Graph("/" + ns.strip("/"), threads, tuple(entries), executor)


def ros_args(entry: NodeEntry, graph: Graph, use_sim_time: bool) -> list[str]:
    """--ros-args for one node: namespace, the params file's values, backend and parameters (both
    modes use them; later -p win). The params file is read here and passed as -p: rcl matches a
    file's bare node-name key only in the root namespace, and the graph runs in /launcher."""
    args = ["--ros-args", "-r", f"__ns:={graph.namespace}"]
    if entry.params_file:
        for key, value in file_parameters(entry).items():
            args += ["-p", f"{key}:={_param_text(value)}"]
    if entry.backend:
        args += ["-p", f"backend:={entry.backend}"]
    for key, value in entry.parameters.items():
        args += ["-p", f"{key}:={_param_text(value)}"]
    if use_sim_time:
        args += ["-p", "use_sim_time:=true"]
    return args


def file_parameters(entry: NodeEntry) -> dict[str, Any]:
    """The node's ros__parameters from its params file (nested keys joined with dots)."""
    f = Path(entry.params_file)
    path = f if f.is_absolute() else config_dir() / f
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise GraphError(f"node {entry.name}: cannot read params file {path}: {exc}") from exc
    sections = (
        [v for v in data.values() if isinstance(v, dict) and "ros__parameters" in v] if isinstance(data, dict) else []
    )
    if len(sections) != 1:
        raise GraphError(f"node {entry.name}: params file {path} needs exactly one '<node>: ros__parameters:' section")
    out: dict[str, Any] = {}

    def flatten(prefix: str, d: dict[str, Any]) -> None:
        for k, v in d.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, dict):
                flatten(key, v)
            else:
                out[key] = v

    flatten("", sections[0]["ros__parameters"] or {})
    return out


def _param_text(value: Any) -> str:
    """A -p value rcl parses back to the same type: strings quoted (an empty or numeric-looking
    string stays a string), lists in YAML flow style."""
    import json

    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | dict):
        return yaml.safe_dump(value, default_flow_style=True).strip()
    return str(value)
