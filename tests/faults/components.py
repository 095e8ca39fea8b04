"""Components of the fault scenarios (module level: component processes import them)."""

import asyncio
import os
import time
from pathlib import Path

from aiosugar import BaseComponent, ComponentConfig, component_action


class Victim(BaseComponent):
    """Counts what its actions receive; can hang a worker thread."""

    def __init__(self, name: str = "victim", **config: object) -> None:
        super().__init__(name, config=ComponentConfig(run_type="event", **config))
        self.values: list[float] = []
        self.count = 0

    @component_action
    async def on_value(self, value: float) -> float:
        self.values.append(value)
        return value

    @component_action
    async def on_burst(self) -> None:
        self.count += 1

    @component_action
    def counted(self) -> int:
        return self.count

    @component_action
    def seen(self) -> list[float]:
        return self.values

    @component_action
    def hang(self, marker: str) -> None:
        """Never returns (in a worker thread), once it has created file ``marker``."""
        Path(marker).touch()
        time.sleep(3600)


class Crasher(BaseComponent):
    """Exits with code 3 a moment after every activation (a crash loop)."""

    def __init__(self, name: str = "crasher") -> None:
        super().__init__(name, config=ComponentConfig(run_type="event"))

    def custom_on_activate(self) -> None:
        asyncio.get_running_loop().call_later(0.2, os._exit, 3)
