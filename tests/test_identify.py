"""Parameter identification and validation (issue 15) on recordings the simulation makes with
parameters the test keeps to itself: only what a rig records is read (commands, measured
position and current, supply), never the ground truth."""
import json
import subprocess
import sys

import numpy as np
import pytest

from parkact_common.params_io import deep_merge
from parkact_plant.params import load_plant_params, parse_plant_params
from parkact_plant.plant import Plant
from parkact_sim import identify as idf
from parkact_sim.bench_identify import recording as record
from parkact_sim.closed_loop import Event
from parkact_sim.run_data import RunDataError, to_csv

CLI = [sys.executable, "-m", "parkact_cli.main"]
#: a quicker fit than the shipped one (one start): the suite's time
QUICK = dict(idf.load_settings(), starts=1)


def true_value(raw, name):
    return idf._get(raw, idf.PARAMETERS[name][0])


#: sensors without noise, at 24 bits: what the model replays is then the plant's own trajectory
IDEAL_SENSORS = {"position_sensor": {"noise_std_m": 0.0, "adc_bits": 24},
                 "current_sensor": {"noise_std_a": 0.0, "adc_bits": 24},
                 "supply_sensor": {"noise_std_v": 0.0, "adc_bits": 24}}


def test_the_model_replays_the_closed_loop_exactly_its_winding_heating_included():
    """The fit's model at the hidden plant's own values, replayed open loop through what the
    closed loop commanded (no realignment, ideal sensors), is the recording: within the
    readings' float32 rounding. The run warms the winding by kelvins (R by about 1 %): a replay
    that kept R at the ambient, as it did, missed the current by 0.2 A and biased the fitted
    R by 0.3-0.9 %."""
    factors = dict(R=1.2, kt=0.95, J=0.9, F0=1.1, friction_dynamic=1.25)
    run, raw = record(factors, seed=1, extra=IDEAL_SENSORS)
    model = idf.Model(run, deep_merge(idf.base_params(), IDEAL_SENSORS), QUICK)
    model.inputs[:, 3:] = np.nan                    # no realignment: the model's own trajectory
    truth = {n: true_value(raw, n) for n in factors}
    pos, cur = model.simulate(truth)
    assert np.max(np.abs(pos - run.position_m)) < 1e-8
    assert np.max(np.abs(cur - run.current_a)) < 1e-5
    # it heated (the test can fail): the replay's own winding ends above the ambient by a kelvin
    plant = Plant(parse_plant_params(model.raw_for(truth)))
    plant.replay(run.period_s, model.inputs)
    assert plant.winding.temperature_c > plant.params.thermal.ambient_c + 1.0
    # the fit's start from the armature's equation: near the hidden R and kt, L within 2x
    start = idf.electrical_start([model])
    assert start["R"] == pytest.approx(truth["R"], rel=0.02) and start["kt"] == pytest.approx(truth["kt"], rel=0.02)
    assert 0.5 < start["L"] / true_value(raw, "L") < 2.0


def test_perturbed_parameters_are_recovered_from_the_identify_experiment():
    factors = dict(R=1.25, kt=0.93, J=0.85, F0=1.12, friction_dynamic=1.3)
    run, raw = record(factors, seed=11)
    res = idf.identify([run], idf.base_params(), settings=QUICK)
    est = {e.name: e for e in res.estimates}
    for name, tol in (("R", 0.05), ("kt", 0.05), ("F0", 0.05), ("J", 0.15)):
        assert est[name].identified, est[name]
        assert est[name].value == pytest.approx(true_value(raw, name), rel=tol), (name, est[name])
    # every parameter is either estimated with an interval, or named unidentified with why
    for e in res.estimates:
        assert (e.identified and e.ci95[0] <= e.value <= e.ci95[1]) or (not e.identified and e.note), e
    assert res.nrmse_after["position"] < 0.3 * res.nrmse_before["position"]
    assert res.nrmse_after["position"] <= 0.03 and res.nrmse_after["current"] <= 0.08
    # the preset is a plant parameter file: the model it makes validates against the recording
    from parkact_sim.validate import validate
    v = validate(run, idf.merged_preset([], res), QUICK)
    assert v["ok"], v["nrmse"]


def test_the_two_thesis_motor_sets_are_told_apart():
    """A recording made with the filtered-test set (R 1.1, L 5.2 mH) identifies near it, not near
    the chosen set (R 0.7, L 0.184 mH) the fit starts from."""
    extra = {"motor": {"resistance_ohm": 1.1, "inductance_h": 5.2e-3}}
    run, raw = record({}, seed=3, extra=extra)
    res = idf.identify([run], idf.base_params(), free=["R", "L", "kt", "J", "F0"], settings=QUICK)
    est = {e.name: e for e in res.estimates}
    assert est["R"].value == pytest.approx(1.1, rel=0.1)
    assert est["L"].identified and est["L"].value == pytest.approx(5.2e-3, rel=0.3)


def test_only_p_to_not_p_shifts_leave_the_spring_preload_unidentified():
    """Spring loaded from the start, shifts only: the spring never acts on anything the sensors
    see (it stays caged between the latched runners), so its preload is reported unidentified,
    never invented."""
    events = [Event(0.1 + 0.4 * k, "gear", int(g)) for k, g in enumerate([1, 0, 1, 0, 1])]
    run, raw = record({}, seed=5, events=events, duration_s=2.2, extra={"initial": {"spring_loaded": True}})
    res = idf.identify([run], idf.base_params(), free=["R", "kt", "J", "F0"], settings=QUICK)
    est = {e.name: e for e in res.estimates}
    assert not est["F0"].identified and est["F0"].value == est["F0"].base and est["F0"].note
    assert est["R"].identified


def test_a_csv_export_identifies_writes_a_preset_the_nodes_take_and_validates(tmp_path):
    run, raw = record(dict(R=1.2), seed=2)
    csv = tmp_path / "daq.csv"
    to_csv(run, csv)
    preset = tmp_path / "preset.yaml"
    out = subprocess.run(CLI + ["identify", str(csv), "--free", "R,kt", "--out", str(preset), "--json",
                                "--plot", str(tmp_path / "fit.png")], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    r = next(e for e in res["estimates"] if e["name"] == "R")
    assert r["value"] == pytest.approx(true_value(raw, "R"), rel=0.05)
    p = load_plant_params([preset])                      # what --params and the plant node read
    assert p.motor.resistance_ohm == pytest.approx(r["value"])
    assert (tmp_path / "fit.png").stat().st_size > 10_000
    val = subprocess.run(CLI + ["validate", str(csv), "--params", str(preset), "--json"], capture_output=True,
                         text=True, timeout=120)
    assert val.returncode == 0, val.stdout + val.stderr
    assert json.loads(val.stdout)["ok"]
    # the base model (R 30 % off... here 20 %) is worse than the identified one
    base = json.loads(subprocess.run(CLI + ["validate", str(csv), "--json"], capture_output=True, text=True,
                                     timeout=120).stdout)
    assert base["nrmse"]["current"] > json.loads(val.stdout)["nrmse"]["current"]


@pytest.mark.parametrize("content, fragment", [
    (b"\x89MCAP0\r\n" + b"\x00" * 40, "damaged"),
    (b"time_s,voltage_v,current_a\n0,1,2\n", "missing column position_m"),
    (b"time_s,voltage_v,current_a,position_m\n" + b"".join(b"%g,3,0.5,0.01\n" % (k * 1e-3) for k in range(50)),
     "one constant voltage and no motion"),
    (b"time_s,voltage_v,current_a,position_m\n" + b"".join(b"%g,3,0.5,0.01\n" % (1 - k * 1e-3) for k in range(50)),
     "not increasing"),
])
def test_bad_input_is_a_one_line_error_not_a_traceback(tmp_path, content, fragment):
    path = tmp_path / ("bad.mcap" if content.startswith(b"\x89MCAP") else "bad.csv")
    path.write_bytes(content)
    out = subprocess.run(CLI + ["identify", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert fragment in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_a_recording_without_the_needed_topics_says_which(tmp_path):
    from parkact_bag.writer import BagWriter
    w = BagWriter(tmp_path / "status_only.mcap")
    w.add_topic("/parkact/status", "parkact_msgs/msg/ActuatorStatus", "")
    w.close()
    out = subprocess.run(CLI + ["identify", str(tmp_path / "status_only.mcap")], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and "/parkact/motor_command" in out.stderr and "Traceback" not in out.stderr


def test_unknown_free_parameter_is_refused_with_the_known_ones():
    run, _ = record({}, seed=1, events=[Event(0.4, "gear", 1)], duration_s=0.7)
    with pytest.raises(RunDataError, match="known: R, L"):
        idf.identify([run], idf.base_params(), free=["R", "bogus"], settings=QUICK)


def test_bench_identify_runs_the_hidden_plant_study_and_judges_each_estimate_against_its_truth():
    out = subprocess.run(CLI + ["bench", "identify", "--cases", "1", "--json"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    figures = json.loads(out.stdout)
    assert figures["max_rel_error"] is not None and figures["identify_s"] > 0
    st = figures["study"]
    assert st["cases"] == 1 and set(st["counts"]) == set(idf.load_settings()["study"]["tolerance"])
    # R is excited by every move: identified and within its 5 % in a random hidden plant
    assert st["counts"]["R"][:2] == [1, 1] and abs(st["errors"][0]["R"]) <= 0.05
    bad = subprocess.run(CLI + ["bench", "identify", "--cases", "-1"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--cases -1" in bad.stderr


def test_the_cluster_robust_spread_sees_errors_that_run_over_a_cluster():
    """``_cluster_sd`` on a straight-line fit: with independent residuals it is about the
    classic ``s^2 (J^T J)^-1``; with residuals shared by each cluster (what a realignment error
    over a whole move does) it is several times wider, as the spread of the fitted mean is."""
    from types import SimpleNamespace
    rng = np.random.default_rng(3)
    n, g = 4000, 20
    clusters = np.repeat(np.arange(g), n // g)
    jac = np.ones((n, 1))                           # fitting a mean: J = 1
    keep = np.array([True])
    white = rng.normal(0.0, 1.0, n)
    classic = float(np.std(white) / np.sqrt(n))
    sd_white = idf._cluster_sd(SimpleNamespace(jac=jac, fun=white - white.mean()), keep, clusters)[0][0]
    assert 0.6 * classic < sd_white < 1.6 * classic
    shared = rng.normal(0.0, 1.0, g)[clusters] + 0.1 * rng.normal(0.0, 1.0, n)
    sd_shared = idf._cluster_sd(SimpleNamespace(jac=jac, fun=shared - shared.mean()), keep, clusters)[0][0]
    assert sd_shared > 10 * float(np.std(shared) / np.sqrt(n))
    # one cluster tells nothing of the spread between clusters: the model-based one stands
    assert idf._cluster_sd(SimpleNamespace(jac=jac, fun=white), keep, np.zeros(n)) is None


def test_the_bootstrap_widens_the_intervals_and_the_hidden_values_lie_inside():
    """The intervals with and without the bootstrap on one recording: never narrower with it,
    and with it the hidden plant's R, kt and F0 inside theirs (2 of 10 seeded cases covered
    before it, in the study of `parkact bench identify --cases 10`)."""
    factors = dict(R=1.25, kt=0.93, J=0.85, F0=1.12, friction_dynamic=1.3)
    run, raw = record(factors, seed=11)
    plain = {e.name: e for e in idf.identify([run], idf.base_params(), settings=dict(QUICK, bootstrap=0)).estimates}
    boot = {e.name: e for e in idf.identify([run], idf.base_params(), settings=QUICK).estimates}
    for name in ("R", "kt", "F0"):
        p, b = plain[name], boot[name]
        assert p.identified and b.identified, (p, b)
        assert b.ci95[1] / b.ci95[0] >= p.ci95[1] / p.ci95[0] * (1 - 1e-9), (p, b)
        assert b.ci95[0] <= true_value(raw, name) <= b.ci95[1], (name, b, true_value(raw, name))


def test_the_interval_widens_for_spreads_estimated_from_few_samples():
    """Welch-Satterthwaite (JCGM 100:2008 G.4): two equal spreads of 4 degrees of freedom each
    make one of 8; a spread that dominates keeps its own; Student's t then widens the 95 %
    interval beyond 1.96 (2.31 for 8, 2.78 for 4), and ``effective_dof: false`` keeps 1.96."""
    nu = idf.welch_satterthwaite([np.array([1.0, 1.0]), np.array([1.0, 1e-3])],
                                 [np.array([4.0, 4.0]), np.array([4.0, 4.0])])
    assert nu[0] == pytest.approx(8.0) and nu[1] == pytest.approx(4.0, rel=1e-3)
    k = idf.coverage_factor(nu, {"effective_dof": True})
    assert k[0] == pytest.approx(2.306, abs=1e-3) and k[1] == pytest.approx(2.776, abs=1e-3)
    assert list(idf.coverage_factor(nu, {"effective_dof": False})) == [1.96, 1.96]
    # many degrees of freedom: the normal quantile again
    assert idf.coverage_factor(np.array([1e6]), {"effective_dof": True})[0] == pytest.approx(1.96, abs=1e-3)
