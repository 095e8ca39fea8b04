"""Demo: a topic condition fires an ``async def`` action.

A simulated battery drains on ``/battery`` (std_msgs/Float32, 20 Hz). The event
``battery.msg.data < 10.0`` (on change) fires the recipe's ``async def`` action with the level
that triggered it; the demo prints what fired and exits. Runs on its own claimed ROS domain,
loopback only.

The module-level ``launcher`` is the recipe's system: ``aiosugar inspect examples/low_battery.py``
prints its routing without starting ROS (the Monitor evaluates the event, the Launcher runs
``notify``: flow 3).
"""

from __future__ import annotations

import asyncio

from std_msgs.msg import Float32

from aiosugar import Action, Event, Launcher, Topic, run
from aiosugar.ros.domain import isolated_ros_env

battery = Topic("battery", "Float32")
low_battery = Event(battery.msg.data < 10.0, on_change=True, name="low_battery")


async def notify(level: float) -> str:
    """The recipe's action: any async code (an HTTP call, a database write, ...)."""
    await asyncio.sleep(0.01)
    return f"low battery: {level:.1f} %"


launcher = Launcher()
launcher.on(low_battery, Action(notify, args=(battery.msg.data,)))


async def main() -> None:
    async with launcher:
        assert launcher.monitor is not None
        node = launcher.monitor.node  # the recipe's node in this process
        pub = node.publisher("battery", Float32, 10)
        level = 30.0

        def drain() -> None:
            nonlocal level
            level -= 1.0
            pub.publish(Float32(data=level))

        node.timer(0.05, drain)
        fired = await launcher.wait_for(low_battery, timeout=25)
    print(f"event '{fired.event.name}' fired on /battery (data={fired.data['battery'].data}) "
          f"-> action {fired.outcomes[0].action}(): {fired.results[0]}", flush=True)


if __name__ == "__main__":
    with isolated_ros_env():
        run(main())
