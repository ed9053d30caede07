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




_INCLUDE = re.compile(r'^#include "([^"]+)\.idl"', re.M)
#: the message types rosidl makes for an action's topics: type name suffix -> its IDL struct body
_ACTION_TOPIC_TYPES = {"_FeedbackMessage": "unique_identifier_msgs::msg::UUID goal_id;\n      "
                                           "{pkg}::action::{name}_Feedback feedback;"}


def _idl_text(resource: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    pkg, rest = resource.split("/", 1)
    try:
        path = Path(get_package_share_directory(pkg)) / f"{rest}.idl"
    except PackageNotFoundError:
        raise BagError(f"no installed package {pkg} for {resource}") from None
    if not path.is_file():
        raise BagError(f"no .idl definition installed for {resource} ({path})")
    return path.read_text()


def idl_definition(type_name: str) -> str:
    """The ``ros2idl`` text rosbag2 stores for a type without a ``.msg`` (an action's feedback
    message): each IDL definition after a line of 80 ``=`` and ``IDL: <name>``, the type's own
    first, then every ``#include`` it needs (depth first, once). An action topic's type (e.g.
    ``pkg/action/Shift_FeedbackMessage``) is the struct rosidl makes for it, written out here,
    followed by the action's ``.idl`` and what that includes. (``#include`` lines are left out of
    the texts: each dependency is there as a definition of its own.)"""
    pkg, ns, name = type_name.split("/")
    parts, seen = [], set()

    def add(resource: str, text: str) -> None:
        seen.add(resource)
        # the #include lines name what follows as definitions of their own; without them the text
        # is plain IDL for a reader with no preprocessor (rosbags parses each definition alone)
        parts.append(f"{DELIMITER}\nIDL: {resource}\n{_INCLUDE.sub('', text).strip()}\n")
        for dep in _INCLUDE.findall(text):
            if dep not in seen:
                add(dep, _idl_text(dep))
    for suffix, body in _ACTION_TOPIC_TYPES.items():
        if ns == "action" and name.endswith(suffix):
            action = name[: -len(suffix)]
            struct_text = (f'#include "unique_identifier_msgs/msg/UUID.idl"\n#include "{pkg}/action/{action}.idl"\n\n'
                           f"module {pkg} {{\n  module action {{\n    struct {name} {{\n      "
                           f"{body.format(pkg=pkg, name=action)}\n    }};\n  }};\n}};\n")
            add(type_name, struct_text)
            return "".join(parts)
    add(type_name, _idl_text(type_name))
    return "".join(parts)


def schema_for(type_name: str) -> tuple[str, str]:
    """``(encoding, text)`` of a type's schema, as rosbag2 chooses: ``ros2msg`` where a ``.msg``
    is installed, else ``ros2idl``."""
    try:
        return "ros2msg", message_definition(type_name)
    except BagError:
        return "ros2idl", idl_definition(type_name)


def import_type(type_name: str):
    """The Python message class of ``pkg/msg/Name`` or of an action topic's type
    (``pkg/action/Name_FeedbackMessage``): ImportError, AttributeError if absent."""
    pkg, ns, name = type_name.split("/")
    module = importlib.import_module(f"{pkg}.{ns}")
    if ns == "action" and name.endswith("_FeedbackMessage"):
        return getattr(module, name[: -len("_FeedbackMessage")]).Impl.FeedbackMessage
    return getattr(module, name)
