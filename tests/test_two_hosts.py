"""The stack split across two hosts (issue 7): the plant in one network namespace, controller
and selector in another, joined by a veth pair the test makes itself (``parkact twohost``).

The demo runs across the link; then the link is cut mid-shift (lockstep: the plant's watchdog
runs on plant time, so a busy CI machine cannot fake a timeout; ``--realtime`` does it in real
time): the controller
must latch MEASUREMENT_TIMEOUT, the plant's watchdog stop driving the motor; link up and a
reset, the stack shifts again. Skipped, with the reason, where namespaces are not permitted.
"""
import json
import os
import subprocess
import sys

import pytest

from parkact_common.config import config_path
from parkact_common.params_io import load_params
from parkact_sim.fault_judge import load_spec
from parkact_bringup.netns import TwoHosts

AVAILABLE, WHY = TwoHosts.available()
pytestmark = pytest.mark.skipif(not AVAILABLE, reason=f"network namespaces not permitted here: {WHY}")


def test_demo_across_the_link_then_link_cut_mid_shift_detected_and_recovered(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "parkact_cli.main", "twohost", "--json", "--logs", str(tmp_path)],
                          capture_output=True, text=True, timeout=300, env=dict(os.environ))
    print(proc.stderr)                                   # shown in full if the test fails
    assert "Traceback" not in proc.stderr + proc.stdout
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "error" not in result, (result, proc.stderr)
    demo, part = result["demo"], result["partition"]
    assert demo["ok"], demo
    assert demo["final_state"] == "EMERGENCY" and abs(demo["final_cable_m"]) <= 0.1e-3

    plant = load_params([config_path("plant.yaml")], "plant")["node"]
    ctl = load_params([config_path("controller.yaml")], "controller")
    period_s = ctl["control_period_s"]
    not_p_m = ctl["positions"]["not_p_m"]
    assert 0.0 < part["cable_at_cut_m"] < not_p_m - 2e-3, part            # cut mid-shift
    # controller side: its wall-clock watchdog latched the timeout, motor commanded off
    assert part["controller_state"] == "FAULT" and part["controller_voltage_v"] == 0.0
    assert part["timing"] == "lockstep" and part["controller_watchdog_s"] == ctl["node"]["measurement_stale_wall_s"]
    # (its timer and the status's way across DDS: on a busy machine up to a few tenths late)
    assert part["controller_detect_s"] <= part["controller_watchdog_s"] + 0.5, part
    # plant side, from its own host's recording: not driven once the commands were too old,
    # braked, then open; the runner stopped within the braking distance
    assert not part["plant_driven_while_stale"], part
    assert part["plant_stopped_after_last_command_s"] <= plant["command_timeout_s"] + period_s + 1e-9, part
    # the bridge opens after the brake, on the plant's clock: when the outage lasted that long
    # there (its plant time, not the wall's: a starved plant steps slowly while cut off), and
    # never before
    open_after_s = plant["command_timeout_s"] + plant["watchdog_brake_s"]
    if part["plant_outage_s"] >= open_after_s + 2 * period_s:
        assert part["plant_bridge_open_after_s"] == pytest.approx(open_after_s, abs=2 * period_s), part
    else:
        assert part["plant_bridge_open_after_s"] is None, part
    assert part["cable_travel_after_stop_m"] <= load_spec().stopping_distance_m, part
    # link up, reset: discovered again, spring loaded again, not-P reached
    assert part["recovered"] and part["ok"], part
