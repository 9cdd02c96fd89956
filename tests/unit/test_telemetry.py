"""TelemetryBus: latest-value semantics, callbacks that cannot slow publish, asyncio streams fed
from other threads, and slow consumers that skip instead of queueing."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable, Iterator

import pytest

from usvdash.pipeline.telemetry import TelemetryBus


@pytest.fixture()
def bus() -> Iterator[TelemetryBus]:
    bus = TelemetryBus()
    yield bus
    bus.close()


def wait_for(predicate: Callable[[], object], timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return bool(predicate())


def test_latest_value_and_version(bus: TelemetryBus) -> None:
    assert bus.latest("thrust") is None
    assert bus.latest("thrust", default=0.0) == 0.0
    assert bus.version("thrust") == 0
    for i in range(5):
        bus.publish("thrust", i)
    bus.publish("range_m", 8.0)
    assert bus.latest("thrust") == 4
    assert bus.version("thrust") == 5
    assert bus.version("range_m") == 1
    assert bus.snapshot() == {"thrust": 4, "range_m": 8.0}
    assert bus.topics() == ["range_m", "thrust"]


def test_publish_from_many_threads_counts_every_publish(bus: TelemetryBus) -> None:
    def worker(k: int) -> None:
        for i in range(500):
            bus.publish("x", (k, i))

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert bus.version("x") == 2000
    assert bus.latest("x")[1] == 499


def test_decorator_returns_function_and_callback_gets_newest(bus: TelemetryBus) -> None:
    seen: list[int] = []

    @bus.on("state")
    def record(value: int) -> None:
        seen.append(value)

    assert callable(record) and record.__name__ == "record"
    for i in range(10):
        bus.publish("state", i)
    assert wait_for(lambda: seen and seen[-1] == 9)
    assert seen == sorted(seen)  # in order, possibly coalesced


def test_slow_or_failing_callback_never_blocks_publish(bus: TelemetryBus) -> None:
    calls: list[int] = []
    release = threading.Event()

    entered = threading.Event()

    @bus.on("frame")
    def slow(value: int) -> None:
        entered.set()
        release.wait(10.0)
        calls.append(value)

    @bus.on("frame")
    def broken(value: int) -> None:
        raise RuntimeError("subscriber bug")

    bus.publish("frame", -1)
    assert entered.wait(5.0)  # the callback is now stuck inside
    for i in range(1000):
        bus.publish("frame", i)
    # All 1000 returned while the stuck callback had still not finished its first value.
    assert calls == [] and not release.is_set()
    assert bus.latest("frame") == 999
    release.set()
    assert wait_for(lambda: calls and calls[-1] == 999)
    assert len(calls) < 1000  # the slow subscriber skipped values instead of queueing them
    assert wait_for(lambda: bus.callback_errors >= 1)


def test_stream_from_another_thread_yields_newest_and_skips() -> None:
    bus = TelemetryBus()
    bus.publish("t", -1)

    async def consume() -> list[int]:
        got: list[int] = []

        def producer() -> None:
            for i in range(200):
                bus.publish("t", i)
                time.sleep(0.0005)
            bus.publish("t", 1000)

        async for value in bus.stream("t"):
            got.append(value)
            if len(got) == 1:
                threading.Thread(target=producer).start()
            await asyncio.sleep(0.01)  # a slow consumer
            if value == 1000:
                break
        return got

    got = asyncio.run(asyncio.wait_for(consume(), 5.0))
    bus.close()
    assert got[0] == -1  # the current value comes first
    assert got[-1] == 1000
    assert got == sorted(got)
    assert len(got) < 100  # skipped values, no backlog


class FakeClock:
    """Time that moves only when the test says so; ``sleep`` waits until it has moved enough."""

    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s

    async def sleep(self, delay_s: float) -> None:
        deadline_s = self.now_s + delay_s
        while self.now_s < deadline_s:
            await asyncio.sleep(0)


def test_stream_min_interval_caps_rate_and_close_ends_it() -> None:
    clock = FakeClock()
    bus = TelemetryBus(clock=clock, sleep=clock.sleep)
    period_s, cap_s = 1 / 128, 1 / 16  # exact in binary: no rounding at the boundaries

    async def run() -> tuple[list[float], list[int]]:
        stamps: list[float] = []
        values: list[int] = []

        async def consumer() -> None:
            async for value in bus.stream("hz", min_interval_s=cap_s):
                stamps.append(clock())
                values.append(value)

        task = asyncio.create_task(consumer())
        for i in range(64):  # 64 publishes over 0.5 s at 128 Hz
            clock.now_s = i * period_s
            bus.publish("hz", i)
            for _ in range(10):  # let the consumer run to its next wait
                await asyncio.sleep(0)
        clock.now_s = 64 * period_s
        for _ in range(10):
            await asyncio.sleep(0)
        bus.close()
        await asyncio.wait_for(task, 2.0)  # ends because the bus closed
        return stamps, values

    stamps, values = asyncio.run(run())
    # One value per 1/16 s, each the newest at that moment, and the last one not lost.
    assert values == [0, 8, 16, 24, 32, 40, 48, 56, 63]
    assert stamps == [k * cap_s for k in range(9)]


def test_stream_rejects_negative_interval(bus: TelemetryBus) -> None:
    async def run() -> None:
        async for _ in bus.stream("x", min_interval_s=-1.0):
            pass

    with pytest.raises(ValueError, match="min_interval_s must be >= 0"):
        asyncio.run(run())
