"""``LoopClient``: the API process's side of the loop process, an ``OperatorInterface``.

``start`` spawns the loop process (``multiprocessing`` ``spawn``: a fresh interpreter, no state
copied from the web server) and waits for its ``Ready``. Commands go out through a bounded
``Mailbox`` and wait for their ``Reply`` at most ``reply_timeout_s`` (``LoopUnavailable``: the
API answers 503), so a stuck or dead loop cannot hang a request. A reader thread feeds the API's
own ``TelemetryBus`` from the loop's stream (telemetry, frames from the shared-memory ring) so the
video, telemetry and control sockets, the 3D scene, the GCS camera and the RTP stream subscribe as
they did to the in-process loop, and keeps the newest status, on which ``status()`` answers at
once. Heartbeats, manual commands and the control link's opening and closing are sent without
waiting (they come many times a second from the event loop); the loop checks them again.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import multiprocessing as mp
import os
import threading
import time
from multiprocessing.connection import wait
from typing import Any

from usvdash.config import KeepInSettings, Settings
from usvdash.control.supervisor import SupervisorError
from usvdash.control.supervisor.teleop import check_axis
from usvdash.errors import ConfigError
from usvdash.loopproc import host
from usvdash.loopproc.channel import Mailbox
from usvdash.loopproc.frames import FrameReader, remove_stale
from usvdash.loopproc.messages import (
    Failed,
    FrameOut,
    Ready,
    Reply,
    Request,
    StatusOut,
    Stop,
    TelemetryOut,
    raise_error,
)
from usvdash.loopproc.watchdog import LoopWatch, dead_status, overlay
from usvdash.operator import LoopUnavailable
from usvdash.pipeline.encode import decode_video_message
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.types import Box
from usvdash.video.frame import FRAME_TOPIC, TrackerFrame

log = logging.getLogger(__name__)

REPLY_TIMEOUT_S = 2.0
START_TIMEOUT_S = 120.0
"""Spawning imports usvdash and builds the tracker (model files) in the new process."""
LOOP_STOP_S = 1.1
"""The loop process's own stop: zero thrust through the gate, threads joined, recording finished."""
KILL_AFTER_S = 0.3
"""Past its stop's bound the loop process gets this long, then SIGTERM, then as long again, SIGKILL."""


class _Pending:
    def __init__(self) -> None:
        self.done = threading.Event()
        self.reply: Reply | None = None


class LoopClient:
    """The loop in its own process, driven through the operator interface.

    Args:
        settings: all settings (sent to the loop process).
        options: how the loop process runs (recording, raw frames for RTP, sim speed).
        reply_timeout_s: the longest a command waits for the loop's answer.
    """

    def __init__(self, settings: Settings, options: host.HostOptions, *,
                 reply_timeout_s: float = REPLY_TIMEOUT_S) -> None:
        self.settings, self.options = settings, options
        self.reply_timeout_s = reply_timeout_s
        self.bus = TelemetryBus()
        self.simulated = False
        self._ids = itertools.count(1)
        self._pending: dict[int, _Pending] = {}
        self._lock = threading.Lock()
        self._status: dict[str, Any] = {}
        self._last_message_s = time.monotonic()
        self._frames = FrameReader()
        self._process: Any = None
        self._events: Any = None
        self._mailbox: Mailbox | None = None
        self._reader: threading.Thread | None = None
        self._stopping = False
        self._stop_sent_s: float | None = None

    # ------------------------------------------------------------------ the process
    @property
    def pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    def start(self, timeout_s: float = START_TIMEOUT_S) -> None:
        """Spawn the loop process and wait until it runs.

        Raises:
            ConfigError: the loop could not be built (its message), or it did not start in time.
        """
        for name in remove_stale():
            log.warning("removed the frame segment %s of a server that was killed", name)
        ctx = mp.get_context("spawn")
        commands_in, commands_out = ctx.Pipe(duplex=False)
        events_in, events_out = ctx.Pipe(duplex=False)
        self._process = ctx.Process(target=host.run, name="usvdash-loop", daemon=False,
                                    args=(self.settings, self.options, commands_in, events_out))
        self._process.start()
        commands_in.close()  # only the loop holds these ends: when we die, it reads EOF
        events_out.close()
        self._events = events_in
        deadline = time.monotonic() + timeout_s
        while True:
            ready = wait([events_in, self._process.sentinel], timeout=max(0.0, deadline - time.monotonic()))
            if events_in in ready:
                try:
                    first = events_in.recv()
                except EOFError:
                    first = None
                if isinstance(first, Ready):
                    break
                if isinstance(first, Failed):
                    self._process.join(5.0)
                    raise_error(first.error_kind, first.error)
                if first is not None and time.monotonic() < deadline:
                    continue  # the loop's first telemetry may overtake its Ready: not an exit
            if ready or time.monotonic() >= deadline:
                self._kill()
                code = self._process.exitcode
                raise ConfigError("the control loop process " + (
                    f"exited with code {code} while starting" if code is not None
                    else f"did not start within {timeout_s:.0f} s") + "; see the log above")
        self._status = first.status
        self.simulated = bool(first.status.get("simulated"))
        self._last_message_s = time.monotonic()
        self._mailbox = Mailbox(commands_out)
        self._reader = threading.Thread(target=self._read, name="usvdash-loop-reader", daemon=True)
        self._reader.start()

    def begin_stop(self) -> None:
        """Ask the loop to stop (zero thrust, recording finished, within ``LOOP_STOP_S``) and return:
        the server's stop calls it first, so the loop stops while the sockets close."""
        proc = self._process
        if self._stop_sent_s is not None or proc is None:
            return
        self._stopping = True
        self._stop_sent_s = time.monotonic()
        if proc.is_alive() and self._mailbox is not None:
            try:
                self._mailbox.put(Stop(timeout_s=LOOP_STOP_S))
            except LoopUnavailable:
                proc.terminate()
            self._mailbox.close()

    def stop(self, timeout_s: float | None = None) -> None:
        """Stop the loop (``begin_stop``) and wait for its exit: until ``LOOP_STOP_S`` plus
        ``KILL_AFTER_S`` after the stop was asked, or ``timeout_s`` from now if that is later; a
        loop that overruns is terminated, then killed."""
        proc = self._process
        if proc is None:
            return
        self.begin_stop()
        assert self._stop_sent_s is not None
        deadline_s = max(self._stop_sent_s + LOOP_STOP_S + KILL_AFTER_S, time.monotonic() + (timeout_s or 0.0))
        proc.join(max(0.0, deadline_s - time.monotonic()))
        if proc.is_alive():
            log.error("the control loop process did not stop in time: terminating it")
            self._kill()
        if self._reader is not None:
            self._reader.join(0.5)
        self._frames.close(unlink=True)
        self.bus.close()

    def _kill(self) -> None:
        proc = self._process
        proc.terminate()
        proc.join(KILL_AFTER_S)
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)

    def watch(self) -> LoopWatch:
        exit_code = None if self._process is None else self._process.exitcode
        return LoopWatch(exit_code, self._last_message_s)

    # ------------------------------------------------------------------ the stream in
    def _read(self) -> None:
        events, sentinel = self._events, self._process.sentinel
        while True:
            ready = wait([events, sentinel], timeout=0.5)
            if events in ready:
                try:
                    message = events.recv()
                except (EOFError, OSError):
                    break
                self._last_message_s = time.monotonic()
                try:
                    self._take(message)
                except Exception:  # one bad message must not end the stream
                    log.exception("loop message %s failed", type(message).__name__)
                continue
            if sentinel in ready:
                break
        self._process.join(1.0)
        if not self._stopping:
            log.error("%s", self.watch().fault(time.monotonic()))
        self._frames.close(unlink=True)
        with self._lock:
            pending = list(self._pending.values())
        for p in pending:
            p.done.set()  # no reply: LoopUnavailable

    def _take(self, message: Any) -> None:
        if isinstance(message, FrameOut):
            frame = self._frames.read(message.name, message.slot, message.seq)
            if frame is None:
                return
            meta, _ = decode_video_message(frame.message)
            self.bus.publish("video", frame.message)
            self.bus.publish("frame_meta", meta)
            if frame.image_bgr is not None:
                self.bus.publish(FRAME_TOPIC, TrackerFrame(int(meta["seq"]), float(meta["t_wall_s"]),
                                                           frame.image_bgr))
        elif isinstance(message, TelemetryOut):
            self.bus.publish("telemetry", message.telemetry)
        elif isinstance(message, StatusOut):
            self._status = message.status
        elif isinstance(message, Reply):
            if message.status is not None:
                self._status = message.status
            with self._lock:
                pending = self._pending.get(message.id)
            if pending is not None:
                pending.reply = message
                pending.done.set()

    # ------------------------------------------------------------------ requests out
    def _request(self, name: str, *args: Any, reply: bool = True, **kwargs: Any) -> Any:
        fault = self.watch().fault(time.monotonic())
        if self._mailbox is None or self.watch().dead:
            raise LoopUnavailable(fault or "the control loop process is not running")
        if self._stop_sent_s is not None:
            raise LoopUnavailable("control loop: usvdash is stopping (thrust zeroed); it takes no more commands")
        request_id = next(self._ids)
        request = Request(request_id, name, args, kwargs, time.monotonic() + self.reply_timeout_s, reply)
        if not reply:
            self._mailbox.put(request)
            return None
        pending = _Pending()
        with self._lock:
            self._pending[request_id] = pending
        try:
            self._mailbox.put(request)
            answered = pending.done.wait(self.reply_timeout_s)
        finally:
            with self._lock:
                self._pending.pop(request_id, None)
        got = pending.reply
        if not answered or got is None:
            raise LoopUnavailable(
                self.watch().fault(time.monotonic())
                or f"control loop: no answer to '{name}' within {self.reply_timeout_s:g} s; nothing was"
                   " changed unless the status says so")
        if got.error_kind is not None:
            raise_error(got.error_kind, got.error, got.reason)
        return got.value

    # ------------------------------------------------------------------ the operator interface
    def status(self) -> dict[str, Any]:
        """The loop's newest status (at most ``1 / STATUS_HZ`` old), with the watchdog's fault."""
        status = self._status
        fault = self.watch().fault(time.monotonic())
        if fault is None:
            return dict(status)
        return dead_status(status, fault) if self.watch().dead else overlay(status, fault)

    def frame_size(self) -> tuple[int, int] | None:
        size = self._request("frame_size")
        return None if size is None else (int(size[0]), int(size[1]))

    def tracked_box(self) -> Box | None:
        box: Box | None = self._request("tracked_box")
        return box

    def select_target(self, client_id: str, box: Box) -> None:
        self._request("select_target", client_id, box)

    def select_point(self, client_id: str, x_px: float, y_px: float, radius_px: float) -> Box:
        box: Box = self._request("select_point", client_id, x_px, y_px, radius_px)
        return box

    def clear_target(self, client_id: str) -> None:
        self._request("clear_target", client_id)

    def switch_tracker(self, client_id: str, name: str) -> None:
        self._request("switch_tracker", client_id, name)

    def switch_controller(self, client_id: str, name: str) -> None:
        self._request("switch_controller", client_id, name)

    def arm(self, client_id: str) -> None:
        self._request("arm", client_id)

    def disarm(self, client_id: str) -> None:
        self._request("disarm", client_id)

    def estop(self, client_id: str | None) -> None:
        self._request("estop", client_id)

    def reset_estop(self, client_id: str, confirm: bool) -> None:
        self._request("reset_estop", client_id, confirm)

    def acquire_lease(self, client_id: str, take_over: bool = False) -> None:
        self._request("acquire_lease", client_id, take_over)

    def release_lease(self, client_id: str) -> None:
        self._request("release_lease", client_id)

    def set_keep_in(self, client_id: str, keep_in: KeepInSettings) -> None:
        self._request("set_keep_in", client_id, keep_in)

    def heartbeat(self, client_id: str, sent_s: float | None = None) -> None:
        self._send_quietly("heartbeat", client_id, sent_s)

    def manual(self, client_id: str, surge: float, yaw: float, sent_s: float | None = None) -> None:
        """Sent without waiting; the obvious refusals are answered here from the newest status
        (the loop checks again: only the lease holder's command reaches the thrusters)."""
        check_axis("surge", surge)
        check_axis("yaw", yaw)
        holder = self._status.get("lease_holder")
        if holder != client_id:
            held = f"'{holder}' holds it" if holder else "nobody holds it"
            raise SupervisorError(f"cannot drive manually: client '{client_id}' does not hold the control"
                                  f" lease ({held})", "no_lease")
        if self._status.get("estop"):
            raise SupervisorError("the e-stop is latched; reset it before driving", "estop")
        try:
            self._request("manual", client_id, surge, yaw, sent_s, reply=False)
        except LoopUnavailable as exc:  # the control socket answers it as a refusal
            raise SupervisorError(str(exc), "loop_unavailable") from None

    def control_link_opened(self, client_id: str) -> None:
        self._send_quietly("control_link_opened", client_id)

    def control_link_closed(self, client_id: str) -> None:
        self._send_quietly("control_link_closed", client_id)

    def _send_quietly(self, name: str, *args: Any) -> None:
        """A control socket's bookkeeping: a loop that is gone or stopping has nothing to keep (the
        status says why), and the socket must not fail on it."""
        with contextlib.suppress(LoopUnavailable):
            self._request(name, *args, reply=False)

    def environment(self) -> dict[str, Any]:
        env: dict[str, Any] = self._request("environment")
        return env

    def set_environment(self, client_id: str, **changes: Any) -> dict[str, Any]:
        env: dict[str, Any] = self._request("set_environment", client_id, **changes)
        return env

    def reset_world(self, client_id: str, seed: int | None = None) -> None:
        self._request("reset_world", client_id, seed)

    def truth(self) -> dict[str, Any]:
        truth: dict[str, Any] = self._request("truth")
        return truth


def shm_prefix() -> str:
    """A name for this server's frame segments that no other server on the machine uses."""
    return f"usvdash-{os.getpid()}-{time.monotonic_ns() % 10**9}"
