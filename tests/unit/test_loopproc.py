"""The loop process's parts without a process: the frame ring, the bounded boxes, the watchdog's
judgement, errors across the pipe, and the operator interface each loop-like class implements."""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import time
from collections.abc import Iterator

import numpy as np
import pytest

from tests.waiting import wait_for
from usvdash.control.supervisor import SupervisorError
from usvdash.errors import ConfigError
from usvdash.live import LiveLoop
from usvdash.loopproc import LoopClient
from usvdash.loopproc.channel import Mailbox, Outbox
from usvdash.loopproc.frames import SLOTS, FrameReader, FrameWriter, remove_stale
from usvdash.loopproc.messages import Reply, Request, error_of, raise_error
from usvdash.loopproc.watchdog import SILENT_S, LoopWatch, dead_status
from usvdash.operator import OPERATOR_COMMANDS, OPERATOR_QUERIES, LoopUnavailable, OperatorInterface
from usvdash.pipeline.rates import PeriodMeter
from usvdash.recording.player import ReadOnlyReplay, ReplayPlayer
from usvdash.recording.rerun_live import ReplayLoop
from usvdash.types import Box


@pytest.fixture
def ring() -> Iterator[tuple[FrameWriter, FrameReader]]:
    writer, reader = FrameWriter(f"usvdash-test-{time.monotonic_ns()}"), FrameReader()
    yield writer, reader
    reader.close()
    writer.close()


def test_the_ring_gives_back_the_message_and_the_image(ring: tuple[FrameWriter, FrameReader]) -> None:
    writer, reader = ring
    image = np.arange(48 * 64 * 3, dtype=np.uint8).reshape(48, 64, 3)
    name, slot = writer.write(1, b"message-1", image)
    got = reader.read(name, slot, 1)
    assert got is not None and got.message == b"message-1"
    assert got.image_bgr is not None and np.array_equal(got.image_bgr, image)
    name, slot = writer.write(2, b"no image", None)
    got = reader.read(name, slot, 2)
    assert got is not None and got.message == b"no image" and got.image_bgr is None


def test_a_slot_overwritten_before_it_is_read_is_skipped_not_mixed(ring: tuple[FrameWriter, FrameReader]) -> None:
    writer, reader = ring
    name, slot = writer.write(1, b"old", None)
    writer.write(1 + SLOTS, b"new", None)  # the same slot, SLOTS frames later: the newest wins
    assert reader.read(name, slot, 1) is None
    assert reader.torn == 1
    assert reader.read(name, slot, 1 + SLOTS).message == b"new"  # type: ignore[union-attr]


def test_a_larger_frame_gets_a_new_segment(ring: tuple[FrameWriter, FrameReader]) -> None:
    writer, reader = ring
    first, _ = writer.write(1, b"x", np.zeros((10, 10, 3), np.uint8))
    big = np.full((100, 120, 3), 7, np.uint8)
    second, slot = writer.write(2, b"y" * 200_000, big)
    assert second != first
    got = reader.read(second, slot, 2)
    assert got is not None and len(got.message) == 200_000 and got.image_bgr.shape == (100, 120, 3)  # type: ignore[union-attr]


BIG = b"x" * (1 << 20)
"""Larger than a pipe's buffer: the sender thread blocks in its write until someone reads."""


def test_the_outbox_keeps_the_newest_stream_messages_and_sends_replies_first() -> None:
    receive, send = mp.Pipe(duplex=False)
    box = Outbox(send, keep=4)
    box.stream(BIG)
    wait_for("the sender took the big message", lambda: not box._stream, 10.0, every_s=0.005)
    for i in range(10):  # the API reads nothing meanwhile: only the newest 4 are kept
        box.stream(i)
    box.send_now(Reply(7))
    assert box.dropped == 6
    got = [receive.recv() for _ in range(6)]
    assert got[0] == BIG and got[1] == Reply(7) and got[2:] == [6, 7, 8, 9]
    box.close()


def test_the_outbox_takes_messages_after_the_api_is_gone() -> None:
    receive, send = mp.Pipe(duplex=False)
    receive.close()  # the API process died
    box = Outbox(send, keep=2)
    box.stream("first")
    wait_for("the broken pipe seen", lambda: box.broken, 10.0, every_s=0.005)
    for i in range(1000):  # the loop keeps publishing: nothing raises, at most 2 kept
        box.stream(i)
    assert len(box._stream) == 2 and box.dropped >= 998
    box.close()


def test_a_mailbox_the_loop_does_not_read_refuses_at_once() -> None:
    receive, send = mp.Pipe(duplex=False)
    box = Mailbox(send, size=2)
    with pytest.raises(LoopUnavailable, match="not taking commands"):
        for _ in range(5):  # one in the blocked write, two queued, then refused
            box.put(BIG)
    receive.close()


def test_the_watchdog_names_a_killed_loop_and_a_silent_one() -> None:
    assert LoopWatch(None, 100.0).fault(100.0 + SILENT_S / 2) is None
    assert "not answered for" in (LoopWatch(None, 100.0).fault(100.0 + SILENT_S + 0.5) or "")
    killed = LoopWatch(-9, 100.0)
    assert killed.dead and "killed by signal 9" in (killed.fault(100.0) or "")
    assert "exited with code 1" in (LoopWatch(1, 100.0).fault(100.0) or "")
    status = dead_status({"armed": True, "mode": "auto", "fault": None, "loop_hz": 50.0}, "gone")
    assert status["armed"] is False and status["mode"] == "idle" and status["loop_hz"] == 0.0
    assert status["fault"] == "gone"


@pytest.mark.parametrize("exc", [SupervisorError("no", "no_lease"), ConfigError("bad"), ValueError("v")])
def test_errors_cross_the_pipe_as_what_they_were(exc: Exception) -> None:
    kind, text, reason = pickle.loads(pickle.dumps(error_of(exc)))
    with pytest.raises(type(exc)) as raised:
        raise_error(kind, text, reason)
    assert str(raised.value) == str(exc)
    if isinstance(exc, SupervisorError):
        assert raised.value.reason == "no_lease"  # type: ignore[attr-defined]


def test_a_request_pickles_with_its_box() -> None:
    request = Request(1, "select_target", ("op", Box(1, 2, 3, 4)), {}, time.monotonic() + 1)
    assert pickle.loads(pickle.dumps(request)) == request


@pytest.mark.parametrize("cls", [LiveLoop, LoopClient, ReplayPlayer, ReplayLoop])
def test_every_loop_the_api_drives_has_the_whole_operator_interface(cls: type) -> None:
    missing = [name for name in (*OPERATOR_COMMANDS, *OPERATOR_QUERIES, "status", "start", "stop")
               if not callable(getattr(cls, name, None))]
    assert missing == []
    protocol = {n for n in dir(OperatorInterface) if not n.startswith("_")} - {"bus"}
    assert protocol <= set(dir(cls))


def test_the_replay_player_refuses_commands_by_name(tmp_path: object) -> None:
    player = ReplayPlayer.__new__(ReplayPlayer)  # no recording needed to refuse
    with pytest.raises(ReadOnlyReplay, match="arm: this is a replay"):
        player.arm("op")
    with pytest.raises(AttributeError):
        player.no_such_command  # type: ignore[attr-defined]  # noqa: B018 - no catch-all any more
    assert player.tracked_box() is None


def test_the_period_meter_reports_median_and_worst_over_its_window() -> None:
    meter = PeriodMeter(window_s=10.0)
    assert meter.summary() is None
    t = 0.0
    for dt in [0.02] * 9 + [0.05]:
        t += dt
        meter.tick(t, 0.1)
    summary = meter.summary()
    assert summary is not None
    assert summary["median_ms"] == pytest.approx(20.0) and summary["worst_ms"] == pytest.approx(50.0)
    assert summary["frame_age_median_ms"] == pytest.approx(100.0)
    meter.tick(t + 20.0, None)  # everything older than the window goes
    assert meter.summary()["periods"] == 1  # type: ignore[index]


@pytest.mark.parametrize("cls", [LoopClient, ReplayPlayer])
def test_each_command_takes_what_the_in_process_loop_takes(cls: type) -> None:
    """A parameter added to a LiveLoop command (as ``sent_s`` was) must reach the loop process too."""
    import inspect

    for name in (*OPERATOR_COMMANDS, *OPERATOR_QUERIES):
        live = list(inspect.signature(getattr(LiveLoop, name)).parameters)
        other = list(inspect.signature(getattr(cls, name)).parameters)
        assert other == live, f"{cls.__name__}.{name}{other} != LiveLoop.{name}{live}"


def test_a_client_without_its_process_refuses_commands_and_quietly_takes_heartbeats() -> None:
    from usvdash.config import load_settings
    from usvdash.loopproc import HostOptions

    client = LoopClient(load_settings(), HostOptions())
    with pytest.raises(LoopUnavailable, match="not running"):
        client.arm("op")
    client.heartbeat("op")  # a control socket's bookkeeping never fails
    client.control_link_closed("op")
    client._status = {"lease_holder": "other", "estop": False}
    with pytest.raises(SupervisorError, match="does not hold the control lease") as refused:
        client.manual("op", 0.5, 0.0)
    assert refused.value.reason == "no_lease"
    with pytest.raises(ValueError, match="surge"):
        client.manual("other", float("nan"), 0.0)


def test_segments_of_a_killed_server_are_swept_and_a_live_ones_kept() -> None:
    import subprocess
    import sys

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    dead_pid = int(gone.stdout)
    dead = FrameWriter(f"usvdash-{dead_pid}-{time.monotonic_ns()}")
    live = FrameWriter(f"usvdash-{os.getpid()}-{time.monotonic_ns()}")
    try:
        dead_name, _ = dead.write(1, b"x", None)
        live_name, _ = live.write(1, b"y", None)
        removed = remove_stale()
        assert dead_name in removed and live_name not in removed
    finally:
        dead.close()
        live.close()


def test_the_loop_asks_for_its_priority_and_runs_on_without_the_right(
        monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    from usvdash.loopproc import host

    asked: list[tuple[int, int, int]] = []
    monkeypatch.setattr(os, "setpriority", lambda which, who, nice: asked.append((which, who, nice)))
    host._set_priority(-10)
    assert asked == [(os.PRIO_PROCESS, 0, -10)]

    def refuse(which: int, who: int, nice: int) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "setpriority", refuse)
    with caplog.at_level("WARNING", logger="usvdash.loopproc.host"):
        host._set_priority(-10)  # no CAP_SYS_NICE: a warning, no exception
    assert "control.loop_niceness -10 needs CAP_SYS_NICE" in caplog.text
