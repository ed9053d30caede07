"""``parkact up`` as a library: the three nodes brought up and kept running until a signal."""
from __future__ import annotations

import time
from pathlib import Path

from parkact_ros.node_main import ros_session, stop_signals_interrupt

from .stack import Stack


def up(timing: str, log_dir: Path, extra_params: dict | None = None, on_running=None,
       real_time_factor: float | None = None, rig_port: str | None = None,
       foxglove_port: int | None = None) -> dict[str, int]:
    """Start plant, controller and selector, configure and activate them, then wait: SIGINT,
    SIGTERM or SIGHUP stop them all (their exit codes returned). ``on_running()`` once they are
    active. A node that dies raises RuntimeError, a failed transition ``LifecycleError``; the
    others are stopped either way."""
    import rclpy

    stack = Stack(timing=timing, log_dir=log_dir, extra_params=extra_params, real_time_factor=real_time_factor,
                  rig_port=rig_port, foxglove_port=foxglove_port)
    with stop_signals_interrupt() as signalled, ros_session():
        node = rclpy.create_node("parkact_launcher")
        try:
            stack.start()
            stack.bring_up(node, lambda t: rclpy.spin_once(node, timeout_sec=t))
            if on_running:
                on_running()
            while True:
                time.sleep(0.5)
                stack.check_alive()
        except KeyboardInterrupt:
            pass
        except RuntimeError:
            # a stop signal's KeyboardInterrupt raised while rclpy was calling back into Python
            # arrives as pybind11's RuntimeError; without a signal it is the node's death
            if not signalled:
                raise
        finally:
            codes = stack.stop()
            node.destroy_node()
    return codes
