"""``AsyncResource``: ``async with`` is ``start()`` then ``aclose()``, whatever ends the block."""

import pytest

from aiosugar._core.resources import AsyncResource


class _Recorded(AsyncResource):
    def __init__(self, fail_start: bool = False) -> None:
        self.calls: list[str] = []
        self._fail_start = fail_start

    async def start(self) -> None:
        self.calls.append("start")
        if self._fail_start:
            raise RuntimeError("start failed")

    async def aclose(self) -> None:
        self.calls.append("aclose")


async def test_async_with_starts_gives_the_resource_and_closes_it() -> None:
    resource = _Recorded()
    async with resource as entered:
        assert entered is resource and resource.calls == ["start"]
    assert resource.calls == ["start", "aclose"]


async def test_an_error_in_the_block_closes_the_resource_and_propagates() -> None:
    resource = _Recorded()
    with pytest.raises(KeyError):
        async with resource:
            raise KeyError("in the block")
    assert resource.calls == ["start", "aclose"]


async def test_a_failed_start_raises_without_entering_the_block() -> None:
    resource = _Recorded(fail_start=True)
    with pytest.raises(RuntimeError, match="start failed"):
        async with resource:
            pytest.fail("the block ran")
    assert resource.calls == ["start"]  # start itself leaves nothing running


def test_start_and_aclose_must_be_implemented() -> None:
    class Half(AsyncResource):
        async def start(self) -> None: ...

    with pytest.raises(TypeError, match="aclose"):
        Half()  # type: ignore[abstract]
