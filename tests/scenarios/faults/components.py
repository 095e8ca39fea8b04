"""Components of the fault scenarios (module level: component processes import them)."""

import asyncio
import os
import time
from pathlib import Path

from aiosugar import BaseComponent, ComponentConfig, component_action, component_fallback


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

    async def custom_on_activate(self) -> None:
        asyncio.get_running_loop().call_later(0.2, os._exit, 3)


class Fragile(BaseComponent):
    """Its event action raises; its fallbacks are its own methods, recorded in ``calls``."""

    def __init__(self, name: str = "fragile") -> None:
        super().__init__(name, config=ComponentConfig(run_type="event"))
        self.calls: list[str] = []

    @component_action
    async def explode(self, value: float) -> None:
        raise ValueError(f"cannot handle {value}")

    @component_action
    def break_component(self) -> None:
        self.health_status.set_fail_component()

    @component_fallback
    def heal(self) -> bool:
        self.calls.append("heal")
        return True

    @component_fallback
    def fail_a(self) -> bool:
        self.calls.append("a")
        return False

    @component_fallback
    def fail_b(self) -> None:
        self.calls.append("b")
        raise RuntimeError("b does not help either")

    @component_fallback
    def give_up(self) -> None:
        self.calls.append("giveup")

    @component_action
    def report(self) -> dict[str, object]:
        return {"calls": self.calls, "healthy": self.health_status.is_healthy,
                "gave_up": self.fallbacks_state.gave_up}
