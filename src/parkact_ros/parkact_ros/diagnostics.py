"""``/diagnostics`` messages of the parkact nodes."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def diagnostics(node, name: str, level: int, message: str, values, hardware_id: str = "") -> DiagnosticArray:
    """A one-status ``DiagnosticArray`` stamped now; ``values`` are (key, value) pairs."""
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    status = DiagnosticStatus(name=name, level=level, message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values]
    arr.status = [status]
    return arr
