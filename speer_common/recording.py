"""MCAP recordings with ros2msg schemas, the storage format rosbag2 and Foxglove read natively.

Why here: the sim mission and a real mission on the Pi record the same way. Messages are written as
the CDR bytes the middleware delivered (no re-serialisation), each channel with the concatenated
`.msg` definition rosbag2 writes (main type, then every nested type after a line of 80 '='), so
`ros2 bag info`, Foxglove and mcap-ros2-support decode them without our package installed.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

PRIMITIVES = frozenset(
    ("bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
     "int64", "uint64", "string", "wstring")
)
SEPARATOR = "=" * 80


class RecordingError(RuntimeError):
    """The recording cannot be written (directory missing or not writable, unknown message type)."""


def _share_dirs() -> list[Path]:
    import os

    dirs = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share")
    return dirs


def _msg_file(pkg: str, name: str) -> Path:
    for share in _share_dirs():
        candidate = share / pkg / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate
    raise RecordingError(f"no definition of {pkg}/msg/{name} on AMENT_PREFIX_PATH")


def _field_types(text: str, pkg: str) -> list[str]:
    """Nested (non-primitive) types a .msg text uses, as 'pkg/Name' (constants are primitives)."""
    out = []
    for raw in text.splitlines():
        parts = raw.split("#", 1)[0].split()
        if len(parts) < 2:
            continue
        base = re.sub(r"\[.*\]$", "", parts[0])  # arrays: T[], T[3], T[<=3]
        base = re.sub(r"<=\d+$", "", base)  # bounded strings: string<=10
        if base in PRIMITIVES:
            continue
        if "/" in base:
            p, n = base.split("/")[0], base.split("/")[-1]
            out.append(f"{p}/{n}")
        else:
            out.append(f"{pkg}/{base}")
    return out


def message_definition(type_name: str) -> str:
    """rosbag2's ros2msg schema text for 'pkg/msg/Name' (or 'pkg/Name')."""
    parts = type_name.split("/")
    pkg, name = parts[0], parts[-1]
    main = _msg_file(pkg, name).read_text()
    seen: set[str] = set()
    order: list[str] = []
    stack = _field_types(main, pkg)
    while stack:
        dep = stack.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dp, dn = dep.split("/")
        text = _msg_file(dp, dn).read_text()
        order.append(f"{SEPARATOR}\nMSG: {dep}\n{text}")
        stack.extend(_field_types(text, dp))
    return "\n".join([main.rstrip("\n"), *order]) + "\n"


class McapRecorder:
    """Append CDR messages to an MCAP file; channels and schemas are registered on first use."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh: BinaryIO = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise RecordingError(f"cannot write the recording {self.path}: {exc.strerror}") from exc
        self._writer = Writer(self._fh, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="speer")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add_channel(self, topic: str, type_name: str) -> None:
        if topic in self._channels:
            return
        if type_name not in self._schemas:
            data = message_definition(type_name).encode()
            self._schemas[type_name] = self._writer.register_schema(name=type_name, encoding="ros2msg", data=data)
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name]
        )
        self.counts[topic] = 0

    def add(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        if self.closed:
            return
        self.add_channel(topic, type_name)
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        self._writer.add_message(
            channel_id=self._channels[topic],
            log_time=int(log_time_ns),
            data=bytes(cdr),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=seq,
        )
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the file (summary and index); what was recorded is kept even after an abort."""
        if self.closed:
            return
        self.closed = True
        self._writer.finish()
        self._fh.close()
