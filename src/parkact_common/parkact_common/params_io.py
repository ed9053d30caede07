"""Read ROS 2 parameter files into plain nested dicts, and merge them.

The nodes take ``--ros-args --params-file FILE``; the physics core and the CLI read the
very same files, so a number lives in one place (``config/``). A file holds
``NODE: {ros__parameters: {...}}`` (or the ``/**`` wildcard); later files override
earlier ones key by key.
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml


class ParameterError(ValueError):
    """A parameter is missing, of the wrong type or out of its range; names the parameter."""


def deep_merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict:
    """Return ``base`` updated recursively with ``override`` (neither is modified)."""
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def read_ros_params(path: str | Path, node_name: str) -> dict:
    """The ``ros__parameters`` of ``node_name`` (and of ``/**``) in one params file."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"parameter file {path} is not valid YAML: {exc}") from None
    if not isinstance(doc, Mapping):
        raise ParameterError(f"parameter file {path}: expected a mapping of node names")
    found = {}
    for key in ("/**", node_name, "/" + node_name):
        section = doc.get(key)
        if section is None:
            continue
        if not isinstance(section, Mapping) or not isinstance(section.get("ros__parameters", {}), Mapping):
            raise ParameterError(f"parameter file {path}: '{key}' needs a 'ros__parameters' mapping")
        found = deep_merge(found, section.get("ros__parameters") or {})
    return found


def load_params(files: Iterable[str | Path], node_name: str, overrides: Mapping | None = None) -> dict:
    """Merge the parameters of ``node_name`` from ``files`` (in order), then ``overrides``."""
    merged: dict = {}
    for f in files:
        merged = deep_merge(merged, read_ros_params(f, node_name))
    if overrides:
        merged = deep_merge(merged, overrides)
    return merged


def flatten(params: Mapping[str, Any], prefix: str = "") -> dict:
    """Nested dict -> ``{"a.b.c": value}``, the names ROS 2 gives nested parameters."""
    out = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def unflatten(flat: Mapping[str, Any]) -> dict:
    """``{"a.b.c": value}`` -> nested dict (inverse of :func:`flatten`)."""
    out: dict = {}
    for name, value in flat.items():
        node = out
        *parents, leaf = name.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


#: while :func:`recorded_ranges` runs: every range a :class:`Reader` checks, by dotted name
_RANGES: list[dict] = []


def recorded_ranges(parse, raw: Mapping) -> dict[str, tuple[float, float]]:
    """Parse ``raw`` with ``parse`` (a typed parameter parser built on :class:`Reader`) and
    return the closed range ``(lo, hi)`` it checked each number against, by dotted name: the
    typed parameters are the one place a range is written, and a ROS parameter descriptor
    takes it from there."""
    _RANGES.append({})
    try:
        parse(raw)
        return _RANGES[-1]
    finally:
        _RANGES.pop()


def yaml_comments(path: str | Path, node_name: str) -> dict[str, str]:
    """The trailing comment of each ``key: value  # comment`` line under ``node_name``'s
    ``ros__parameters`` in a params file, by dotted name (comments on the lines right below a
    key continue it): the parameter files are where a parameter is explained, and a ROS
    parameter descriptor shows it (``ros2 param describe``)."""
    out: dict[str, str] = {}
    stack: list[tuple[int, str]] = []          # (indent, key) of the enclosing mappings
    inside = False
    last = None
    for line in Path(path).read_text().splitlines():
        stripped = line.strip()
        if not stripped:
            continue
        indent = len(line) - len(line.lstrip())
        if stripped.startswith("#"):
            if last is not None and indent > last[1]:
                out[last[0]] = (out.get(last[0], "") + " " + stripped.lstrip("# ")).strip()
            continue
        key, sep, rest = stripped.partition(":")
        if not sep:
            continue
        while stack and stack[-1][0] >= indent:
            stack.pop()
        stack.append((indent, key.strip()))
        names = [k for _, k in stack]
        if len(names) >= 2 and names[0] == node_name and names[1] == "ros__parameters":
            inside = True
        elif indent == 0:
            inside = False
        value, _, comment = rest.partition(" #")
        if inside and len(names) > 2:
            dotted = ".".join(names[2:])
            last = (dotted, indent)
            if comment.strip():
                out[dotted] = comment.strip()
    return out


class Reader:
    """Typed, range-checked access to a nested parameter dict; errors name the parameter.

    ``section`` is a dotted prefix used in the error messages (e.g. ``"motor"``).
    """

    def __init__(self, params: Mapping[str, Any], section: str = ""):
        self._params = params
        self._section = section

    def _record(self, key: str, lo: float, hi: float) -> None:
        if _RANGES:
            _RANGES[-1][self._name(key)] = (lo, hi)

    def _name(self, key: str) -> str:
        return f"{self._section}.{key}" if self._section else key

    def sub(self, key: str) -> "Reader":
        value = self._params.get(key)
        if not isinstance(value, Mapping):
            raise ParameterError(f"parameter group '{self._name(key)}' is missing or not a mapping")
        return Reader(value, self._name(key))

    def has(self, key: str) -> bool:
        return isinstance(key, str) and key in self._params

    def keys(self):
        return self._params.keys()

    def raw(self, key: str):
        if key not in self._params:
            raise ParameterError(f"parameter '{self._name(key)}' is missing")
        return self._params[key]

    def number(self, key: str, lo: float = -float("inf"), hi: float = float("inf"),
               lo_open: bool = False, hi_open: bool = False) -> float:
        """A finite float in [lo, hi] (open ends where asked)."""
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"parameter '{self._name(key)}' must be a number, got {value!r}")
        self._record(key, lo, hi)
        value = float(value)
        if value != value or value in (float("inf"), float("-inf")):
            raise ParameterError(f"parameter '{self._name(key)}' must be finite, got {value}")
        bad_lo = value <= lo if lo_open else value < lo
        bad_hi = value >= hi if hi_open else value > hi
        if bad_lo or bad_hi:
            lb = "(" if lo_open else "["
            rb = ")" if hi_open else "]"
            raise ParameterError(
                f"parameter '{self._name(key)}' = {value:g} is outside its range {lb}{lo:g}, {hi:g}{rb}")
        return value

    def positive(self, key: str) -> float:
        return self.number(key, 0.0, lo_open=True)

    def fraction(self, key: str) -> float:
        """An efficiency or ratio in (0, 1]."""
        return self.number(key, 0.0, 1.0, lo_open=True)

    def integer(self, key: str, lo: int, hi: int) -> int:
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"parameter '{self._name(key)}' must be an integer, got {value!r}")
        self._record(key, lo, hi)
        if not lo <= value <= hi:
            raise ParameterError(f"parameter '{self._name(key)}' = {value} is outside its range [{lo}, {hi}]")
        return value

    def boolean(self, key: str) -> bool:
        value = self.raw(key)
        if not isinstance(value, bool):
            raise ParameterError(f"parameter '{self._name(key)}' must be true or false, got {value!r}")
        return value

    def choice(self, key: str, options) -> str:
        value = self.raw(key)
        if value not in options:
            raise ParameterError(
                f"parameter '{self._name(key)}' = {value!r} is not one of {', '.join(map(str, options))}")
        return value

    def gears(self, key: str) -> tuple:
        """A list of gear names (``[P, notP]``, ``[P, R, N, D]``): the gears an actuator offers."""
        from .codes import parse_gear_list
        try:
            return parse_gear_list(self.raw(key))
        except ValueError as exc:
            raise ParameterError(f"parameter '{self._name(key)}' {exc}") from None

    def numbers(self, key: str, min_len: int = 1) -> list[float]:
        value = self.raw(key)
        if not isinstance(value, (list, tuple)) or len(value) < min_len:
            raise ParameterError(f"parameter '{self._name(key)}' must be a list of at least {min_len} numbers")
        out = []
        for k, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or abs(v) == float("inf"):
                raise ParameterError(f"parameter '{self._name(key)}[{k}]' must be a finite number, got {v!r}")
            out.append(float(v))
        return out


def parse_override(items: Iterable[str], nodes: Iterable[str]) -> dict:
    """``NODE:dotted.name=VALUE`` strings (VALUE in YAML) as nested overrides per node,
    ``{node: {...}}``; ParameterError says which one is malformed."""
    nodes = tuple(nodes)
    out: dict = {}
    for kv in items:
        key, sep, value = kv.partition("=")
        node, colon, dotted = key.partition(":")
        if not sep or not colon or node not in nodes or not dotted:
            raise ParameterError(f"{kv!r}: expected NODE:dotted.name=VALUE (NODE one of {', '.join(nodes)})")
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ParameterError(f"{kv!r}: the value is not YAML: {exc}") from None
        out = deep_merge(out, {node: unflatten({dotted: parsed})})
    return out
