"""The admission gate's estimates (issue 20): ``Retry-After`` from how long slots are held now, a burst
beyond capacity refused as soon as it cannot be served in time (not after the whole queue timeout), one
client address's share of the queue; and a short 422 for thousands of unknown signal names.

Before: the estimate was the average of finished requests only (10 ms at a cold start, however long the
holders had held): ``Retry-After: 1`` when the wait was longer, and a cold burst waited its 10 s.
"""

from __future__ import annotations

import asyncio
import time

import pytest

from backend.admission import Gate, Overloaded
from backend.results import DataSelectionError, _check_signals


def _age_holders(gate: Gate, seconds: float) -> None:
    """As if every current holder took its slot ``seconds`` ago."""
    for token in gate._holders:
        gate._holders[token] -= seconds


def test_retry_after_counts_how_long_the_current_holders_have_held():
    async def main():
        gate = Gate(slots=2, queue_timeout_s=1.0, max_queued=100)
        await gate.acquire()
        await gate.acquire()
        _age_holders(gate, 8.0)  # both slots held for 8 s by requests that have not finished
        with pytest.raises(Overloaded) as refused:
            await gate.acquire()  # 8 s / 2 slots: it would not be served within its 1 s
        assert refused.value.retry_after in (4, 5)  # 8 s / 2, rounded up; not 1
        assert gate.waiting == 0

    asyncio.run(main())


def test_a_cold_burst_beyond_capacity_is_refused_long_before_the_queue_timeout():
    async def main():
        gate = Gate(slots=2, queue_timeout_s=6.0, max_queued=1000)
        await gate.acquire()
        await gate.acquire()  # two requests that hold their slots throughout
        t0 = time.monotonic()

        async def one():
            try:
                await gate.acquire()
            except Overloaded as exc:
                return time.monotonic() - t0, exc.retry_after
            return None

        outcomes = await asyncio.gather(*(one() for _ in range(60)))
        refused = [o for o in outcomes if o is not None]
        assert len(refused) == 60 and gate.waiting == 0
        # the slots are stuck from half the timeout on (3 s): shed then, not held for the whole 6 s
        early = [s for s, _ in refused if s < 4.5]
        assert len(early) >= 50, sorted(s for s, _ in refused)
        assert gate.stats["shed"] >= 50 and max(r for _, r in refused) >= 2

    asyncio.run(main())


def test_one_client_address_cannot_fill_the_queue():
    async def main():
        gate = Gate(slots=1, queue_timeout_s=5.0, max_queued=100, max_queued_per_client=2)
        token = await gate.acquire("a")
        waiting = [asyncio.create_task(gate.acquire("a")) for _ in range(2)]
        await asyncio.sleep(0)
        with pytest.raises(Overloaded) as refused:
            await gate.acquire("a")
        assert "this client address" in refused.value.message
        other = asyncio.create_task(gate.acquire("b"))  # another address still queues
        await asyncio.sleep(0)
        assert gate.waiting == 3
        gate.release(token)
        for task in [*waiting, other]:
            gate.release(await task)
        assert gate.busy == 0 and gate.waiting == 0 and not gate._queued_of

    asyncio.run(main())


def test_thousands_of_unknown_signals_are_a_short_422_naming_the_first_few():
    names = [f"nosuch{k}" for k in range(15000)]
    with pytest.raises(DataSelectionError) as exc:
        _check_signals(names, ["y", "u"])
    message = exc.value.message
    assert len(message) < 300 and "'nosuch0'" in message and "'nosuch4'" in message and "'nosuch5'" not in message
    assert "and 14995 more" in message and "valid: y, u" in message
