"""The documented earlier shutdown names call the one shutdown of each object."""

from typing import Any

from aiosugar import BaseComponent
from aiosugar.ros._jazzy.action_server import LoopActionServer
from aiosugar.ros._jazzy.node import JazzyNode


def _closing(cls: type, name: str, calls: list[str]) -> Any:
    """An instance of ``cls`` (not initialised) whose ``name`` method only records its call."""
    instance = object.__new__(cls)

    async def async_record() -> None:
        calls.append(name)

    def record() -> None:
        calls.append(name)

    setattr(instance, name, async_record if name == "aclose" else record)
    return instance


async def test_component_detach_is_aclose() -> None:
    calls: list[str] = []
    await _closing(BaseComponent, "aclose", calls).detach()
    assert calls == ["aclose"]


async def test_action_server_close_is_aclose() -> None:
    calls: list[str] = []
    await _closing(LoopActionServer, "aclose", calls).close()
    assert calls == ["aclose"]


def test_node_destroy_is_close() -> None:
    calls: list[str] = []
    _closing(JazzyNode, "close", calls).destroy()
    assert calls == ["close"]
