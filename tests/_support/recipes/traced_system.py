"""A running system for ``aiosugar trace``: ``ticker`` in the launcher's process and ``failer`` in
its own, in namespace ``/traced``, each publishing a count at 20 Hz on its own topic and owning one
event on it: ``ticks`` (``/traced/ticks``) runs ``ticker.double`` with the count, ``fails``
(``/traced/fails``) runs ``failer.fail``, which raises. Prints ``ready`` once both are active;
runs until stopped (SIGINT/SIGTERM).

``python traced_system.py``.
"""

from __future__ import annotations

import asyncio

from std_msgs.msg import Int32

import aiosugar
from aiosugar import Action, BaseComponent, ComponentConfig, Event, Launcher, Topic, component_action


class Ticker(BaseComponent):
    """Publishes 1, 2, ... at 20 Hz on ``topic`` while active."""

    def __init__(self, name: str, topic: str) -> None:
        super().__init__(name, config=ComponentConfig(run_type="event"))
        self.topic = topic
        self.count = 0
        self._timer = None
        self._publisher = None

    async def custom_on_activate(self) -> None:
        self._publisher = self.node.publisher(self.topic, Int32, 10)
        self._timer = self.node.timer(0.05, self._tick)

    async def custom_on_deactivate(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        self._timer = None

    def _tick(self) -> None:
        self.count += 1
        self._publisher.publish(Int32(data=self.count))

    @component_action
    def double(self, value: int = 0) -> int:
        return 2 * value

    @component_action
    def fail(self) -> None:
        raise RuntimeError("asked to fail")


ticker, failer = Ticker("ticker", "ticks"), Ticker("failer", "fails")
TICKS, FAILS = Topic("ticks", "Int32"), Topic("fails", "Int32")
ticks = Event(TICKS, name="ticks", busy="queue")
fails = Event(FAILS, name="fails", busy="queue")

launcher = Launcher(namespace="traced")
launcher.add_pkg([ticker], events_actions={ticks: Action(ticker.double, args=(TICKS.msg.data,))})
launcher.add_pkg([failer], multiprocessing=True, events_actions={fails: Action(failer.fail)})


async def main() -> None:
    async with launcher:
        print("ready", flush=True)
        await asyncio.Event().wait()


if __name__ == "__main__":
    aiosugar.run(main())
