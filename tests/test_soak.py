"""``parkact soak`` (issue 7) on a few cycles: the command's figures are real measurements.

The target (1000 cycles: no fault, shift-time spread <= 1 %, memory growth <= 5 MB per
process) is a benchmark: ``parkact soak --cycles 1000``. Here: it runs, every shift is
accounted for, nothing faults, and the figures are consistent.
"""
import json
import os
import subprocess
import sys

from parkact_bringup.soak import shift_times
from parkact_bringup.soak_interactive import load_cfg
from parkact_sim.closed_loop import Event
from parkact_common.codes import Gear, State


def test_soak_runs_every_cycle_without_a_fault_and_reports_its_figures():
    proc = subprocess.run([sys.executable, "-m", "parkact_cli.main", "soak", "--cycles", "6", "--json"],
                          capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert res["faults"] == [] and res["final_state"] == "READY" and res["final_gear"] == "P"
    assert res["shifts"]["p_to_not_p"]["n"] == 6 and res["shifts"]["not_p_to_p"]["n"] == 6
    for s in res["shifts"].values():
        assert 0.05 < s["min_s"] <= s["mean_s"] <= s["max_s"] < 0.3          # a shift, not a timeout
    assert set(res["memory"]) == {"plant", "controller", "selector"}
    for m in res["memory"].values():
        assert 20 < m["start_mb"] < 1000 and abs(m["growth_mb"]) < 50


def test_shift_times_come_from_the_ready_report_after_each_request():
    events = [Event(1.0, "gear", int(Gear.NOT_P)), Event(2.0, "gear", int(Gear.P))]
    log = [(0.5, State.READY, Gear.P, 0, ""), (1.001, State.SHIFTING, Gear.P, 0, ""),
           (1.18, State.READY, Gear.NOT_P, 0, ""), (2.001, State.SHIFTING, Gear.UNKNOWN, 0, ""),
           (2.11, State.READY, Gear.P, 0, "")]
    times = shift_times(events, log)
    assert times["p_to_not_p"][0][0] == 1.0 and abs(times["p_to_not_p"][0][1] - 0.18) < 1e-9
    assert times["not_p_to_p"][0][0] == 2.0 and abs(times["not_p_to_p"][0][1] - 0.11) < 1e-9
    # a shift that never reports READY in its gear is missing, not invented
    assert shift_times(events, log[:3])["not_p_to_p"] == []
    # ... and the one after it keeps its own request time (the slowest shifts are named by it)
    late = [(0.5, State.READY, Gear.P, 0, ""), (3.2, State.READY, Gear.P, 0, "")]
    three = events + [Event(3.0, "gear", int(Gear.P))]
    assert [t for t, _ in shift_times(three, late)["not_p_to_p"]] == [2.0, 3.0]


def test_interactive_soak_beside_churn_and_busy_cores_faults_nothing(tmp_path):
    """Half a minute of ``parkact soak --interactive`` (the target is 10 minutes, a benchmark):
    the default paced stack beside rclpy processes coming and going and busy cores (one
    under SCHED_FIFO where permitted, in the benchmark) latches nothing, trips no watchdog, and every shift
    it asked for was within the spec of config/soak.yaml."""
    # (no busy processes of its own: a suite beside a real-time stack already has one core
    # busy under SCHED_FIFO; `parkact soak --interactive` adds them, config/soak.yaml)
    proc = subprocess.run([sys.executable, "-m", "parkact_cli.main", "soak", "--interactive", "--minutes", "0.4",
                           "--load", "0", "--json"], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PARKACT_ROOT=str(tmp_path)))
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert res["latched_faults"] == 0, res["faults"]
    assert res["watchdog_trips"] == 0
    # a goal every shift_every_s of actuator time, so the count follows the actuator's time,
    # not the wall's (paced lockstep on a loaded machine runs behind it): one each way at least,
    # and half of what that time holds (a goal's answer, late on a loaded machine, takes more)
    every_s = float(load_cfg()["shift_every_s"])
    assert res["shifts"] >= max(2, int(0.5 * res["actuator_s"] / every_s)), \
        (res["shifts"], res["actuator_s"], res["pacing"])
    assert res["shifts_in_spec"] == res["shifts"], res["shifts_out_of_spec"]
    assert res["churn"]["started"] >= 5 and res["churn"]["failed"] == 0, res["churn"]
    assert res["load"] == []
    # paced: never ahead of the wall clock (behind, on a loaded machine, and says so)
    assert float(res["pacing"]["achieved_real_time_factor"]) <= 1.01
    assert proc.returncode == 0 and res["ok"]
    assert (tmp_path / "runs").is_dir() and any((tmp_path / "runs").glob("soak-*-logs/plant.log"))


def test_a_shift_the_selector_could_not_time_is_out_of_spec():
    """A goal that ended at a READY entered after it, its shift's statuses all unseen (duration
    NaN), is no shift within its time: the soak says so instead of passing it."""
    from parkact_bringup.soak_interactive import _out_of_spec
    cfg = {"shift_max_s": 0.2, "final_error_max_m": 50e-6}
    shift = {"answer": "done", "success": True, "message": "in NOT_P", "final_error_m": 1e-6}
    assert _out_of_spec(cfg, shift | {"duration_s": 0.141}) == ""
    assert "untimed" in _out_of_spec(cfg, shift | {"duration_s": float("nan")})
    assert "took" in _out_of_spec(cfg, shift | {"duration_s": 0.25})
