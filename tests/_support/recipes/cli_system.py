"""A running system for the command-line tests: ``counter`` in the launcher's process and
``worker`` in its own, both in namespace ``/cli``, each with a typed config (``gain``, ``label``,
``limits``), ``@component_action`` methods and a 20 Hz publisher (``counter`` on
``/cli/count``, std_msgs/Int32; ``worker`` on ``/cli/level``, std_msgs/Float32). ``worker``
also subscribes to ``/cli/command`` (std_msgs/String) and ``last_command()`` returns the last
one received. ``worker`` watches the event ``counting`` (``/cli/count`` above 0, evaluated in its
process) and runs ``add(1, 2)`` on each trigger (busy: drop). Prints ``ready`` once both are
active; runs until stopped (SIGINT/SIGTERM).

``python cli_system.py [NAMESPACE]`` (``cli`` by default: a second system in the same domain
takes another one).
"""

from __future__ import annotations

import asyncio
import sys

import attrs
from std_msgs.msg import Float32, Int32, String

import aiosugar
from aiosugar import Action, BaseComponent, ComponentConfig, Event, Launcher, Topic, component_action


@attrs.define(kw_only=True)
class CounterConfig(ComponentConfig):
    gain: float = 1.5
    label: str = "front"
    limits: list[int] = attrs.Factory(lambda: [1, 2, 3])


class Counter(BaseComponent):
    """Publishes a count at 20 Hz on ``<name's topic>``; its actions add and greet."""

    def __init__(self, name: str, topic: str, msg_type: type) -> None:
        super().__init__(name, config=CounterConfig(run_type="event"))
        self.topic, self.msg_type = topic, msg_type
        self.count = 0
        self.commands: list[str] = []
        self._timer = None
        self._publisher = None
        self._subscription = None

    async def custom_on_activate(self) -> None:
        self._publisher = self.node.publisher(self.topic, self.msg_type, 10)
        self._timer = self.node.timer(0.05, self._tick)
        if self.node_name == "worker":
            self._subscription = self.node.subscribe("command", String, 10, handler=self._on_command)

    async def custom_on_deactivate(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        if self._subscription is not None:
            self._subscription.close()
        if self._publisher is not None:
            self.node.unpublish(self._publisher)
        self._timer = self._publisher = self._subscription = None

    def _tick(self) -> None:
        self.count += 1
        value = self.count if self.msg_type is Int32 else float(self.count) * self.config.gain
        self._publisher.publish(self.msg_type(data=value))

    def _on_command(self, msg: String) -> None:
        self.commands.append(msg.data)

    @component_action
    def add(self, a: int, b: int = 0) -> int:
        return a + b

    @component_action
    def greet(self, name: str, excited: bool = False) -> dict:
        return {"greeting": f"hello {name}{'!' if excited else ''}", "by": self.node_name,
                "gain": self.config.gain}

    @component_action
    def fail(self) -> None:
        raise RuntimeError("asked to fail")

    @component_action
    def last_command(self) -> str | None:
        return self.commands[-1] if self.commands else None


launcher = Launcher(namespace=sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else "cli")
launcher.add_pkg([Counter("counter", "count", Int32)])
worker = Counter("worker", "level", Float32)
counting = Event(Topic("count", "Int32").msg.data > 0, name="counting")
launcher.add_pkg([worker], multiprocessing=True,
                 events_actions={counting: Action(worker.add, args=(1, 2))})


async def main() -> None:
    async with launcher:
        print("ready", flush=True)
        await asyncio.Event().wait()


if __name__ == "__main__":
    aiosugar.run(main())
