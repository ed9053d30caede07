"""A node's ROS parameters declared from its typed parameters, and ``ros2 param set`` checked
by them.

The parameter file (``config/NODE.yaml``) gives every name, its default and, in its comments,
what it is; the typed parser of the core (``parse_plant_params``, ``parse_controller_params``,
built on :class:`parkact_common.params_io.Reader`) gives every range. :class:`TypedParameters`
declares each parameter with a descriptor carrying both (``ros2 param describe``), read-only
unless the node says it can take a new value while running. A set is validated by the same
parser against all the other current values: refused with the parser's reason, or handed to the
node's ``apply`` once rclpy has stored it.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Iterable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult

from parkact_common.params_io import ParameterError, flatten, load_params, recorded_ranges, unflatten, yaml_comments

#: the clock is the plant's (lockstep publishes /clock) or the wall's: a node does not switch it
CLOCK_REASON = ("use_sim_time is fixed for a parkact node's life: the controller and selector run on the "
                "measurements' stamps, the plant owns the clock; restart the stack to change the timing")


class TypedParameters:
    """Declare ``node``'s parameters and validate every later set.

    Parameters
    ----------
    node : rclpy.node.Node
    node_name : str
        Its section in the parameter files.
    files : list of Path
        The node's parameter file first (defaults and comments), then any others whose values
        are defaults too (the plant takes ``control_period_s`` from the controller's file).
    parse : callable
        ``parse(nested dict) -> typed``; raises ``ParameterError`` naming the bad parameter.
    tunable : iterable of str
        Names, or prefixes ending in ``.``, that may change while the node runs; every other
        parameter is read-only (a change needs a restart).
    apply : callable, optional
        ``apply(typed, changed_names)`` after an accepted set.
    extra_defaults : dict, optional
        Nested defaults not in ``files``.
    """

    def __init__(self, node, node_name: str, files: Iterable[Path], parse: Callable[[dict], Any],
                 tunable: Iterable[str] = (), apply: Callable[[Any, list[str]], None] | None = None,
                 extra_defaults: dict | None = None):
        files = list(files)
        self.node = node
        self.parse = parse
        self.apply = apply
        self.tunable = tuple(tunable)
        defaults = load_params(files, node_name, extra_defaults)
        ranges = recorded_ranges(parse, defaults)
        comments = yaml_comments(files[0], node_name)
        self.names = []
        for name, value in flatten(defaults).items():
            self.names.append(name)
            node.declare_parameter(name, value, self._descriptor(name, value, comments.get(name, ""),
                                                                 ranges.get(name)))
        self._accepted = None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

    def is_tunable(self, name: str) -> bool:
        return any(name == t or (t.endswith(".") and name.startswith(t)) for t in self.tunable)

    def _descriptor(self, name: str, value, comment: str, bounds) -> ParameterDescriptor:
        d = ParameterDescriptor(name=name, description=comment or name, read_only=not self.is_tunable(name),
                                dynamic_typing=True)
        if bounds is not None:
            lo, hi = bounds
            if isinstance(value, bool):
                pass
            elif isinstance(value, int) and isinstance(lo, int) and isinstance(hi, int):
                d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
            elif math.isfinite(lo) and math.isfinite(hi):
                d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
            else:
                d.additional_constraints = (f">= {lo:g}" if math.isfinite(lo) else "") + \
                                           (f"<= {hi:g}" if math.isfinite(hi) else "")
        if d.read_only:
            d.additional_constraints = (d.additional_constraints + "; " if d.additional_constraints else "") + \
                "read-only: set it in the parameter file and restart the node"
        return d

    def values(self, changed: dict | None = None) -> dict:
        """The current values as a nested dict, with ``changed`` ({name: value}) in place."""
        flat = {n: self.node.get_parameter(n).value for n in self.names}
        flat.update(changed or {})
        return unflatten(flat)

    def typed(self):
        """The current values, parsed (``ParameterError`` names a bad one)."""
        return self.parse(self.values())

    def _validate(self, params) -> SetParametersResult:
        changed = {}
        for p in params:
            if p.name == "use_sim_time":
                return SetParametersResult(successful=False, reason=CLOCK_REASON)
            if p.name in self.names:
                changed[p.name] = p.value
        if not changed:
            return SetParametersResult(successful=True)
        try:
            self._accepted = (self.parse(self.values(changed)), sorted(changed))
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=f"{', '.join(sorted(changed))}: {exc}")
        return SetParametersResult(successful=True)

    def _applied(self, params) -> None:
        accepted, self._accepted = self._accepted, None
        if accepted is not None and self.apply is not None:
            self.apply(*accepted)
