"""Liveness of component processes (``aiosugar._procs.liveness``): a deadline per watched name,
pushed by its heartbeats; silence is reported once; unwatched names are ignored."""

from __future__ import annotations

import asyncio

from aiosugar._procs.liveness import Liveness


async def test_silence_is_reported_once_and_beats_keep_a_name_alive() -> None:
    silent: list[str] = []
    liveness = Liveness(0.2, silent.append)
    liveness.watch("beating")
    liveness.watch("quiet")
    for _ in range(6):  # 0.3 s of heartbeats every 0.05 s
        await asyncio.sleep(0.05)
        liveness.beat("beating")
    assert silent == ["quiet"]
    await asyncio.sleep(0.4)  # the beats stopped: reported once, and "quiet" not again
    assert silent == ["quiet", "beating"]
    liveness.beat("beating")  # no longer watched: ignored
    await asyncio.sleep(0.3)
    assert silent == ["quiet", "beating"]
    liveness.close()


async def test_unwatch_and_close_stop_the_deadlines_and_watch_starts_afresh() -> None:
    silent: list[str] = []
    liveness = Liveness(0.5, silent.append)
    liveness.watch("a")
    liveness.watch("b")
    liveness.beat("nobody")  # not watched: ignored
    liveness.unwatch("a")
    await asyncio.sleep(0.2)
    liveness.watch("b")  # re-attached: the deadline runs from now
    await asyncio.sleep(0.4)  # past b's first deadline, before its second
    assert silent == []
    await asyncio.sleep(0.3)
    assert silent == ["b"]
    liveness.watch("c")
    liveness.close()
    await asyncio.sleep(0.2)
    assert silent == ["b"]
