"""TelemetryBus: latest-value semantics, callbacks that cannot slow publish, asyncio streams fed
from other threads, and slow consumers that skip instead of queueing."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from usvdash.pipeline.telemetry import TelemetryBus


@pytest.fixture()
def bus():
    bus = TelemetryBus()
    yield bus
    bus.close()


def wait_for(predicate, timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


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

    @bus.on("frame")
    def slow(value: int) -> None:
        release.wait(2.0)
        calls.append(value)

    @bus.on("frame")
    def broken(value: int) -> None:
        raise RuntimeError("subscriber bug")

    t0 = time.perf_counter()
    for i in range(1000):
        bus.publish("frame", i)
    elapsed_s = time.perf_counter() - t0
    assert elapsed_s < 0.5  # 1000 publishes while the callback is stuck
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


def test_stream_min_interval_caps_rate_and_close_ends_it() -> None:
    bus = TelemetryBus()

    async def run() -> tuple[list[float], list[int]]:
        stamps: list[float] = []
        values: list[int] = []

        async def consumer() -> None:
            async for value in bus.stream("hz", min_interval_s=0.05):
                stamps.append(time.monotonic())
                values.append(value)

        task = asyncio.create_task(consumer())
        for i in range(60):  # 60 publishes over ~0.3 s at ~200 Hz
            bus.publish("hz", i)
            await asyncio.sleep(0.005)
        await asyncio.sleep(0.1)
        bus.close()
        await asyncio.wait_for(task, 2.0)  # ends because the bus closed
        return stamps, values

    stamps, values = asyncio.run(run())
    gaps = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
    assert len(values) <= 10
    assert min(gaps) >= 0.045
    assert values[-1] == 59


def test_stream_rejects_negative_interval(bus: TelemetryBus) -> None:
    async def run() -> None:
        async for _ in bus.stream("x", min_interval_s=-1.0):
            pass

    with pytest.raises(ValueError, match="min_interval_s must be >= 0"):
        asyncio.run(run())
