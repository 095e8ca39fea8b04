"""Components of the output scenarios (module level: component processes import them)."""

from aiosugar import BaseComponent, ComponentConfig, component_action


class Echo(BaseComponent):
    """Its ``explode`` raises an error that echoes its argument; ``on_value`` returns it. Its
    heartbeat is at 10 Hz."""

    def __init__(self, name: str = "echo") -> None:
        super().__init__(name, config=ComponentConfig(run_type="event", status_rate=10.0))

    @component_action
    async def explode(self, value: str) -> None:
        raise ValueError(f"cannot handle {value}")

    @component_action
    async def on_value(self, value: float) -> float:
        return value
