"""The bodies being received at once hold a bounded number of bytes (backend.request_body): a thousand
connections each trickling most of a megabyte would otherwise hold a gigabyte for the body timeout.
Past the bound a request is a 503 with Retry-After; the bytes are given back when a body is complete or
given up, so the next request passes. At the ASGI level, with bodies that arrive when the test says."""

from __future__ import annotations

import asyncio

from backend.request_body import ReadBodyFirst


def test_bodies_in_flight_are_bounded_and_given_back():
    async def scenario():
        seen = []

        async def app(scope, receive, send):
            seen.append((await receive())["body"])
            await send({"type": "http.response.start", "status": 200, "headers": []})
            await send({"type": "http.response.body", "body": b"ok"})

        gate = ReadBodyFirst(app, max_bytes=100, timeout_s=5.0, buffered_max=250)

        async def request(go: asyncio.Event):
            """One request of 91 bytes: 90 at once, the last one when ``go`` is set."""
            parts = [{"type": "http.request", "body": b"x" * 90, "more_body": True},
                     {"type": "http.request", "body": b"y", "more_body": False}]
            answers = []

            async def receive():
                if len(parts) == 1:
                    await go.wait()
                return parts.pop(0)

            async def send(message):
                answers.append(message)

            await gate({"type": "http", "headers": [(b"content-length", b"91")]}, receive, send)
            start = next(m for m in answers if m["type"] == "http.response.start")
            return start["status"], dict(start.get("headers") or [])

        go = asyncio.Event()
        slow = [asyncio.create_task(request(go)) for _ in range(2)]  # 180 bytes held
        await asyncio.sleep(0.05)
        status, headers = await request(go)  # 90 more would pass 250
        assert status == 503 and headers[b"retry-after"] == b"1", (status, headers)
        go.set()
        assert [(await t)[0] for t in slow] == [200, 200]
        assert gate.buffered == 0 and seen == [b"x" * 90 + b"y"] * 2
        assert (await request(go))[0] == 200  # given back: the next one passes

    asyncio.run(scenario())
