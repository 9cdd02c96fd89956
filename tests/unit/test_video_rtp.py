"""H.264 for a ground station: RTP packetization (RFC 6184), the encoder's low-latency output, settings."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from usvdash.config import VideoSettings
from usvdash.video.rtp import FU_A, RtpH264Packetizer, split_annexb


def _depacketize(packets: list[bytes]) -> list[bytes]:
    """The NAL units back from single-NAL and FU-A packets (what rtph264depay does)."""
    units: list[bytes] = []
    partial = b""
    for p in packets:
        payload = p[12:]
        if payload[0] & 0x1F != FU_A:
            units.append(payload)
            continue
        start, end, kind = payload[1] & 0x80, payload[1] & 0x40, payload[1] & 0x1F
        if start:
            partial = bytes(((payload[0] & 0xE0) | kind,))
        partial += payload[2:]
        if end:
            units.append(partial)
    return units


def test_split_annexb_handles_three_and_four_byte_start_codes() -> None:
    stream = b"\x00\x00\x00\x01\x67abc" + b"\x00\x00\x01\x68de" + b"\x00\x00\x00\x01\x65" + b"\x11" * 5
    assert split_annexb(stream) == [b"\x67abc", b"\x68de", b"\x65" + b"\x11" * 5]


def test_big_units_are_fragmented_and_come_back_whole() -> None:
    rng = np.random.default_rng(1)
    big = b"\x65" + rng.integers(0, 256, 5000, dtype=np.uint8).tobytes()
    au = b"\x00\x00\x00\x01\x67\x42\x00\x1e" + b"\x00\x00\x00\x01\x68\xce" + b"\x00\x00\x00\x01" + big
    pk = RtpH264Packetizer(ssrc=7, mtu_bytes=1200)
    packets = pk.packets(au, 123456)
    assert all(len(p) <= 1200 for p in packets)
    assert len(packets) == 2 + -(-(len(big) - 1) // (1200 - 12 - 2))
    assert _depacketize(packets) == split_annexb(au)
    headers = [struct.unpack("!BBHII", p[:12]) for p in packets]
    assert all(h[0] == 0x80 and h[3] == 123456 and h[4] == 7 for h in headers)
    assert [h[1] & 0x7F for h in headers] == [96] * len(packets)
    assert [h[1] >> 7 for h in headers] == [0] * (len(packets) - 1) + [1]  # marker on the last only
    seqs = [h[2] for h in headers]
    assert all((b - a) % 65536 == 1 for a, b in zip(seqs, seqs[1:], strict=False))
    nxt = pk.packets(b"\x00\x00\x01\x41xyz", 126456)
    assert (struct.unpack("!H", nxt[0][2:4])[0] - seqs[-1]) % 65536 == 1


def test_tiny_mtu_is_refused() -> None:
    with pytest.raises(ValueError, match="mtu_bytes must be >= 15"):
        RtpH264Packetizer(mtu_bytes=10)


def test_rtp_setting_auto_follows_the_gcs_and_bad_values_name_the_field() -> None:
    assert VideoSettings().rtp_target(None) is None
    assert VideoSettings().rtp_target("udpout:127.0.0.1:14550") == ("127.0.0.1", 5600)
    assert VideoSettings(rtp="off").rtp_target("udpout:127.0.0.1:14550") is None
    assert VideoSettings(rtp="10.0.0.5:5601").rtp_target(None) == ("10.0.0.5", 5601)
    assert VideoSettings(rtp="[::1]:5600").rtp_target(None) == ("::1", 5600)
    for bad in ("5600", "host:", "host:0", "host:70000", "on"):
        with pytest.raises(ValueError, match="api.video.rtp must be auto, off or HOST:PORT"):
            VideoSettings(rtp=bad)


def test_encoder_sends_each_frame_at_once_with_idr_every_gop() -> None:
    av = pytest.importorskip("av", reason="PyAV (usvdash[video]) is not installed")
    from usvdash.video.encoder import H264Encoder

    enc = H264Encoder(bitrate_bps=1_000_000, gop_frames=10, framerate_hz=30.0)
    dec = av.CodecContext.create("h264", "r")
    rng = np.random.default_rng(0)
    base = rng.integers(0, 256, (121, 161, 3), dtype=np.uint8)  # odd sides: padded, not cropped
    keys, decoded = [], 0
    for k in range(25):
        image = np.roll(base, 2 * k, axis=1)
        au = enc.encode(image, k * 3000)
        assert au, f"frame {k} held back by the encoder (B-frames or look-ahead)"
        keys.append(enc.last_keyframe)
        out = dec.decode(av.Packet(au))
        assert len(out) == 1, f"frame {k} did not decode on its own packet"
        assert (out[0].width, out[0].height) == (162, 122)
        decoded += 1
    assert enc.codec_name is not None
    assert [k for k, key in enumerate(keys) if key] == [0, 10, 20]
    assert decoded == 25


def test_unknown_encoder_is_refused_by_name() -> None:
    pytest.importorskip("av", reason="PyAV (usvdash[video]) is not installed")
    from usvdash.errors import ConfigError
    from usvdash.video.encoder import H264Encoder

    with pytest.raises(ConfigError, match="api.video.encoder 'x265nope' is not in this FFmpeg"):
        H264Encoder(bitrate_bps=1_000_000, gop_frames=10, framerate_hz=30.0, codec="x265nope")


def test_serve_option_sets_the_stream_and_a_bad_one_names_the_field() -> None:
    import argparse

    from usvdash.api import cli as serve_cli
    from usvdash.config import load_settings

    parser = argparse.ArgumentParser()
    serve_cli.add_arguments(parser)
    settings = serve_cli._apply_cli(load_settings(None), parser.parse_args(["--video-rtp", "127.0.0.1:5602"]))
    assert settings.api.video.rtp_target(None) == ("127.0.0.1", 5602)
    serve_cli.check_video(settings)  # PyAV is installed with the dev tools: no complaint
    with pytest.raises(ValueError, match="api.video.rtp must be auto, off or HOST:PORT"):
        serve_cli._apply_cli(load_settings(None), parser.parse_args(["--video-rtp", "5602"]))
