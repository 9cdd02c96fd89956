"""H.264 over RTP (RFC 6184) on UDP: what QGroundControl's ``udpsrc ! rtph264depay`` plays.

A NAL unit that fits one datagram goes as it is (single NAL unit mode); a bigger one is split
into FU-A fragments. The last packet of a frame carries the marker bit; all packets of a frame
share its 90 kHz timestamp. Payload type 96 (dynamic), as QGroundControl's caps expect.
"""

from __future__ import annotations

import random
import socket
import struct

RTP_HEADER_BYTES = 12
FU_A = 28
PAYLOAD_TYPE = 96
MTU_BYTES = 1200  # payload + RTP header per datagram: below any path MTU with IP/UDP/VPN headers


def split_annexb(stream: bytes) -> list[bytes]:
    """The NAL units of an Annex B byte stream (start codes removed, empty units dropped)."""
    units: list[bytes] = []
    starts: list[tuple[int, int]] = []  # (start code position, payload position)
    i = stream.find(b"\x00\x00\x01")
    while i >= 0:
        begin = i - 1 if i > 0 and stream[i - 1] == 0 else i
        starts.append((begin, i + 3))
        i = stream.find(b"\x00\x00\x01", i + 3)
    for k, (_, payload) in enumerate(starts):
        end = starts[k + 1][0] if k + 1 < len(starts) else len(stream)
        unit = stream[payload:end]
        if unit:
            units.append(unit)
    return units


class RtpH264Packetizer:
    """Access units in, RTP packets out; keeps the sequence number and SSRC of one stream."""

    def __init__(self, *, ssrc: int | None = None, mtu_bytes: int = MTU_BYTES,
                 payload_type: int = PAYLOAD_TYPE) -> None:
        if mtu_bytes < RTP_HEADER_BYTES + 3:
            raise ValueError(f"mtu_bytes must be >= {RTP_HEADER_BYTES + 3}, got {mtu_bytes}")
        self.ssrc = random.getrandbits(32) if ssrc is None else ssrc
        self.mtu_bytes = mtu_bytes
        self.payload_type = payload_type
        self._seq = random.getrandbits(16)

    def packets(self, access_unit: bytes, timestamp_90khz: int) -> list[bytes]:
        """The packets of one frame (Annex B ``access_unit``), marker bit on the last."""
        payloads: list[bytes] = []
        room = self.mtu_bytes - RTP_HEADER_BYTES
        for nal in split_annexb(access_unit):
            if len(nal) <= room:
                payloads.append(nal)
                continue
            indicator = (nal[0] & 0xE0) | FU_A  # F and NRI of the unit, type 28
            kind = nal[0] & 0x1F
            body = nal[1:]
            step = room - 2
            for offset in range(0, len(body), step):
                first, last = offset == 0, offset + step >= len(body)
                fu_header = (0x80 if first else 0) | (0x40 if last else 0) | kind
                payloads.append(bytes((indicator, fu_header)) + body[offset : offset + step])
        out = []
        for k, payload in enumerate(payloads):
            marker = 0x80 if k == len(payloads) - 1 else 0
            header = struct.pack("!BBHII", 0x80, marker | self.payload_type, self._seq,
                                 timestamp_90khz & 0xFFFFFFFF, self.ssrc)
            self._seq = (self._seq + 1) & 0xFFFF
            out.append(header + payload)
        return out


class UdpSender:
    """Datagrams to one ``host:port``; a send that fails is counted, never raised (the link is lossy)."""

    def __init__(self, host: str, port: int) -> None:
        info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        self.address = info[4]
        self._sock = socket.socket(info[0], socket.SOCK_DGRAM)
        self._sock.setblocking(False)  # a full buffer drops the packet instead of stalling the encoder
        self.sent_packets = 0
        self.sent_bytes = 0
        self.failed_packets = 0

    def send(self, packets: list[bytes]) -> None:
        for packet in packets:
            try:
                self._sock.sendto(packet, self.address)
            except OSError:  # buffer full, no route, ICMP port unreachable: drop, as UDP does
                self.failed_packets += 1
                continue
            self.sent_packets += 1
            self.sent_bytes += len(packet)

    def close(self) -> None:
        self._sock.close()
