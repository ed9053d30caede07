"""rosbag2's schema rules (Jazzy, ``rosbag2_storage_mcap``): a type's ``ros2msg`` text, the QoS
metadata of a channel, the stamp of a serialized message. No rclpy.

- one schema per message type, encoding ``ros2msg``, its text the installed ``.msg`` of the type
  followed by each dependency (depth first, sorted, once), each after ``\\n`` + 80 ``=`` +
  ``\\nMSG: <name as written>\\n`` (rosbag2's ``LocalMessageDefinitionSource``); the ``.msg``
  files are found through the ament index;
- channels with message encoding ``cdr`` and metadata ``offered_qos_profiles`` (a YAML list in
  the Jazzy string style, ``history: keep_last`` ...).
"""
from __future__ import annotations

import importlib
import re
import struct
from pathlib import Path

import yaml

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
DELIMITER = "=" * 80
INFINITE = {"sec": 9223372036, "nsec": 854775807}


class BagError(Exception):
    """A bag that cannot be read or written; the message is one line for the user."""


def _msg_path(type_name: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    parts = type_name.split("/")
    if len(parts) == 2:
        pkg, ns, name = parts[0], "msg", parts[1]
    elif len(parts) == 3:
        pkg, ns, name = parts
    else:
        raise BagError(f"message type name {type_name!r} not understood")
    try:
        share = get_package_share_directory(pkg)
    except PackageNotFoundError:
        raise BagError(f"no installed package {pkg} for {type_name}") from None
    path = Path(share) / ns / f"{name}.msg"
    if not path.is_file():
        raise BagError(f"no .msg definition installed for {type_name} ({path})")
    return path


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` text rosbag2 stores for ``type_name`` (e.g. ``parkact_msgs/msg/Current``)."""
    seen: set[str] = set()

    def dependencies(text: str, package: str) -> list[str]:
        deps = set()
        for m in _FIELD_TYPE.finditer(text):
            t = m.group(1)
            if t in PRIMITIVES:
                continue
            deps.add(t if "/" in t else f"{package}/{t}")
        return sorted(deps)

    def append(name: str) -> str:
        text = _msg_path(name).read_text()
        out = text
        for dep in dependencies(text, name.split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{DELIMITER}\nMSG: {dep}\n" + append(dep)
        return out

    return append(type_name)


def first_field_is_stamp(definition: str) -> bool:
    """True when a message's CDR starts with a ``builtin_interfaces/Time`` (a Header or a stamp)."""
    for line in definition.split(DELIMITER)[0].splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line:          # blank, comment, or a constant (TYPE NAME=VALUE)
            continue
        return line.split()[0] in ("std_msgs/Header", "Header", "builtin_interfaces/Time")
    return False


def stamp_ns(cdr: bytes) -> int | None:
    """The leading ``Time`` of a CDR payload (sec int32, nanosec uint32), in ns."""
    if len(cdr) < 12:
        return None
    fmt = "<iI" if cdr[1] == 1 else ">iI"
    sec, nsec = struct.unpack_from(fmt, cdr, 4)
    return sec * 1_000_000_000 + nsec


def qos_yaml(profiles) -> str:
    """``offered_qos_profiles``: rclpy QoSProfiles -> the YAML rosbag2 (Jazzy) writes."""
    def dur(d):
        ns = d.nanoseconds
        if ns <= 0 or ns >= INFINITE["sec"] * 1_000_000_000:
            return dict(INFINITE)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
    items = []
    for q in profiles:
        items.append({
            "history": q.history.name.lower(), "depth": int(q.depth),
            "reliability": q.reliability.name.lower(), "durability": q.durability.name.lower(),
            "deadline": dur(q.deadline), "lifespan": dur(q.lifespan),
            "liveliness": q.liveliness.name.lower(), "liveliness_lease_duration": dur(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)})
    return yaml.safe_dump(items, sort_keys=False).strip() if items else ""




def import_type(type_name: str):
    """The Python message class of ``pkg/msg/Name`` (ImportError, AttributeError if absent)."""
    pkg, ns, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
