"""The real-time plant's deadlines and rest (parkact_common/deadline.py), on a clock the test
moves; the same loop without ROS (parkact_tools/loop_floor.py), for real."""
import os
import subprocess
import sys

import pytest

from parkact_common.deadline import Deadlines, Rest
import json


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_late_ticks_are_caught_up_and_counted_a_long_stall_gives_periods_up():
    clock = FakeClock()
    d = Deadlines(1e-3, max_catch_up=5, clock=clock)
    for k in range(10):                       # on time, 20 us late each
        clock.t = d.next_s + 20e-6
        d.done(d.lateness())
    assert d.ticks == 10 and d.late == 0 and d.lost == 0
    assert d.percentile_s(50) == pytest.approx(20e-6, abs=1.1e-6)
    clock.t = d.next_s + 2.5e-3               # 2.5 periods late: caught up, tick by tick
    for _ in range(3):
        d.done(d.lateness())
    assert d.late == 2 and d.lost == 0        # 2.5 and 1.5 periods late; the third 0.5
    assert d.until_next() > 0 or d.lateness() < 1e-3
    clock.t = d.next_s + 0.05                 # a 50 ms stall: beyond the catch-up limit
    d.done(d.lateness())
    assert d.lost == 50 and 0 < d.until_next() <= 1e-3 + 1e-9     # the deadlines it slept through
    assert d.max_lateness_s == pytest.approx(0.05)
    assert d.percentile_s(99) >= 1e-3 and "periods lost" in d.summary()


def test_a_period_must_be_positive():
    with pytest.raises(ValueError):
        Deadlines(0.0)


def test_under_fifo_the_loop_rests_once_a_period_and_polls_the_rest():
    rest = Rest(1e-4, spin_s=2e-4)
    assert rest.block_s(9e-4) == 1e-4          # right after a tick: one rest
    assert rest.block_s(7e-4) == 0.0           # then polls up to the deadline
    assert rest.block_s(1e-5) == 0.0
    rest.ticked()
    assert rest.block_s(2.5e-4) == 0.0         # a tick that overran: no room for a rest
    rest.ticked()
    assert rest.block_s(5e-4) == 1e-4


def test_under_the_normal_scheduler_the_loop_blocks_until_shortly_before_the_deadline():
    rest = Rest(None, spin_s=2e-4)
    assert rest.block_s(9e-4) == pytest.approx(7e-4)
    assert rest.block_s(3e-4) == pytest.approx(1e-4)      # woken early: blocks again
    assert rest.block_s(1.5e-4) == 0.0                    # the last stretch is polled


def _loop_floor(*args):
    return subprocess.run([sys.executable, "-m", "parkact_sim.loop_floor", *args],
                          capture_output=True, text=True, timeout=60)


def test_loop_floor_ticks_the_plant_core_on_deadlines_and_reports_as_the_plant_does():
    out = _loop_floor("--duration", "0.4")
    assert out.returncode == 0, out.stderr
    f = json.loads(out.stdout)
    assert f["ticks"] == 400                   # counted after the warm-up, as the plant counts them
    assert 0.0 <= f["p50_s"] <= f["p99_s"] <= f["max_s"]
    # (a loaded machine may miss more periods than it ticks: CI at ca49d10 lost 271 beside 216 late)
    assert f["missed"] == f["late"] + f["lost"] and f["late"] <= f["ticks"]


def test_loop_floor_refuses_a_bad_duration():
    out = _loop_floor("--duration", "nan")
    assert out.returncode == 2 and "--duration" in out.stderr and "Traceback" not in out.stderr


def test_runs_of_one_loop_combine_into_summed_counts_and_the_worst_percentiles():
    from parkact_sim.loop_figures import combine

    def run(ticks, p50_us, p99_us, max_us, late, lost, causes):
        return {"ticks": ticks, "p50_s": p50_us * 1e-6, "p99_s": p99_us * 1e-6, "max_s": max_us * 1e-6,
                "late": late, "lost": lost, "missed": late + lost, "missed_by_cause": causes, "priority": "x"}
    both = combine([run(1000, 1, 20, 900, 0, 0, {}), run(2000, 3, 10, 4000, 3, 2, {"tick": 4, "wake-up": 1})])
    assert (both["ticks"], both["late"], both["lost"], both["missed"]) == (3000, 3, 2, 5)
    assert (both["p50_s"], both["p99_s"], both["max_s"]) == pytest.approx((3e-6, 20e-6, 4e-3))
    assert both["missed_by_cause"] == {"tick": 4, "wake-up": 1}


def test_missed_periods_are_counted_under_what_held_the_loop_up():
    from parkact_common.deadline import LastStep
    clock = FakeClock()
    d = Deadlines(1e-3, max_catch_up=5, clock=clock)
    step = LastStep(clock)

    def tick(work_s=10e-6):
        def work(_late_s):
            clock.t += work_s
        d.run(work, step)

    clock.t = d.next_s + 1e-6
    tick()
    t0 = clock()                                  # a 100 us rest that ends 2.5 ms late
    clock.t = d.next_s + 2.5e-3
    step.done("wake-up", t0)
    for _ in range(3):                            # 2.5 and 1.5 periods late (the stall's), then 0.5
        tick()
    assert d.missed_by == {"wake-up": 2}
    step.done("take", clock())                   # a short step, then 3 ms off the CPU
    clock.t = d.next_s + 3e-3
    while d.lateness() > 0:                       # 3, 2.01 and 1.02 periods late, then on time
        tick()
    assert d.missed_by == {"wake-up": 2, "preempted": 3}
    clock.t = d.next_s
    tick(work_s=8e-3)                             # a tick that runs 8 periods: those are given up
    assert d.missed_by["tick"] == d.lost == 8
    assert d.late + d.lost == sum(d.missed_by.values())
    f = d.figures()
    assert (f["missed"], f["missed_by_cause"], f["max_s"]) == (d.late + d.lost, d.missed_by, d.max_lateness_s)
    assert d.summary().endswith("missed by cause: tick 8, preempted 3, wake-up 2")
    d.reset_stats()
    assert d.missed_by == {} and "cause" not in d.summary()


BLAS_THREADS = ("from threadpoolctl import threadpool_info\n"
                "print(json.dumps([i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas']))\n")


def _blas_threads(code: str, **env) -> list[int]:
    out = subprocess.run([sys.executable, "-c", "import json\n" + code + BLAS_THREADS], capture_output=True,
                         text=True, timeout=60,
                         env={k: v for k, v in os.environ.items() if not k.endswith("NUM_THREADS")} | env)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


def test_a_node_process_runs_blas_on_one_thread():
    """A BLAS worker spinning after a call, raised to SCHED_FIFO with a real-time plant's other
    threads, took the controller's core for 100 ms a shift: every node limits BLAS to one thread
    before it starts (``parkact_ros.node_main``), numpy's and scipy's copies both, loaded before."""
    if (os.cpu_count() or 1) > 1:
        assert max(_blas_threads("import numpy, scipy.linalg\n")) > 1     # (what it would have)
    after = _blas_threads("import numpy, scipy.linalg\nfrom parkact_common.blas import one_blas_thread\n"
                          "one_blas_thread()\n")
    assert after and all(n == 1 for n in after), after


def test_the_cli_runs_blas_on_one_thread_and_a_count_in_the_environment_wins():
    """``parkact`` limits BLAS before a verb loads numpy or scipy (beside a real-time stack,
    ``bench identify`` took 144 s on two threads, 32 s on one); a count the user set stays."""
    cli_then_numpy = ("from parkact_cli.main import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
                      "import numpy, scipy.linalg\n")
    after = _blas_threads(cli_then_numpy)
    assert len(after) >= 2 and all(n == 1 for n in after), after
    assert all(n == 2 for n in _blas_threads(cli_then_numpy, OPENBLAS_NUM_THREADS="2")), "the user's count"
