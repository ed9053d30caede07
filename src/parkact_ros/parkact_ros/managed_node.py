"""The shape of a parkact managed (lifecycle) node, as ros2_control's hardware components have it:
configure validates the parameters and builds the core, activate starts the loop, deactivate
stops it with the motor off, cleanup releases what configure built; shutdown does what is left
of those from wherever the node is.

At its stop a node's reliable writers wait for their readers' acknowledgements
(:meth:`ManagedNode.flush_writers`). A writer destroyed takes with it what its readers have not
yet acknowledged (its history, KEEP_LAST 100 on the loop's topics): a recorder that was behind
when a real-time stack stopped (starved of CPU beside busy processes) then lacked the stack's
last 0.5-2.8 s, neither recorded nor counted, nothing coming after the gap to show it. Waited
for (DDS's own acknowledgements, no application handshake), the recorder takes what the
writers still hold and counts what they no longer held as the gap before it."""
from __future__ import annotations

import time

from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from parkact_common.params_io import ParameterError


#: what a managed node started for a launcher (``autostart`` false) logs once its lifecycle
#: services exist: the launcher configures it only then (a request sent earlier could reach only
#: another stack's node of the same name: parkact_bringup.stack)
AWAITING_CONFIGURE = "unconfigured: waiting for configure on"


class ManagedNode(LifecycleNode):
    """Subclasses implement :meth:`build` (raise ``ParameterError`` to refuse the parameters),
    :meth:`start`, :meth:`stop` and :meth:`release`; ``autostart`` makes ``node_main`` run
    configure and activate itself; ``hot_path`` is how it is spun (None: the executor)."""

    def __init__(self, name: str):
        super().__init__(name)
        self._guard_change_state()
        self.autostart = False
        self.hot_path = None
        self.setup_error = ""          # why the last configure failed
        self.active = False
        self.configured = False

    def _guard_change_state(self) -> None:
        """rclpy's ``change_state`` service raises out of the executor for a transition id that
        does not exist from the current state (``ros2 service call .../change_state`` with
        ``id: 1`` on a configured node): the node died with exit code 1. Such a request is
        refused instead, with the reason in the log."""
        for srv in self.services:
            if srv.srv_name.endswith("/change_state"):
                inner = srv.callback

                def guarded(req, resp, inner=inner):
                    try:
                        return inner(req, resp)
                    except Exception:  # noqa: BLE001 - rclpy's RCLError for a transition not in the state machine
                        state = self._state_machine.current_state[1]
                        self.get_logger().warn(f"change_state refused: transition {req.transition.id} "
                                               f"'{req.transition.label}' does not exist from state '{state}'")
                        resp.success = False
                        return resp
                srv.callback = guarded

    def flush_writers(self, publishers, timeout_s: float) -> list[str]:
        """Wait until every sample each of ``publishers`` (None: skipped) sent is acknowledged
        by its readers, ``timeout_s`` at most in all (0: do not wait); returns the topics still
        unacknowledged, logged as a warning. Only reliable writers wait
        (``Publisher.wait_for_all_acked``). A reader that went away unannounced holds a writer
        until DDS's lease ends, so the bound matters."""
        if timeout_s <= 0.0:
            return []
        deadline = time.monotonic() + timeout_s
        late = []
        for pub in publishers:
            if pub is None:
                continue
            left_ns = max(0, int((deadline - time.monotonic()) * 1e9))
            if not pub.wait_for_all_acked(Duration(nanoseconds=left_ns)):
                late.append(pub.topic_name)
        if late:
            self.get_logger().warn(f"stop: {', '.join(late)} not acknowledged by every reader within {timeout_s:g} s: "
                                   "a reader lacks their last samples")
        return late

    def build(self) -> None:
        raise NotImplementedError

    def start(self) -> None:
        raise NotImplementedError

    def stop(self) -> None:
        raise NotImplementedError

    def release(self) -> None:
        raise NotImplementedError

    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            self.build()
        except ParameterError as exc:
            self.setup_error = str(exc)
            self.get_logger().error(f"configure: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.configured = True
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.active = True
        self.start()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.active = False
        self.stop()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self.release()
        self.configured = False
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        if self.active:
            self.on_deactivate(state)
        if self.configured:
            self.on_cleanup(state)
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self) -> None:
        """Also destroy the lifecycle state machine: it holds the node's handle, so without this
        the node (and its DDS participant) outlived ``destroy_node`` and, the process ending
        with ``os._exit``, never left the graph: a stopped plant or controller stayed listed for
        the participant's whole lease (20 s), as if it still ran (rclpy's ``LifecycleNode`` does
        not do it in Jazzy)."""
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()
