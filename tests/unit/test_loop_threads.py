"""The serve threads' pacing, on an injected clock: when the next period is due, what a late one owes.

Periods of 1/32 s and stalls in 32ths keep the arithmetic exact.
"""

from __future__ import annotations

from usvdash.loop.threads import MAX_CATCH_UP_S, Pacer

PERIOD_S = 1.0 / 32


def test_on_time_periods_wait_out_the_rest_of_their_period() -> None:
    pacer = Pacer(PERIOD_S, 1.0, simulated=True, now_s=100.0)
    assert pacer.after_period(100.0 + PERIOD_S / 4) == (PERIOD_S * 3 / 4, 0)
    # the next deadline follows the schedule, not the time the period happened to end
    assert pacer.after_period(100.0 + PERIOD_S) == (PERIOD_S, 0)


def test_the_simulator_makes_up_a_stall_back_to_back() -> None:
    pacer = Pacer(PERIOD_S, 1.0, simulated=True, now_s=0.0)
    wait_s, owed = pacer.after_period(PERIOD_S + 0.5)  # the period ended half a second late
    assert wait_s == 0.0 and owed == 16
    assert pacer.after_period(PERIOD_S + 0.5 + PERIOD_S / 2) == (PERIOD_S / 2, 0)  # on time again


def test_a_faster_simulator_owes_its_own_seconds() -> None:
    pacer = Pacer(PERIOD_S, 2.0, simulated=True, now_s=0.0)
    assert pacer.after_period(PERIOD_S / 2 + 0.25) == (0.0, 16)  # 0.25 s of wall = 0.5 s simulated


def test_a_long_stall_is_made_up_only_to_the_cap() -> None:
    pacer = Pacer(PERIOD_S, 1.0, simulated=True, now_s=0.0)
    assert pacer.after_period(PERIOD_S + 10.0) == (0.0, round(MAX_CATCH_UP_S / PERIOD_S))


def test_a_real_boat_that_fell_behind_gets_no_burst() -> None:
    pacer = Pacer(PERIOD_S, 1.0, simulated=False, now_s=0.0)
    assert pacer.after_period(PERIOD_S + 0.5) == (0.0, 0)
    assert pacer.after_period(PERIOD_S + 0.5) == (PERIOD_S, 0)  # from now on, on schedule
