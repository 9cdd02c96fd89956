"""A remote viewer on a slow link, run inside the test's network namespace (not a test itself).

It opens ``/ws/video?ack=1`` through an optional delay relay (a constant one-way delay each way,
for kernels without ``sch_netem``; the rate limit itself is ``tc tbf`` on the veth), acks every
frame on receipt, and prints one JSON line: the age of each frame when it arrived
(``time.time() - t_wall_s``: same host, same clock), its level and size.

    python slowlink_viewer.py --url ws://10.213.0.1:PORT/ws/video?ack=1 --token T --duration-s 20
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import struct
import sys
import time
from urllib.parse import urlsplit, urlunsplit

import websockets


async def _pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, delay_s: float) -> None:
    """Copy bytes, each chunk delivered ``delay_s`` after it was read (order kept): a long wire."""
    line: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()

    async def deliver() -> None:
        while True:
            due, chunk = await line.get()
            if not chunk:
                writer.close()
                return
            wait = due - time.monotonic()
            if wait > 0:
                await asyncio.sleep(wait)
            writer.write(chunk)
            await writer.drain()

    task = asyncio.create_task(deliver())
    try:
        while True:
            chunk = await reader.read(16384)
            await line.put((time.monotonic() + delay_s, chunk))
            if not chunk:
                break
        await task
    finally:
        task.cancel()


async def _relay(target_host: str, target_port: int, delay_s: float) -> tuple[asyncio.Server, int]:
    async def handle(client_r: asyncio.StreamReader, client_w: asyncio.StreamWriter) -> None:
        server_r, server_w = await asyncio.open_connection(target_host, target_port)
        pumps = [asyncio.create_task(_pipe(client_r, server_w, delay_s)),
                 asyncio.create_task(_pipe(server_r, client_w, delay_s))]
        with contextlib.suppress(Exception):
            await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
        for p in pumps:
            p.cancel()

    server = await asyncio.start_server(handle, "127.0.0.1", 0)
    return server, server.sockets[0].getsockname()[1]


async def main(args: argparse.Namespace) -> dict:
    url = args.url
    relay = None
    if args.delay_ms > 0:
        parts = urlsplit(url)
        relay, port = await _relay(parts.hostname, parts.port, args.delay_ms / 1000.0)
        url = urlunsplit((parts.scheme, f"127.0.0.1:{port}", parts.path, parts.query, ""))
    frames: list[tuple[float, float, int, int]] = []  # (t since start, age, level, bytes)
    start = time.time()
    async with websockets.connect(url, additional_headers={"Authorization": f"Bearer {args.token}"},
                                  compression=None, max_size=2**22, open_timeout=20) as ws:
        while time.time() - start < args.duration_s:
            try:
                message = await asyncio.wait_for(ws.recv(), timeout=5)
            except TimeoutError:
                continue
            now = time.time()
            assert isinstance(message, bytes), "/ws/video sends binary frames only"
            (n,) = struct.unpack_from("<I", message)
            meta = json.loads(message[4 : 4 + n])
            frames.append((now - start, now - meta["t_wall_s"], meta.get("level", 0), len(message)))
            await ws.send(json.dumps({"type": "ack", "seq": meta["seq"]}))
    if relay is not None:
        relay.close()
    return {"frames": frames}


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--url", required=True)
    parser.add_argument("--token", required=True)
    parser.add_argument("--duration-s", type=float, default=20.0)
    parser.add_argument("--delay-ms", type=float, default=0.0)
    result = asyncio.run(main(parser.parse_args()))
    json.dump(result, sys.stdout)
