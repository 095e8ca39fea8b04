"""``AsyncResource``: the one shape of everything aiosugar starts and shuts down on the loop.

``await start()`` brings it up, ``await aclose()`` shuts it down, and ``async with`` is exactly
those two: ``__aenter__`` is ``start()``, ``__aexit__`` is ``aclose()`` whatever ended the block
(an exception in the block propagates after it). Nothing calls ``__aexit__`` by hand: code that
shuts a resource down calls ``aclose()``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Self


class AsyncResource(ABC):
    """Started with ``start()``, shut down with ``aclose()``, or both by ``async with``."""

    @abstractmethod
    async def start(self) -> None:
        """Bring the resource up; a start that fails leaves nothing running and raises."""

    @abstractmethod
    async def aclose(self) -> None:
        """Shut the resource down."""

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.aclose()
