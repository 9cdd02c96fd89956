"""The MCAP writer and recorder: rotation, retention, a torn tail, drops, clocks that restart."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from usvdash.config import RecordingSettings
from usvdash.errors import ConfigError
from usvdash.recording import FrameRecord, PeriodItem, Recorder
from usvdash.recording import records as R
from usvdash.recording.reader import iter_messages, open_recording
from usvdash.recording.writer import RotatingWriter
from usvdash.types import NavState, Setpoint, Thrust, Wrench


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _writer(folder: Path, clock: FakeClock | None = None, **kw: float) -> RotatingWriter:
    args: dict[str, float] = dict(max_file_bytes=1 << 30, max_file_s=600.0, max_total_bytes=1 << 40,
                                  max_files=100, flush_interval_s=0.5)
    args.update(kw)
    return RotatingWriter(folder, "t", R.TOPICS, clock=clock or FakeClock(),
                          max_file_bytes=int(args["max_file_bytes"]), max_file_s=args["max_file_s"],
                          max_total_bytes=int(args["max_total_bytes"]), max_files=int(args["max_files"]),
                          flush_interval_s=args["flush_interval_s"])


def _thrust(t_s: float) -> bytes:
    return R.ThrustRecord(t_s=t_s, left_n=1.0, right_n=2.0, mode="idle", reason="", saturated=False) \
        .model_dump_json().encode()


def test_files_rotate_by_size_and_every_one_is_complete(tmp_path: Path) -> None:
    w = _writer(tmp_path, max_file_bytes=64 * 1024)
    noise = base64.b64encode(np.random.default_rng(0).bytes(3000))  # like a JPEG: lz4 cannot shrink it
    payload = b'{"pad": "' + noise + b'"}'
    for i in range(100):
        w.write(R.EVENTS.name, i * 1000, i * 1000, payload)
        w.flush()  # chunks reach the file, so its size grows
    w.close()
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) >= 5
    total = 0
    for f in files:
        with open(f, "rb") as fh:
            summary = make_reader(fh).get_summary()
            assert summary is not None and summary.statistics is not None
            total += summary.statistics.message_count
    assert total == 100


def test_files_rotate_by_age(tmp_path: Path) -> None:
    clock = FakeClock()
    w = _writer(tmp_path, clock, max_file_s=10.0)
    for i in range(30):
        clock.t = float(i)
        w.write(R.THRUST.name, i, i, _thrust(i))
    w.close()
    assert len(list(tmp_path.glob("*.mcap"))) == 3


def test_retention_deletes_the_oldest_files(tmp_path: Path) -> None:
    clock = FakeClock()
    w = _writer(tmp_path, clock, max_file_s=1.0, max_files=2)
    for i in range(5):
        clock.t = float(i)
        w.write(R.THRUST.name, i, i, _thrust(i))
    w.close()
    kept = sorted(tmp_path.glob("*.mcap"))
    assert len(kept) == 2 and len(w.deleted) == 3
    assert kept == w.files[-2:]


def test_a_torn_file_reads_up_to_the_last_flush(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    for i in range(10):
        w.write(R.THRUST.name, i, i, _thrust(i))
    w.flush()
    first = w.current_bytes
    for i in range(10, 20):
        w.write(R.THRUST.name, i, i, _thrust(i))
    w.flush()
    second = w.current_bytes
    assert w.path is not None
    data = w.path.read_bytes()
    w.close()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[:(first + second) // 2])  # the second chunk cut short, as a kill leaves it
    assert [m.log_time_ns for m in iter_messages(torn)] == list(range(10))
    with pytest.raises(ConfigError, match="not a readable MCAP"):
        (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
        list(iter_messages(tmp_path / "junk.mcap"))
    with pytest.raises(ConfigError, match="not found"):
        list(iter_messages(tmp_path / "missing.mcap"))


def _frame(seq: int, t_s: float) -> FrameRecord:
    return FrameRecord(seq=seq, t_s=t_s, t_wall_s=0.0, width=64, height=48, fx_px=50.0, fy_px=50.0,
                       cx_px=32.0, cy_px=24.0, tracker="csrt", box=[1.0, 2.0, 10.0, 8.0], score=0.9,
                       track_state="tracking", track_reason=None, tracker_ms=1.0, range_m=None,
                       pixel_error_px=None, truth_box=[1.0, 2.0, 10.0, 9.0])


def _period(t_s: float) -> PeriodItem:
    return PeriodItem(t_s=t_s, nav=NavState(t_s=t_s, psi_rad=0.1, ages_s=(("attitude", 0.0),)),
                      setpoint=Setpoint(0.2, 1.0), frame_t_s=t_s, controller="lqr", wrench=Wrench(3.0, 1.0),
                      thrust=Thrust(1.0, 2.0), mode="auto", reason="", saturated=False)


def test_the_recorder_counts_what_it_drops_and_writes_the_rest(tmp_path: Path) -> None:
    settings = RecordingSettings(queue_size=16, folder=str(tmp_path))
    clock = FakeClock()
    rec = Recorder(settings, kind="unit", now_s=clock)
    image = np.zeros((48, 64, 3), np.uint8)
    for i in range(3000):  # far faster than JPEG encoding: the queue fills
        clock.t = i * 0.02
        rec.frame(_frame(i, clock.t), image=image)
        rec.period(_period(clock.t))
    rec.command(clock.t, "op", "arm")
    rec.close()
    stats = rec.stats()
    assert stats.offered["frame"] == 3000 and stats.offered["period"] == 3000
    assert stats.dropped_total > 0
    written_frames = rec.counts[R.IMAGE.name]
    assert written_frames + stats.dropped.get("frame", 0) == 3000
    assert rec.counts[R.THRUST.name] + stats.dropped.get("period", 0) == 3000
    recording = open_recording(rec.files[0])
    assert recording.complete and len(recording.frames) == written_frames
    assert recording.frames[0].image().shape == (48, 64, 3)
    stats_meta = recording.metadata["usvdash.stats"]
    assert json.loads(stats_meta["dropped"]) == stats.dropped


def test_log_times_keep_increasing_when_the_loop_clock_restarts(tmp_path: Path) -> None:
    clock = FakeClock()
    rec = Recorder(RecordingSettings(folder=str(tmp_path)), kind="unit", now_s=clock)
    for t in (0.0, 1.0, 2.0, 3.0, 0.0, 0.5, 1.0):  # a simulator reset after 3 s
        rec.period(_period(t))
    rec.close()
    times = [m.log_time_ns for m in iter_messages(rec.files[0], [R.THRUST.name])]
    assert len(times) == 7
    assert all(b > a for a, b in zip(times, times[1:], strict=False))


def _leaves(node: object) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert isinstance(node, dict)
    return _leaves(node["first"]) + _leaves(node["second"])


def test_the_foxglove_layout_shows_only_recorded_topics_and_fields() -> None:
    from usvdash.payloads import Telemetry

    layout = json.loads((Path(__file__).resolve().parents[2] / "docs/foxglove/usvdash-layout.json").read_text())
    panels = layout["configById"]
    assert sorted(_leaves(layout["layout"])) == sorted(panels)
    topics = {t.name for t in R.TOPICS}
    fields = {R.TELEMETRY.name: set(Telemetry.model_fields), R.THRUST.name: set(R.ThrustRecord.model_fields),
              R.WRENCH.name: set(R.WrenchRecord.model_fields)}
    assert panels["Image!video"]["imageMode"]["imageTopic"] == R.IMAGE.name
    assert set(panels["Image!video"]["imageMode"]["annotations"]) == {R.ANNOTATIONS.name}
    for key, cfg in panels.items():
        if key.startswith("Plot!"):
            for path in cfg["paths"]:
                topic, field = path["value"].split(".", 1)
                assert topic in fields and field in fields[topic], path["value"]
        if key.startswith("RawMessages!"):
            assert cfg["topicPath"] in topics
        if key.startswith("3D!"):
            assert set(cfg["topics"]) <= topics
