"""``usvdash repair``: a torn recording copied with its summary and footer, every whole message kept."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from usvdash.cli import main
from usvdash.errors import ConfigError
from usvdash.recording import records as R
from usvdash.recording.reader import iter_messages
from usvdash.recording.repair import repair
from usvdash.recording.writer import RotatingWriter


def _torn(folder: Path) -> tuple[Path, Path]:
    """A finished file and the same file cut inside its second chunk, as a kill leaves it."""
    w = RotatingWriter(folder, "t", R.TOPICS, max_file_bytes=1 << 30, max_file_s=600.0, max_total_bytes=1 << 40,
                       max_files=100, flush_interval_s=0.5, metadata={"kind": "test"})
    for chunk in range(2):
        for i in range(chunk * 10, chunk * 10 + 10):
            w.write(R.THRUST.name, i, i + 1, json.dumps({"t_s": i, "left_n": 1.0}).encode())
        w.flush()
        if chunk == 0:
            first = w.current_bytes
    second = w.current_bytes
    assert w.path is not None
    whole = w.path
    data = whole.read_bytes()
    w.close()
    torn = folder / "torn.mcap"
    torn.write_bytes(data[:(first + second) // 2])
    return whole, torn


def test_a_torn_file_is_copied_with_summary_footer_and_every_whole_message(tmp_path: Path) -> None:
    whole, torn = _torn(tmp_path)
    with open(torn, "rb") as f, pytest.raises(McapError):  # no footer to seek to
        make_reader(f).get_summary()
    streamed = [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in iter_messages(torn)]
    out = tmp_path / "fixed.mcap"
    assert main(["repair", str(torn), str(out)]) == 0
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(streamed) == 10
        assert {c.topic for c in summary.channels.values()} == {t.name for t in R.TOPICS}
        copied = [(c.topic, m.log_time, m.publish_time, m.data) for _, c, m in reader.iter_messages()]
        assert [m.name for m in reader.iter_metadata()] == ["usvdash"]
    assert copied == streamed
    result = repair(whole, tmp_path / "same.mcap")  # a whole file: all of it, said complete
    assert result.complete and result.messages == 20 and result.torn is None


def test_repair_refuses_a_missing_file_junk_and_writing_over_its_input(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        repair(tmp_path / "missing.mcap", tmp_path / "out.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file")
    with pytest.raises(ConfigError, match="not an MCAP file"):
        repair(junk, tmp_path / "out.mcap")
    whole, _ = _torn(tmp_path)
    with pytest.raises(ConfigError, match="must not be IN"):
        repair(whole, whole)
