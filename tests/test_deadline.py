"""The real-time plant's deadlines (parkact_common/deadline.py), on a clock the test moves."""
import pytest

from parkact_common.deadline import Deadlines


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
