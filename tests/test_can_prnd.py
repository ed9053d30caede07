"""P/R/N/D from CAN frames only (issue 17): the full stack on presets/prnd.yaml driven by
``parkact can-shifter --scenario prnd_cycle`` through ``can_bridge`` (a stack of its own, so a
module of its own: test_can's module stack shares this run's domain)."""
import os
import signal
import subprocess
import sys

import rclpy
from parkact_msgs.msg import ActuatorStatus

from parkact_bringup.stack import Stack, executable
from parkact_common.codes import Gear, State
from parkact_ros.qos import STATUS_QOS
from ros_util import start_stack
from test_can import GIVE_UP_S, GROUP, PORT, Shifter, Watch


def test_the_prnd_cycle_from_can_frames_only(tmp_path):
    """The full stack on presets/prnd.yaml, every request a frame of ``parkact can-shifter
    --scenario prnd_cycle`` (the brake pressed) through the bridge: P -> R -> N -> D -> N -> R
    -> P, each gear reached and held, no fault; then by keys: R refused at 20 km/h forward, and
    the ignition off asks for P."""
    from parkact_common.config import config_path
    prnd = config_path("presets/prnd.yaml")
    port = PORT + 1                                # not the module stack's bus
    rclpy.init()
    st = Stack(log_dir=tmp_path, extra_params={n: [prnd] for n in ("plant", "controller", "selector")})
    w = Watch()
    seen: list[int] = []

    def on_status(m):
        if m.state == State.READY and m.gear == m.target_gear and (not seen or seen[-1] != m.gear):
            seen.append(m.gear)
        w.status = m
    w.node.create_subscription(ActuatorStatus, "/parkact/status", on_status, STATUS_QOS)
    procs = []
    try:
        start_stack(st, w.node)
        assert w.until(lambda: w.ready_in(Gear.P), 30), st.logs()
        procs.append(subprocess.Popen([str(executable("parkact_selector", "can_bridge")), "--ros-args",
                                       "-p", f"channel:={GROUP}", "-p", f"port:={port}"],
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                      start_new_session=True))
        # the bridge is up and matched (a process start and discovery: 10 s was short beside a real-time stack)
        assert w.until(lambda: bool(w.diag), 30), st.logs()
        shifter = subprocess.Popen([sys.executable, "-m", "parkact_cli.main", "can-shifter", "--channel", GROUP,
                                    "--port", str(port), "--scenario", "prnd_cycle",
                                    # a driver who watches the display: on a loaded machine the paced stack
                                    # fell behind the lever's own clock and D and the second N were passed over
                                    "--wait-for-gear", "10"],
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        procs.append(shifter)
        # the scenario's 3.2 s and the last move's time, more where the shifter waited for the display
        assert w.until(lambda: shifter.poll() is not None and w.ready_in(Gear.P) and len(seen) >= 7, 60), \
            ([Gear(g).name for g in seen], w.status, [(d.source, d.accepted, d.reason) for d in w.decisions][-6:],
             shifter.poll(), shifter.stdout.read()[-1500:] if shifter.poll() is not None else "(shifter running)")
        assert shifter.returncode == 0, shifter.stdout.read()[-2000:]
        assert [Gear(g).name for g in seen] == ["P", "R", "N", "D", "N", "R", "P"]
        assert w.status.faults == 0
        # no request refused by a rule. One refused because the vehicle frame had gone stale (the
        # bridge then publishes every signal invalid: a loaded CI machine delayed the shifter's
        # frames three cycles) is the selector doing its job, and the held lever asked again
        refused = [d.reason for d in w.decisions if d.source == "can" and not d.accepted]
        assert all("flagged invalid" in r or "missing" in r for r in refused), (refused, [d.reason for d in w.decisions])
        # the speed rules of R and D, and auto-P, from frames too
        keys = Shifter(port)
        procs.append(keys.p)
        for line in ("B1", "D"):
            keys.send(line)
        assert w.until(lambda: w.ready_in(Gear.D), GIVE_UP_S), w.status
        keys.send("speed 20")
        w.heard(speed_kph="20.0")
        keys.send("R")
        assert w.until(lambda: any(not d.accepted and "forward at 20.0 km/h" in d.reason for d in w.decisions), GIVE_UP_S), \
            [d.reason for d in w.decisions][-3:]
        keys.send("speed 0")
        keys.send("B0")
        w.heard(speed_kph="0.0", brake_pressed=False)
        keys.send("ign0")                                  # the lever still says R: the ignition wins
        assert w.until(lambda: any(d.source.startswith("auto_p") and d.accepted for d in w.decisions), GIVE_UP_S), \
            [d.reason for d in w.decisions][-3:]
        assert w.until(lambda: w.ready_in(Gear.P), GIVE_UP_S), w.status
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                p.wait(timeout=10)
        w.node.destroy_node()
        st.stop()
        rclpy.try_shutdown()
