"""The loop process: ``LiveLoop`` (perception, control, supervisor, actuators, recorder) on its own
interpreter, so nothing the web server does can take its lock or its period.

``run`` is the process's entry point (multiprocessing, ``spawn``). It builds the loop and the
recording as ``usvdash serve`` asks, sends ``Ready``, then serves requests on its main thread while
the loop's own threads run: each request is checked for expiry, then applied by the same
``LiveLoop`` methods the in-process API calls (so the lease is checked here, on the loop's side).
Out go the telemetry and frames the loop publishes (frames through ``frames.FrameWriter``) and
its status at ``STATUS_HZ``, through the drop-old ``channel.Outbox``.

It stops on ``Stop``, on SIGTERM, and when the API's end of the pipe closes: first the
supervisor disarms and releases the lease (the gate gives zero, manual or auto) for a few
periods, then ``LiveLoop.stop`` zeroes the actuator once more and finishes the recording. So an
API process that dies, even by SIGKILL, takes the loop down with the thrust zeroed, and the
recording's last period shows it. SIGINT is ignored: a Ctrl-C reaches the whole process group,
and the API process's stop sends ``Stop``.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from usvdash.fast_exit import exit_now
from usvdash.loopproc.channel import Outbox
from usvdash.loopproc.frames import FrameWriter
from usvdash.loopproc.messages import (
    Failed,
    FrameOut,
    Ready,
    Reply,
    Request,
    StatusOut,
    Stop,
    TelemetryOut,
    error_of,
)
from usvdash.operator import OPERATOR_COMMANDS, OPERATOR_QUERIES

log = logging.getLogger(__name__)

STATUS_HZ = 20.0
POLL_S = 0.05
ZERO_PERIODS = 2.5
"""Control periods run with the thrust gated to zero before the loop stops."""
PARENT_GONE_STOP_S = 1.0
"""The loop's stop when the API process is gone (the same share as ``usvdash serve``'s stop)."""


@dataclass(frozen=True)
class HostOptions:
    """How ``usvdash serve`` wants the loop run (from its settings and options)."""

    sim_speed: float = 1.0
    record: bool = False
    foxglove: bool = False
    raw_frames: bool = False
    """Also put the raw image in the ring (the H.264 encoder for a ground station needs it)."""
    shm_prefix: str = "usvdash"


def run(settings: Any, options: HostOptions, commands: Connection, events: Connection) -> None:
    """The loop process's main: never returns normally (``os._exit`` after the stop)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s [loop]: %(message)s")
    outbox = Outbox(events)
    try:
        loop = _build(settings, options)
    except Exception as exc:  # a bad setting, a missing model: said by the API process, which exits
        kind, text, _ = error_of(exc)
        outbox.send_now(Failed(kind, text))
        outbox.close(timeout_s=2.0)
        exit_now(1)
    host = _Host(loop, options, outbox)
    code = host.serve(commands, stopping)
    exit_now(code)


def _set_priority(niceness: int) -> None:
    """The loop before the web server when the CPUs are busy (``control.loop_niceness``)."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, niceness)
    except OSError as exc:  # no CAP_SYS_NICE: said once, the loop runs on
        log.warning("loop process priority left at nice %d (control.loop_niceness %d needs"
                    " CAP_SYS_NICE: %s)", os.getpriority(os.PRIO_PROCESS, 0), niceness, exc.strerror)


def _build(settings: Any, options: HostOptions) -> Any:
    from usvdash.live import LiveLoop

    _set_priority(settings.control.loop_niceness)

    loop = LiveLoop(settings, sim_speed=options.sim_speed)
    if options.record or options.foxglove:
        taps: list[Any] = []
        if options.foxglove:
            from usvdash.recording.foxglove_live import FoxgloveLive

            taps.append(FoxgloveLive(settings.recording.foxglove_port))
        loop.start_recording("serve", files=options.record, taps=taps)
    return loop


class _Host:
    def __init__(self, loop: Any, options: HostOptions, outbox: Outbox) -> None:
        from usvdash.video.frame import FRAME_TOPIC

        self.loop, self.options, self.outbox = loop, options, outbox
        self.frames = FrameWriter(options.shm_prefix)
        self._seq = 0
        self._done = threading.Event()
        loop.bus.on("telemetry")(lambda t: outbox.stream(TelemetryOut(t)))
        loop.bus.on(FRAME_TOPIC)(self._on_frame)
        self._status_thread = threading.Thread(target=self._status_loop, name="usvdash-loop-status",
                                               daemon=True)

    def serve(self, commands: Connection, stopping: threading.Event) -> int:
        """Start the loop, answer requests until told to stop; returns the exit code."""
        self.loop.start()
        self.outbox.send_now(Ready(self.loop.status(), self.options.shm_prefix))
        self._status_thread.start()
        stop_s = PARENT_GONE_STOP_S
        while not stopping.is_set():
            try:
                if not commands.poll(POLL_S):
                    if self.outbox.broken:
                        log.error("the API process is gone: stopping the loop (thrust zeroed)")
                        break
                    continue
                message = commands.recv()
            except (EOFError, OSError):
                log.error("the API process is gone: stopping the loop (thrust zeroed)")
                break
            if isinstance(message, Stop):
                stop_s = message.timeout_s
                break
            if isinstance(message, Request):
                self._answer(message)
        self._done.set()
        deadline_s = time.monotonic() + stop_s
        self._zero_through_the_gate()
        # zero thrust first and last, the recording finished, all within the stop's bound
        self.loop.stop(timeout_s=max(0.3, deadline_s - time.monotonic()))
        self.frames.close()
        self.outbox.close()
        return 0

    def _zero_through_the_gate(self) -> None:
        """Disarmed, and nobody holds the lease (zero, manual or auto: gate rule 2), for
        ``ZERO_PERIODS`` periods before the stop, so the last recorded period shows the zero too."""
        supervisor = self.loop.supervisor
        supervisor.disarm("disarmed: usvdash is stopping")
        holder = supervisor.lease_holder
        if holder is not None:
            supervisor.release_lease(holder)
        rate_hz = self.loop.settings.control.rate_hz * self.options.sim_speed
        time.sleep(ZERO_PERIODS / rate_hz)

    def _answer(self, request: Request) -> None:
        if time.monotonic() > request.expires_s:  # the asker gave up: doing it now would surprise
            if request.reply:
                self.outbox.send_now(Reply(request.id, error_kind="value",
                                           error="the request expired before the loop read it"))
            return
        if request.name not in OPERATOR_COMMANDS and request.name not in OPERATOR_QUERIES:
            self.outbox.send_now(Reply(request.id, error_kind="value", error=f"unknown request '{request.name}'"))
            return
        try:
            value = getattr(self.loop, request.name)(*request.args, **request.kwargs)
        except Exception as exc:
            if not request.reply:
                log.info("%s refused: %s", request.name, exc)
                return
            kind, text, reason = error_of(exc)
            if kind == "internal":
                log.exception("%s failed", request.name)
            self.outbox.send_now(Reply(request.id, error_kind=kind, error=text, reason=reason,
                                       status=self.loop.status()))
            return
        if request.reply:
            status = self.loop.status() if request.name in OPERATOR_COMMANDS else None
            self.outbox.send_now(Reply(request.id, value=value, status=status))

    def _on_frame(self, frame: Any) -> None:
        message = self.loop.bus.latest("video")
        if message is None:
            return
        self._seq += 1
        image = frame.image_bgr if self.options.raw_frames else None
        name, slot = self.frames.write(self._seq, message, image)
        self.outbox.stream(FrameOut(name, slot, self._seq))

    def _status_loop(self) -> None:
        period_s = 1.0 / STATUS_HZ
        while not self._done.wait(period_s):
            try:
                self.outbox.stream(StatusOut(self.loop.status()))
            except Exception:  # a status that fails to build must not end the stream
                log.exception("status failed")


