"""A recipe run as a script: one component in this process and one in a process of its own, each
logging one line at every level when it activates, then the recipe ends.

``python log_levels.py LEVEL`` calls ``aiosugar.configure_logging(LEVEL)`` first (``-`` calls
nothing: the level then comes from ``$AIOSUGAR_LOG_LEVEL``, as ``aiosugar.run`` applies it).
"""

import logging
import sys

import aiosugar
from aiosugar import BaseComponent, ComponentConfig, Launcher

log = logging.getLogger("aiosugar.component")


class Speaker(BaseComponent):
    def __init__(self, name: str) -> None:
        super().__init__(name, config=ComponentConfig(run_type="event"))

    def custom_on_activate(self) -> None:
        for level in ("debug", "info", "warning", "error"):
            log.log(logging.getLevelName(level.upper()), "%s says %s", self.node_name, level)


async def main() -> None:
    launcher = Launcher()
    launcher.add_pkg([Speaker("here")])
    launcher.add_pkg([Speaker("there")], multiprocessing=True)
    async with launcher:
        pass


if __name__ == "__main__":
    if sys.argv[1] != "-":
        aiosugar.configure_logging(sys.argv[1])
    aiosugar.run(main())
