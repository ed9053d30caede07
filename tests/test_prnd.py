"""P, R, N, D on the extended stroke of presets/prnd.yaml (issue 17): the gears from
configuration, any position reachable from any other, the gear from the measured position with
hysteresis, and the cycle over DDS."""
import json
import os
import subprocess
import sys

import pytest
import yaml

from parkact_common.codes import Gear, State, check_requested_gear, parse_gear_list
from parkact_common.config import config_path
from parkact_common.params_io import ParameterError
from parkact_controller.actuator import ActuatorController
from parkact_controller.params import load_controller_params
from parkact_plant.params import load_plant_params
from parkact_plant.plant import Plant
from parkact_selector.validation import validate
from parkact_sim.closed_loop import ClosedLoop, ready_in
from parkact_sim.metrics import overshoot_fraction

PRND = config_path("presets/prnd.yaml")


def _loop(motor=None):
    files = [PRND] + ([config_path(motor)] if motor else [])
    loop = ClosedLoop(Plant(load_plant_params(files=files)), ActuatorController(load_controller_params(files=[PRND])))
    loop.run(1.0, until=ready_in(Gear.P))
    assert loop.controller.status.spring_loaded
    return loop


@pytest.mark.parametrize("motor", [None, "presets/motor_filtered_test.yaml"])
def test_every_move_of_the_cycle_and_across_it_arrives_within_spec(motor):
    """Within 2 % of the move's own stroke (stricter than the whole stroke's) and 50 um."""
    loop = _loop(motor)
    ctl = loop.controller
    for gear in (Gear.R, Gear.N, Gear.D, Gear.N, Gear.R, Gear.P, Gear.D, Gear.P, Gear.N, Gear.P):
        start, n0 = ctl.position_m, len(loop._rows)
        ok, why = ctl.request(gear, loop.t_s)
        assert ok, why
        loop.run(0.8, until=ready_in(gear))
        assert ready_in(gear)(loop), (gear, ctl.status.message)
        loop.run(0.05)
        cable = loop.trajectory()["cable"][n0:]
        target = ctl.p.gear_positions_m[gear]
        assert overshoot_fraction(cable, start, target) <= 0.02, gear
        assert abs(cable[-1] - target) <= 50e-6, (gear, cable[-1] - target)


def test_the_gear_is_reported_only_inside_its_band():
    loop = _loop()
    ctl = loop.controller
    ctl.request(Gear.N, loop.t_s)
    seen = set()
    while not ready_in(Gear.N)(loop):
        loop.step()
        r, g = ctl.position_m, ctl.status.gear
        seen.add(g)
        if g != Gear.UNKNOWN and g != Gear.P:
            assert abs(r - ctl.p.gear_positions_m[g]) <= ctl.p.gear_leave_m + 1e-9, (g, r)
    assert {Gear.P, Gear.UNKNOWN, Gear.R, Gear.N} <= seen       # passed through R on the way


def test_a_gear_the_configuration_does_not_offer_is_refused_with_the_offered_ones():
    assert check_requested_gear(int(Gear.R))[1] == "refused: gear R is not one this actuator offers (P, NOT_P)"
    ok, why = validate(int(Gear.NOT_P), State.READY, True, (Gear.P, Gear.R, Gear.N, Gear.D))
    assert not ok and "(P, R, N, D)" in why
    loop = _loop()
    assert loop.controller.request(Gear.NOT_P, loop.t_s) == (False, "refused: gear NOT_P is not one this actuator offers (P, R, N, D)")
    for bad in (["R", "N"], ["P", "notP", "D"], ["P", "P"], []):
        with pytest.raises(ValueError):
            parse_gear_list(bad)
    with pytest.raises(ParameterError, match="positions"):
        load_controller_params(files=[PRND], overrides={"positions": {"n_m": 9.0e-3}})     # R-N 1 mm apart


def test_prnd_cycle_over_dds():
    out = subprocess.run([sys.executable, "-m", "parkact_cli.main", "sim", "--scenario", "prnd_cycle", "--rtf", "0",
                          "--json", "--quiet"], capture_output=True, text=True, timeout=180, env=dict(os.environ))
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    phases = json.loads(out.stdout.strip().splitlines()[-1])["phases"]
    want = {"request R": 8e-3, "request N": 16e-3, "request D": 24e-3, "request P": 0.0}
    moves = [p for p in phases if p["phase"] in want]
    assert len(moves) == 6 and all(p["state"] == "READY" and p["faults"] == "none" for p in phases), phases
    assert all(abs(p["final_cable_m"] - want[p["phase"]]) < 0.1e-3 for p in moves), moves


def test_bench_control_prnd_reports_every_move_beside_its_bang_bang_time(capsys):
    from parkact_sim.control_metrics import PRND_MOVES, prnd_report
    assert prnd_report(True) == 0
    f = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert f["moves"] == 2 * len(PRND_MOVES) and len(f["rows"]) == f["moves"]
    assert all(r["reached"] and r["bangbang_s"] > 0 and r["settle_ratio"] == r["settle_s"] / r["bangbang_s"]
               for r in f["rows"])
    assert {r["move_class"] for r in f["rows"]} == {"p_to_not_p", "not_p_to_p", "gear_to_gear"} == set(f["classes"])
    assert f["moves_within_spec"] == f["moves"] and f["max_overshoot_frac"] <= 0.02
    assert sum(c["moves"] for c in f["classes"].values()) == f["moves"]


def test_the_move_class_follows_the_start_and_the_target():
    from parkact_controller.actuator import move_class
    from parkact_sim.control_metrics import move_classes
    assert move_class(Gear.R, Gear.P) == move_class(Gear.UNKNOWN, Gear.P) == "not_p_to_p"
    assert move_class(Gear.P, Gear.D) == "p_to_not_p" and move_class(Gear.N, Gear.D) == "gear_to_gear"
    assert set(move_classes(load_controller_params())) == {"p_to_not_p", "not_p_to_p"}   # no gear-to-gear move
    m = move_classes(load_controller_params(files=[PRND]))
    assert len(m["gear_to_gear"]) == 6 and (Gear.D, Gear.R) in m["gear_to_gear"] and len(m["p_to_not_p"]) == 3


def test_a_shift_uses_its_move_class_gains(tmp_path):
    """The between-gears set is the one a N -> D move runs on: a limp one leaves it short."""
    loop = _loop()
    ctl = loop.controller
    ctl.request(Gear.N, loop.t_s)
    loop.run(0.8, until=ready_in(Gear.N))
    limp = load_controller_params(files=[PRND], overrides={"gains": {"gear_to_gear": {"kp": 1.0, "ki": 0.0, "kd": 0.0}}})
    ctl.retune(limp)
    ctl.request(Gear.D, loop.t_s)
    assert "gear_to_gear gains" in ctl.status.message
    loop.run(0.3)
    assert loop.trajectory()["cable"][-1] < 17e-3                   # 1 V/m: it hardly leaves N


def test_tune_tunes_one_move_class_of_the_prnd_preset(tmp_path):
    out = tmp_path / "g.yaml"
    r = subprocess.run([sys.executable, "-m", "parkact_cli.main", "tune", "--params", str(PRND), "--move-class",
                        "gear_to_gear", "--samples", "2", "--iterations", "2", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "gear_to_gear (6 moves x 2 plants)" in r.stdout
    gains = yaml.safe_load(out.read_text())["controller"]["ros__parameters"]["gains"]
    assert set(gains) == {"gear_to_gear"}
    load_controller_params(files=[PRND, out])                        # a preset --params accepts
    bad = subprocess.run([sys.executable, "-m", "parkact_cli.main", "tune", "--move-class", "gear_to_gear",
                          "--samples", "1", "--iterations", "1", "--out", str(out)], capture_output=True, text=True)
    assert bad.returncode == 2 and "no move class gear_to_gear" in bad.stderr
    curve = subprocess.run([sys.executable, "-m", "parkact_cli.main", "tune", "--move-class", "p_to_not_p",
                            "--samples", "1", "--iterations", "1", "--out", str(out)], capture_output=True, text=True)
    assert curve.returncode == 2 and "runs the braking curve" in curve.stderr and "laws" in curve.stderr
