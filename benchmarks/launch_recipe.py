"""The components and recipes of the launch suite.

Component processes import this module to construct their component, so nothing runs at import
(the ROS domain is claimed by the runner, whose environment every process inherits). As a program,
``python -m benchmarks.launch_recipe [--components N] [--check-rate HZ] [--run-type TYPE]
[--no-callables]``
brings up the idle recipe, prints ``ready`` once every component is ACTIVE and runs until SIGINT.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
from collections.abc import Callable

import uvloop
from std_msgs.msg import Float64

from aiosugar import Action, BaseComponent, ComponentConfig, Event, Launcher, Topic, actions, component_action
from benchmarks.rosenv import QOS, TOPIC

#: flow 1 (topic condition → the Monitor's publish_message), flow 2 (→ a component's action)
FLOW1 = Topic(f"{TOPIC}_flow1", Float64, qos_profile=QOS)
FLOW2 = Topic(f"{TOPIC}_flow2", Float64, qos_profile=QOS)
#: where the Monitor's publish_message actions publish
ALARM = Topic(f"{TOPIC}_alarm", Float64, qos_profile=QOS)
IDLE_COMPONENTS = 5


class Stamper(BaseComponent):
    """A component whose actions return at once; ``on_stamp`` returns the stamp it is given, so
    its action trace carries it."""

    def __init__(self, name: str, run_type: str = "timed") -> None:
        super().__init__(name, config=ComponentConfig(run_type=run_type))

    @component_action
    async def on_stamp(self, stamp: float) -> float:
        return stamp

    @component_action
    async def on_signal(self) -> None:
        """The action of a callable event (no trigger data)."""


def never() -> bool:
    """A callable condition of the idle recipe."""
    return False


def flows_recipe(pulse: Callable[[], bool]) -> tuple[Launcher, Stamper, dict[str, Event]]:
    """One component process and the three measured flows, every event ``busy="queue"``."""
    stamper = Stamper("stamper")
    events = {"flow1": Event(FLOW1.msg.data > 0.0, busy="queue", name="flow1"),
              "flow2": Event(FLOW2.msg.data > 0.0, busy="queue", name="flow2"),
              "flow5": Event(pulse, busy="queue", name="flow5")}
    launcher = Launcher()
    launcher.add_pkg([stamper], multiprocessing=True, events_actions={
        events["flow1"]: actions.publish_message(ALARM, Float64(data=1.0)),
        events["flow2"]: Action(stamper.on_stamp, args=(FLOW2.msg.data,)),
        events["flow5"]: Action(stamper.on_signal)})
    return launcher, stamper, events


def bringup_recipe(components: int) -> Launcher:
    """``components`` component processes (default configuration), no events."""
    launcher = Launcher()
    launcher.add_pkg([Stamper(f"bringup_{i}") for i in range(components)], multiprocessing=True)
    return launcher


def idle_recipe(components: int = IDLE_COMPONENTS, check_rate: float | None = None,
                run_type: str = "timed", callables: bool = True) -> Launcher:
    """``components`` component processes and ``2 * components`` events: per component but the
    last, a topic event running its action and a topic event running the Monitor's
    publish_message; for the last, the same pair as callable events (the component's over a
    bridge; polled by the Monitor at ``check_rate``), or as topic events if not ``callables``."""
    stampers = [Stamper(f"idle_{i}", run_type) for i in range(components)]
    events: dict[Event, list[Action]] = {}
    for i, stamper in enumerate(stampers if not callables else stampers[:-1]):
        to_component = Topic(f"{TOPIC}_idle_c{i}", Float64, qos_profile=QOS)
        to_monitor = Topic(f"{TOPIC}_idle_m{i}", Float64, qos_profile=QOS)
        events[Event(to_component.msg.data > 0.0, name=f"to_component_{i}")] = [
            Action(stamper.on_stamp, args=(to_component.msg.data,))]
        events[Event(to_monitor.msg.data > 0.0, name=f"to_monitor_{i}")] = [
            actions.publish_message(ALARM, Float64(data=1.0))]
    if callables:
        events[Event(never, check_rate=check_rate, name="callable_to_component")] = [
            Action(stampers[-1].on_signal)]
        events[Event(never, check_rate=check_rate, name="callable_to_monitor")] = [
            actions.publish_message(ALARM, Float64(data=1.0))]
    launcher = Launcher()
    launcher.add_pkg(stampers, events_actions=events, multiprocessing=True)
    return launcher


async def serve(launcher: Launcher) -> None:
    async with launcher:
        print("ready", flush=True)
        await asyncio.Future()  # until SIGINT cancels the main task


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--components", type=int, default=IDLE_COMPONENTS)
    parser.add_argument("--check-rate", type=float, default=None, help="Hz (default: the Event default)")
    parser.add_argument("--run-type", default="timed", help="the components' run_type (default timed)")
    parser.add_argument("--no-callables", action="store_true", help="topic events only (none polled)")
    args = parser.parse_args(argv)
    launcher = idle_recipe(args.components, args.check_rate, args.run_type, callables=not args.no_callables)
    # on SIGINT the runner cancels serve(), the launcher shuts everything down, run() raises
    with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner, contextlib.suppress(KeyboardInterrupt):
        runner.run(serve(launcher))
    return 0


if __name__ == "__main__":
    # this file runs as __main__: take the classes from the module proper, so the component
    # processes find them by their import path
    from benchmarks.launch_recipe import main as module_main

    raise SystemExit(module_main())
