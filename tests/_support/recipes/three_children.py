"""A recipe run as a script: three component processes, each printing ``active <name>`` once
active, then running until the recipe is stopped.

``python three_children.py MODE``: ``bringup`` (``launcher.bringup()``), ``asyncio``
(``asyncio.run(main())`` around ``async with launcher``, no signal handling of its own) or
``run`` (the same ``main()`` under ``aiosugar.run``). ``main()`` prints ``stopped cleanly`` when
its ``async with`` has exited.
"""

import asyncio
import sys

import aiosugar
from aiosugar import BaseComponent, ComponentConfig, Launcher


class Chatty(BaseComponent):
    def __init__(self, name: str) -> None:
        super().__init__(name, config=ComponentConfig(run_type="event"))

    def custom_on_activate(self) -> None:
        print(f"active {self.node_name}", flush=True)


def launcher() -> Launcher:
    system = Launcher()
    system.add_pkg([Chatty(f"chatty_{i}") for i in range(3)], multiprocessing=True)
    return system


async def main() -> None:
    try:
        async with launcher():
            await asyncio.Event().wait()
    finally:
        print("stopped cleanly", flush=True)


if __name__ == "__main__":
    mode = sys.argv[1]
    if mode == "bringup":
        launcher().bringup()
    elif mode == "asyncio":
        asyncio.run(main())
    else:
        aiosugar.run(main())
