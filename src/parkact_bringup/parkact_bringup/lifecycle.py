"""Drive managed nodes through their standard services (``/<node>/change_state``,
``/<node>/get_state``), as a lifecycle manager does."""
from __future__ import annotations

import time

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState

from parkact_ros.services import call_service

#: transition -> the state it ends in
GOAL = {Transition.TRANSITION_CONFIGURE: State.PRIMARY_STATE_INACTIVE,
        Transition.TRANSITION_ACTIVATE: State.PRIMARY_STATE_ACTIVE,
        Transition.TRANSITION_DEACTIVATE: State.PRIMARY_STATE_INACTIVE,
        Transition.TRANSITION_CLEANUP: State.PRIMARY_STATE_UNCONFIGURED}
#: transition -> the state it starts from
ORIGIN = {Transition.TRANSITION_CONFIGURE: State.PRIMARY_STATE_UNCONFIGURED,
          Transition.TRANSITION_ACTIVATE: State.PRIMARY_STATE_INACTIVE,
          Transition.TRANSITION_DEACTIVATE: State.PRIMARY_STATE_ACTIVE,
          Transition.TRANSITION_CLEANUP: State.PRIMARY_STATE_INACTIVE}
LABEL = {Transition.TRANSITION_CONFIGURE: "configure", Transition.TRANSITION_ACTIVATE: "activate",
         Transition.TRANSITION_DEACTIVATE: "deactivate", Transition.TRANSITION_CLEANUP: "cleanup"}


class LifecycleError(RuntimeError):
    pass


class LifecycleClient:
    """The lifecycle services of node ``name``, called from ``node`` (spun by ``spin_once``)."""

    def __init__(self, node, name: str, spin_once):
        self.name = name
        self.spin_once = spin_once
        self.change_client = node.create_client(ChangeState, f"/{name}/change_state")
        self.state_client = node.create_client(GetState, f"/{name}/get_state")

    def wait(self, deadline: float) -> None:
        while not (self.change_client.service_is_ready() and self.state_client.service_is_ready()):
            if time.monotonic() > deadline:
                raise LifecycleError(f"{self.name}: no lifecycle services (/{self.name}/change_state)")
            self.spin_once(0.05)

    def state(self, timeout_s: float = 5.0) -> int:
        resp = call_service(self.state_client, GetState.Request(), self.spin_once, timeout_s)
        if resp is None:
            raise LifecycleError(f"{self.name}: no answer from /{self.name}/get_state")
        return resp.current_state.id

    def change(self, transition: int, timeout_s: float = 10.0, resend_after_s: float = 1.0) -> None:
        """Make the transition, or raise with why not. A transition is not idempotent (a
        configure sent twice fails the second time), so it is sent once; an answer lost on the
        way (Fast DDS drops a response to a reader not matched yet) is made up for by asking
        the node's state, which is. A request lost on the way is sent again: a node that still
        answers its first state ``resend_after_s`` after the request never got it (the client
        took a node of that name still listed after it was killed for the server, and sent
        before the new node's server had matched)."""
        req = ChangeState.Request()
        req.transition.id = transition
        deadline = time.monotonic() + timeout_s
        while not self.change_client.service_is_ready():
            if time.monotonic() > deadline:
                raise LifecycleError(f"{self.name}: no /{self.name}/change_state service")
            self.spin_once(0.02)
        fut = self.change_client.call_async(req)
        sent_at = next_look = time.monotonic()
        while not fut.done():
            now = time.monotonic()
            if now > deadline:
                self.change_client.remove_pending_request(fut)
                raise LifecycleError(f"{self.name}: {LABEL[transition]}: no answer in {timeout_s:g} s")
            if now > next_look:
                next_look = now + min(1.0, resend_after_s)
                try:
                    state = self.state(timeout_s=0.5)
                except LifecycleError:
                    state = None                           # busy in the transition itself
                if state == GOAL[transition]:
                    self.change_client.remove_pending_request(fut)
                    return
                if state == ORIGIN[transition] and time.monotonic() - sent_at > resend_after_s:
                    self.change_client.remove_pending_request(fut)
                    fut = self.change_client.call_async(req)
                    sent_at = time.monotonic()
            self.spin_once(0.02)
        if fut.result().success or self.state(timeout_s) == GOAL[transition]:
            return
        raise LifecycleError(f"{self.name}: {LABEL[transition]} failed (the node's log says why)")

    def configure(self, timeout_s: float = 20.0):
        self.change(Transition.TRANSITION_CONFIGURE, timeout_s)

    def activate(self, timeout_s: float = 10.0):
        self.change(Transition.TRANSITION_ACTIVATE, timeout_s)

    def deactivate(self, timeout_s: float = 10.0):
        self.change(Transition.TRANSITION_DEACTIVATE, timeout_s)
