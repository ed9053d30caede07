"""Service calls that survive a lost answer."""
from __future__ import annotations

import time

# Fast DDS drops a service response when the client's response reader is not yet matched on
# the server's side ("failed to send response (timeout)"); right after discovery on a loaded
# machine that happens, so a call with no answer after this long is sent again
SERVICE_RETRY_S = 1.0


def call_service(client, request, spin_once, timeout_s: float, retry_s: float = SERVICE_RETRY_S):
    """Call ``client`` and wait for its answer, sending the request again after ``retry_s``
    without one (see ``SERVICE_RETRY_S``): only for idempotent services.

    ``spin_once(timeout_s)`` spins the caller's node. Returns the response, or None when none
    came within ``timeout_s``.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not client.service_is_ready():
            spin_once(0.02)
            continue
        fut = client.call_async(request)
        resend_at = min(deadline, time.monotonic() + retry_s)
        while not fut.done() and time.monotonic() < resend_at:
            spin_once(0.02)
        if fut.done():
            return fut.result()
        client.remove_pending_request(fut)
    return None
