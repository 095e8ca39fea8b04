"""A recipe run as a script whose stderr may be broken: one component process floods its output.

``python noisy_child.py LINES``: brings up ``noisy`` (heartbeat at 10 Hz, liveness 2 s, one
retry), has it write LINES lines of 1 KB through Python logging, ``print`` and rclpy's logger
(rcutils, straight to descriptor 2), twice; then counts 40 more heartbeats (4 s, two liveness
timeouts) and calls it once more. Prints to stdout ``result <heartbeats> <same pid> <answer>``
and exits 0 after a clean shutdown. Whatever stderr is (a closed pipe, a pipe nobody reads,
/dev/full), nothing may freeze.
"""

import asyncio
import logging
import sys
import time
import traceback

from aiosugar_interfaces.msg import ComponentStatus

import aiosugar
from aiosugar import Action, BaseComponent, ComponentConfig, Launcher, component_action

HEARTBEATS = 40


class Noisy(BaseComponent):
    def __init__(self) -> None:
        super().__init__("noisy", config=ComponentConfig(run_type="event", status_rate=10.0))

    @component_action
    def chatter(self, lines: int) -> int:
        import rclpy.logging

        ros_log = rclpy.logging.get_logger("noisy_rcutils")
        text = "x" * 1000
        for i in range(lines):
            logging.getLogger("noisy").warning("%d %s", i, text)
            print(i, text)
            if i % 10 == 0:
                ros_log.warning(f"{i} {text}")
        return lines

    @component_action
    def ping(self) -> str:
        return "pong"


async def main(lines: int) -> None:
    launcher = Launcher()
    noisy = Noisy()
    launcher.add_pkg([noisy], multiprocessing=True)
    launcher.on_process_fail(max_retries=1, backoff=0.1, liveness_timeout=2.0)
    async with launcher:
        pid = launcher._processes["noisy"].pid
        for _ in range(2):
            await launcher.execute(Action(noisy.chatter, kwargs={"lines": lines}), timeout=60)
        beats: asyncio.Queue[float] = asyncio.Queue()
        node = launcher.monitor.node
        node.subscribe("/noisy/status", ComponentStatus, 10,
                       handler=lambda _: beats.put_nowait(time.monotonic()))
        count = 0
        async with asyncio.timeout(30):
            while count < HEARTBEATS:
                await beats.get()
                count += 1
        answer = await launcher.execute(Action(noisy.ping), timeout=10)
        same = launcher._processes["noisy"].pid == pid  # never killed by liveness, never respawned
    print("result", count, same, answer, flush=True)


if __name__ == "__main__":
    try:
        aiosugar.run(main(int(sys.argv[1])))
    except BaseException:
        traceback.print_exc(file=sys.stdout)  # stderr may be what is broken
        raise
