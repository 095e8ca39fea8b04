"""Demo: a topic condition fires an ``async def`` action.

A simulated battery drains on ``/battery`` (std_msgs/Float32, 20 Hz). When its level drops below
10 %, the recipe's ``async def`` action runs on the loop, prints what fired, and the demo exits.
Runs on its own claimed ROS domain, loopback only.
"""

from __future__ import annotations

import asyncio

from std_msgs.msg import Float32

from aiosugar.ros import Bridge
from aiosugar.ros.domain import isolated_ros_env

THRESHOLD = 10.0


async def notify(level: float) -> str:
    """The recipe's action: any async code (an HTTP call, a database write, ...)."""
    await asyncio.sleep(0.01)
    return f"low battery: {level:.1f} % < {THRESHOLD} %"


async def main() -> None:
    fired = asyncio.get_running_loop().create_future()
    async with Bridge() as ros:
        node = ros.create_node("demo")
        pub = node.publisher("battery", Float32, 10)
        level = 30.0

        def drain() -> None:
            nonlocal level
            level -= 1.0
            pub.publish(Float32(data=level))

        def on_battery(msg: Float32) -> None:  # the condition, evaluated on the loop
            if msg.data < THRESHOLD and not fired.done():
                fired.set_result(asyncio.ensure_future(notify(msg.data)))

        node.subscribe("battery", "Float32", 10, handler=on_battery)
        node.timer(0.05, drain)
        action = await asyncio.wait_for(fired, 25)
        print(f"event 'low_battery' fired on /battery -> action notify(): {await action}", flush=True)


if __name__ == "__main__":
    with isolated_ros_env():
        asyncio.run(main())
