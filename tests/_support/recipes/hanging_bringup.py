"""A recipe run as a script: its component class lives in ``__main__``, its configure never ends.

``python hanging_bringup.py N`` brings up N such components, one process each; the test sends
SIGINT while they hang in configure and checks that nothing is left behind.
"""

import asyncio
import sys

from aiosugar import BaseComponent, Launcher


class Hanging(BaseComponent):
    async def custom_on_configure(self) -> None:
        print(f"configuring {self.node_name}", flush=True)
        await asyncio.sleep(3600)


if __name__ == "__main__":
    launcher = Launcher()
    launcher.add_pkg([Hanging(f"hang_{i}") for i in range(int(sys.argv[1]))], multiprocessing=True)
    launcher.bringup()
