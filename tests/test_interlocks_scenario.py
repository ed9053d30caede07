"""The interlocks scenario (issue 17): vehicle events in a scenario file, over DDS (a stack of
its own: test_interlocks's module stack shares this run's domain)."""
import pytest


def test_the_interlocks_scenario_refuses_each_rule_then_allows():
    """config/scenarios/interlocks.yaml over DDS: its vehicle events reach the selector, its
    requests go out live, and each phase carries the selector's word on its request."""
    import json
    import os
    import subprocess
    import sys
    # paced (the default): its requests go out live, when the runner sees their time
    out = subprocess.run([sys.executable, "-m", "parkact_cli.main", "sim", "--scenario", "interlocks",
                          "--json", "--quiet"], capture_output=True, text=True, timeout=180, env=dict(os.environ))
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    phases = json.loads(out.stdout.strip().splitlines()[-1])["phases"]
    said = [(p["phase"], p.get("decision", "")) for p in phases if p["phase"].startswith("request")]
    words = ["brake pressed", "brake signal flagged invalid", "accepted: D", "forward at 20.0 km/h",
             "above 3 km/h", "accepted: N"]
    assert len(said) == len(words) and all(w in d for (_, d), w in zip(said, words)), said
    end = [p["final_cable_m"] for p in phases if p["phase"].startswith("request")]
    assert abs(end[0]) < 0.1e-3 and abs(end[1]) < 0.1e-3          # refused twice: still in P
    assert all(abs(e - 24e-3) < 0.1e-3 for e in end[2:5]), end         # in D, and held there
    assert abs(end[5] - 16e-3) < 0.1e-3
    # the ignition off: the selector's own request for P, carried out
    assert phases[-1]["decision"] == "accepted: P" and abs(phases[-1]["final_cable_m"]) < 0.1e-3, phases[-1]
    assert all(p["faults"] == "none" and p["state"] == "READY" for p in phases), phases


def test_a_vehicle_event_is_checked_and_needs_the_stack():
    from parkact_sim.closed_loop import Event
    from parkact_sim.scenario import ScenarioError, VehicleSignals, parse_scenario
    from parkact_sim.closed_loop import ClosedLoop
    for bad, words in (({"speed_kph": float("nan")}, "speed_kph"), ({"brake": "yes"}, "brake"),
                       ({"invalid": ["gear"]}, "invalid"), ({"sped_kph": 1}, "takes speed_kph")):
        with pytest.raises(ScenarioError, match=words):
            parse_scenario({"duration_s": 1.0, "events": [{"t": 0.1, "vehicle": bad}]})
    sc = parse_scenario({"duration_s": 1.0, "events": [{"t": 0.1, "vehicle": {"speed_kph": 4, "invalid": ["speed"]}}]})
    assert sc.events[0].value == VehicleSignals(4.0, False, True, frozenset({"speed"}))
    loop = ClosedLoop.__new__(ClosedLoop)
    with pytest.raises(ValueError, match="over the stack"):
        ClosedLoop.apply(loop, Event(0.0, "vehicle", sc.events[0].value))
