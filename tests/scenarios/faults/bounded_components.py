"""Components of the bounded-wait and peer-input scenarios (module level: component processes
import them)."""

import asyncio
from pathlib import Path

from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci

from aiosugar import BaseComponent, ComponentConfig


class StuckOnce(BaseComponent):
    """Serves ``<name>/fibonacci`` (``action_server``) or ``<name>/trigger`` (``server``): the
    first goal or request ever (across processes: ``marker`` is created then) never ends; every
    later one is answered at once."""

    def __init__(self, name: str, marker: str, run_type: str = "action_server") -> None:
        kind = {"main_action_type": Fibonacci} if run_type == "action_server" else {"main_srv_type": Trigger}
        super().__init__(name, config=ComponentConfig(run_type=run_type), **kind)
        self.marker = Path(marker)

    async def _first_waits_forever(self) -> None:
        if not self.marker.exists():
            self.marker.touch()
            await asyncio.Event().wait()

    async def main_action_callback(self, goal_handle: object) -> Fibonacci.Result:
        await self._first_waits_forever()
        return Fibonacci.Result(sequence=[0, 1])

    async def main_service_callback(self, request: Trigger.Request, response: Trigger.Response) -> object:
        await self._first_waits_forever()
        response.success = True
        return response
