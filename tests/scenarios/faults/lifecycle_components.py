"""Components of the lifecycle-resilience scenarios (module level: component processes import them)."""

import os
import time
from pathlib import Path

from aiosugar import BaseComponent, ComponentConfig, component_action


class Slow(BaseComponent):
    """Sync lifecycle hooks that take ``configure_s`` / ``activate_s`` seconds (loading a model),
    or, with ``hang``, an activation that never ends."""

    def __init__(self, name: str = "slow", configure_s: float = 0.0, activate_s: float = 0.0,
                 hang: bool = False, status_rate: float = 1.0) -> None:
        super().__init__(name, config=ComponentConfig(run_type="event", status_rate=status_rate))
        self.configure_s, self.activate_s, self.hang = configure_s, activate_s, hang

    def custom_on_configure(self) -> None:
        time.sleep(self.configure_s)

    def custom_on_activate(self) -> None:
        if self.hang:
            time.sleep(3600)
        time.sleep(self.activate_s)

    @component_action
    def pid(self) -> int:
        return os.getpid()


class CrashOnce(BaseComponent):
    """Its process exits with code 3 ``after_s`` seconds into its first configure or activate
    (``hook``): the marker file says a first one happened, so its respawn comes up. ``always``:
    every time."""

    def __init__(self, name: str, marker: str, hook: str = "activate", always: bool = False,
                 after_s: float = 0.0) -> None:
        super().__init__(name, config=ComponentConfig(run_type="event"))
        self.marker, self.hook, self.always, self.after_s = marker, hook, always, after_s

    def _maybe_crash(self, hook: str) -> None:
        if hook == self.hook and (self.always or not Path(self.marker).exists()):
            Path(self.marker).touch()
            time.sleep(self.after_s)
            os._exit(3)

    def custom_on_configure(self) -> None:
        self._maybe_crash("configure")

    def custom_on_activate(self) -> None:
        self._maybe_crash("activate")


class Refuses(BaseComponent):
    """Its activation raises."""

    def __init__(self, name: str = "refuses") -> None:
        super().__init__(name, config=ComponentConfig(run_type="event"))

    def custom_on_activate(self) -> None:
        raise RuntimeError("the camera is not connected")


class Tuned(BaseComponent):
    """A timed component (sync step) that keeps the times of its last steps."""

    def __init__(self, name: str = "tuned") -> None:
        super().__init__(name, config=ComponentConfig(loop_rate=10.0, status_rate=2.0, run_type="timed"))
        self.steps: list[float] = []

    def _execution_step(self) -> None:
        self.steps = [*self.steps[-19:], time.monotonic()]

    @component_action
    def settings(self) -> dict[str, object]:
        config = self.config
        parameters = {name: self.node.rcl.get_parameter(name).value
                      for name in ("loop_rate", "status_rate", "run_type")}
        return {"loop_rate": config.loop_rate, "status_rate": config.status_rate,
                "run_type": config.run_type, "parameters": parameters, "pid": os.getpid(),
                "stepping": self._timer is not None}

    @component_action
    def step_times(self) -> list[float]:
        return self.steps
