"""The token buckets, the link clock and the display-name rules (pure; fake clocks, no sleeps)."""

from __future__ import annotations

import pytest

from usvdash.api.link_clock import LinkClock
from usvdash.api.names import check_display_name, fold
from usvdash.api.rate_limit import RateLimits, TokenBucket
from usvdash.config import LimitSettings, RateSettings


class FakeClock:
    def __init__(self) -> None:
        self.t_s = 10.0

    def __call__(self) -> float:
        return self.t_s


def test_a_bucket_allows_its_burst_then_its_rate() -> None:
    bucket = TokenBucket.full(RateSettings(per_s=2.0, burst=3.0), 0.0)
    assert [bucket.take(0.0) for _ in range(3)] == [0.0, 0.0, 0.0]
    assert bucket.take(0.0) == pytest.approx(0.5)  # the next token in half a second
    assert bucket.take(0.5) == 0.0 and bucket.take(0.5) > 0.0


def test_one_client_over_its_limit_does_not_spend_the_shared_bucket() -> None:
    clock = FakeClock()
    limits = RateLimits(LimitSettings(open_route=RateSettings(per_s=1.0, burst=2.0),
                                      open_route_total=RateSettings(per_s=1.0, burst=3.0)), clock=clock)
    assert limits.check("open_route", "a") is None and limits.check("open_route", "a") is None
    refused = limits.check("open_route", "a")
    assert refused is not None and refused.scope == "client" and "api.limits" in str(refused)
    assert limits.check("open_route", "b") is None  # the shared bucket still had a token for b
    total = limits.check("open_route", "c")
    assert total is not None and total.scope == "total" and "all clients together" in str(total)
    clock.t_s += 1.0
    assert limits.check("open_route", "c") is None  # c's own token was given back


def test_socket_message_kinds_have_buckets_of_their_own() -> None:
    limits = RateLimits(LimitSettings(socket_message=RateSettings(per_s=1.0, burst=1.0)), clock=FakeClock())
    assert limits.check("heartbeat", "op") is None
    assert limits.check("heartbeat", "op") is not None
    assert limits.check("ack", "op") is None  # another kind: another bucket


def test_the_client_table_is_bounded() -> None:
    limits = RateLimits(LimitSettings(), clock=FakeClock(), max_keys=100)
    for i in range(1000):
        limits.check("open_route", f"10.0.{i // 256}.{i % 256}")
    assert len(limits) == 100


def test_queued_messages_after_a_stall_do_not_count_but_fresh_ones_do() -> None:
    clock = LinkClock(stall_s=0.5)
    offset_s = 1000.0  # the client's clock starts elsewhere
    for i in range(20):  # 20 Hz, 2 ms on the wire
        t = i * 0.05
        assert clock.sent_s(t * 1000.0, offset_s + t + 0.002) == pytest.approx(offset_s + t, abs=0.003)
    # the server froze at 1.0 s for 2 s; the client sent 40 messages meanwhile, read at 3.0 s
    backlog = [clock.sent_s((1.0 + i * 0.05) * 1000.0, offset_s + 3.0 + i * 1e-4) for i in range(40)]
    assert backlog == [None] * 40  # the newest was sent 0.05 s before the return: still a backlog
    assert clock.sent_s(3.05 * 1000.0, offset_s + 3.052) == pytest.approx(offset_s + 3.05, abs=0.003)


def test_a_short_delay_is_not_a_stall_and_a_late_message_counts_as_old() -> None:
    clock = LinkClock(stall_s=0.5)
    assert clock.sent_s(0.0, 5.0) == 5.0
    # 0.3 s late: counted as of when it was sent (within the offset's drift allowance)
    assert clock.sent_s(100.0, 5.4) == pytest.approx(5.1, abs=1e-3)
    with pytest.raises(ValueError, match="t_ms must be a finite number"):
        clock.sent_s(float("nan"), 6.0)


@pytest.mark.parametrize(("name", "match"), [
    ("\u3164", "visible"), ("\u2800", "BRAILLE PATTERN BLANK"), ("a\u200db", "ZERO WIDTH JOINER"),
    ("a\u2028b", "LINE SEPARATOR"), ("p\u0430ypal", "CYRILLIC, LATIN"), ("\u0301x", "combining mark"),
    ("...", None),
])
def test_names_that_cannot_be_told_apart_are_refused(name: str, match: str | None) -> None:
    if match is None:
        assert check_display_name(name) == "..."  # signs are visible
        return
    with pytest.raises(ValueError, match=match):
        check_display_name(name)


def test_names_are_normalised_and_folded() -> None:
    assert check_display_name("  Ａｌｉｃｅ   B  ") == "Alice B"
    assert fold("ALICE b") == fold("alice  B") == fold("ａｌｉｃｅ b")
    assert check_display_name("日本のボート") == "日本のボート"  # Han, Hiragana and Katakana mix in Japanese
