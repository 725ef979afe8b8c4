"""Slow clients against a real ``vdlab serve`` (issue 20): bodies and heads sent a byte a second hold
no admission slot, end with a 408 or a closed connection, and one address's connections are capped.

Before: 16 connections trickling a 1000-byte body held all 16 slots, and every other request got a 503
after the 10 s queue wait. Bounded: at most ~80 connections, each at most 10 s, one server.
"""

from __future__ import annotations

import asyncio

import pytest

from benchmarks.bench_attacks import Classroom, class_works, seed_classroom, trickle_bodies, trickle_heads
from benchmarks.load_class import Server

pytestmark = pytest.mark.timeout(180)

CAP = 60  # connections per client address in this server


async def _connections_refused_beyond_the_cap(url: str) -> tuple[int, bytes]:
    """Open CAP idle connections, then one more: what that one is answered."""
    host, port = url.removeprefix("http://").split(":")
    held = [await asyncio.open_connection(host, int(port)) for _ in range(CAP)]
    try:
        await asyncio.sleep(0.2)
        reader, writer = await asyncio.open_connection(host, int(port))
        try:
            head = await asyncio.wait_for(reader.read(4096), 5.0)
        finally:
            writer.close()
        ok_reader, ok_writer = held[0]  # a held connection still works
        ok_writer.write(f"GET /api/v1/health HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
        ok_line = await asyncio.wait_for(ok_reader.readline(), 5.0)
        return int(head.split()[1]), ok_line
    finally:
        for _, w in held:
            w.close()


def test_trickling_bodies_and_heads_leave_the_class_served_and_one_address_is_capped(tmp_path):
    tokens, aid, spare, truck, run_id = seed_classroom(f"sqlite:///{tmp_path / 'slow.db'}", 20)
    env = {"VDLAB_REQUEST_BODY_TIMEOUT_S": "4", "VDLAB_HTTP_HEADER_TIMEOUT_S": "3",
           "VDLAB_MAX_CONNECTIONS_PER_CLIENT": str(CAP)}
    with Server(f"sqlite:///{tmp_path / 'slow.db'}", env=env) as server:
        room = Classroom(server.url, tokens, aid, spare, truck, run_id)

        async def attack():
            work = asyncio.create_task(class_works(room, 6.0))
            await asyncio.sleep(0.5)  # the class is at work when the trickles start
            bodies = asyncio.create_task(trickle_bodies(server.url, 16, 9.0))
            heads = await trickle_heads(server.url, 4, 9.0)
            return await work, await bodies, heads

        lat, bodies, heads = asyncio.run(attack())
        # every student request answered, each within 2 s (before: 503s after 10 s)
        assert dict(lat.codes) == {200: len(lat.seconds)}, lat.codes
        assert max(lat.seconds) < 2.0, sorted(lat.seconds)[-5:]
        # the slow bodies end with a 408 at their timeout (not still sending after 9 s), slow heads closed
        assert bodies == {408: 16}, bodies
        assert set(heads) <= {408, "closed"}, heads
        status, ok_line = asyncio.run(_connections_refused_beyond_the_cap(server.url))
        assert status == 429 and ok_line.startswith(b"HTTP/1.1 200"), (status, ok_line)
