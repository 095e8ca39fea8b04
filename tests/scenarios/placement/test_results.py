"""One behaviour wherever a component runs (issue 13, items 5-7), each scenario in both placements.

- undecorated methods: one rule (only ``@component_action`` methods are a component's actions),
  refused with the decorator's name on every path: ``add_pkg``/``on``, ``add_event``, routing,
  ``Launcher.execute``;
- results: one conversion rule (``aiosugar._component.results``) for ``execute`` and for event
  runs, the same ``ResultNotSendableError`` for a result that cannot cross a process, the
  trigger's messages in ``run.data``, a raised error's type name as the remote error's ``kind``;
- message types: a publisher of another type on a watched topic is warned about once, naming both
  types and its node; a clash the middleware refuses at subscription time is a ``TopicTypeError``.

The components run in the launcher's process (``in-process``), in a process of their own
(``multiprocess``), or, for results, in the process that replaced a killed one (``respawned``);
a plain rclpy process (``_support/peers/level.py``, as ``/peer/level`` or ``/peer/typed_publisher``)
publishes what the events watch.
"""

from __future__ import annotations

import asyncio
import os
import signal
from collections.abc import Callable
from typing import Any

import pytest
from std_msgs.msg import Bool, Float32, Float64

from aiosugar import (
    Action,
    BaseComponent,
    BringupError,
    Event,
    EventEngine,
    Launcher,
    RemoteActionError,
    ResultNotSendableError,
    Topic,
    actions,
    component_action,
)
from aiosugar.errors import TopicTypeError
from aiosugar.routing import route
from tests._support.waiting import until

LEVEL = Topic("level", "Float32")
MODES = ["in-process", "multiprocess"]
TYPED = "/typed"


class Results(BaseComponent):
    """Returns one value of each kind the results rule names; importable by a component process."""

    def __init__(self, name: str = "results") -> None:
        super().__init__(name)

    @component_action
    def pair(self, value: float = 1.0) -> tuple[float, str]:
        return (value, "a")

    @component_action
    async def keyed(self) -> dict[int, tuple[int, int]]:
        return {1: (2, 3)}

    @component_action
    def message(self, value: float = 1.0) -> Float64:
        return Float64(data=value)

    @component_action
    def unsendable(self) -> set[int]:
        return {1}

    @component_action
    def fails(self) -> None:
        raise ValueError("no luck")

    def helper(self) -> int:
        """Not decorated: not an action of the component, wherever it runs."""
        return 1


@pytest.fixture(params=MODES)
def multiprocessing(request: pytest.FixtureRequest) -> bool:
    return request.param == "multiprocess"


@pytest.fixture(params=[*MODES, pytest.param("respawned", marks=pytest.mark.slow)])
def placement(request: pytest.FixtureRequest) -> str:
    """Where the component runs: here, in a process of its own, or in the process that replaced
    its killed first one."""
    return str(request.param)


def launcher_for(placement: str) -> Launcher:
    launcher = Launcher()
    if placement == "respawned":
        launcher.on_process_fail(backoff=0.1)
    return launcher


async def respawned_if(placement: str, launcher: Launcher, name: str) -> None:
    """In the ``respawned`` placement, SIGKILL the component's process and wait until the process
    that replaced it is ACTIVE."""
    if placement != "respawned":
        return
    old = launcher._processes[name]
    os.kill(old.pid, signal.SIGKILL)
    await asyncio.wait_for(old.exited(), 10)
    await until(lambda: launcher._processes[name] is not old
                and launcher._processes[name].lifecycle_state == "active", 20, "ACTIVE again")


class Output:
    """What the test process logged and what its component processes printed (their lines reach
    the launcher's stderr), accumulated: ``capfd.readouterr`` hands each line out once."""

    def __init__(self, capfd: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture) -> None:
        self._capfd = capfd
        self._caplog = caplog
        self._err = ""

    @property
    def text(self) -> str:
        self._err += self._capfd.readouterr().err
        return self._err + self._caplog.text


UNDECORATED = (r"Results\.helper of component 'results' is not a component action.*"
               "decorate 'helper' with @component_action")


async def test_an_undecorated_method_is_refused_on_every_path(multiprocessing: bool) -> None:
    results = Results()
    low = Event(LEVEL.msg.data < 10.0, name="low")
    launcher = Launcher()
    with pytest.raises(TypeError, match=f"event 'low': {UNDECORATED}"):
        launcher.add_pkg([results], events_actions={low: Action(results.helper)},
                         multiprocessing=multiprocessing)
    assert launcher._components == []  # refused before anything was added
    launcher.add_pkg([results], multiprocessing=multiprocessing)
    with pytest.raises(TypeError, match=UNDECORATED):
        launcher.on(low, [Action(results.pair), Action(results.helper)])
    with pytest.raises(TypeError, match=f"component 'results': event 'low': {UNDECORATED}"):
        results.add_event(low, Action(results.helper))
    with pytest.raises(TypeError, match=UNDECORATED):
        route({low: Action(results.helper)}, [results])
    assert launcher.routing().components == {"results": []}  # nothing of the refused calls stayed
    async with launcher:
        with pytest.raises(TypeError, match=f"execute: {UNDECORATED}"):
            await launcher.execute(Action(results.helper))
        assert await launcher.execute(Action(results.pair)) == [1.0, "a"]  # a decorated one runs


async def test_execute_converts_results_by_one_rule_and_fails_the_same_way(placement: str) -> None:
    multiprocessing = placement != "in-process"
    results = Results()
    launcher = launcher_for(placement)
    launcher.add_pkg([results], multiprocessing=multiprocessing)
    async with launcher:
        await respawned_if(placement, launcher, "results")
        assert await launcher.execute(Action(results.pair, args=(2.0,))) == [2.0, "a"]
        assert await launcher.execute(Action(results.keyed)) == {"1": [2, 3]}
        message = await launcher.execute(Action(results.message, kwargs={"value": 2.5}))
        assert type(message) is Float64 and message == Float64(data=2.5)
        with pytest.raises(ResultNotSendableError) as unsendable:
            await launcher.execute(Action(results.unsendable))
        assert isinstance(unsendable.value, RemoteActionError) and isinstance(unsendable.value, TypeError)
        assert str(unsendable.value).startswith(
            "ResultNotSendableError: component 'results': the result of action 'unsendable' (set) cannot "
            "cross a process")
        expected = RemoteActionError if multiprocessing else ValueError
        with pytest.raises(expected, match="no luck") as failed:
            await launcher.execute(Action(results.fails))
        if multiprocessing:  # the type it raised there, by name
            assert failed.value.kind == "ValueError" and "component 'results'" in str(failed.value)
        # the Monitor's calls of a component's methods: one handling, the same errors, in both
        assert await launcher.execute(actions.update_parameter(results, "loop_rate", 5.0)) is True
        with pytest.raises(RemoteActionError) as missing:
            await launcher.execute(actions.reconfigure(results, "/nonexistent/results.yaml"))
        assert missing.value.kind == "FileNotFoundError"
        assert str(missing.value).startswith("FileNotFoundError: component 'results': 'reconfigure' raised "
                                             "FileNotFoundError: ")


async def test_event_runs_carry_converted_results_and_the_trigger_messages(
        placement: str, peer: Callable[..., object]) -> None:
    results = Results()
    low = Event(LEVEL.msg.data < 10.0, handle_once=True, name="low")
    launcher = launcher_for(placement)
    launcher.add_pkg([results], multiprocessing=placement != "in-process", events_actions={low: [
        Action(results.pair, args=(LEVEL.msg.data,)), Action(results.message, args=(LEVEL.msg.data,)),
        Action(results.unsendable), Action(results.keyed)]})
    async with launcher:
        await respawned_if(placement, launcher, "results")
        waiter = asyncio.ensure_future(launcher.wait_for(low, 30, owner="results"))
        await asyncio.sleep(0)
        peer("level.py", "/level", "3.0")
        run = await waiter
    pair, message, unsendable, keyed = run.outcomes
    assert pair.result == [3.0, "a"] and keyed.result == {"1": [2, 3]}
    assert type(message.result) is Float64 and message.result == Float64(data=3.0)
    assert isinstance(unsendable.error, ResultNotSendableError) and unsendable.result is None
    assert str(unsendable.error).startswith(
        "ResultNotSendableError: component 'results': the result of action 'Results.unsendable' (set) "
        "cannot cross a process")
    assert list(run.data) == ["level"]
    assert type(run.data["level"]) is Float32 and run.data["level"].data == 3.0
    assert len(run.trigger.receptions) == 1 and run.trigger.id


async def test_a_publisher_of_another_type_is_warned_about_once(
        multiprocessing: bool, peer: Callable[..., object], capfd: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    results = Results()
    typed = Event(Topic(TYPED, "Float32"), name="typed")
    launcher = Launcher()
    launcher.add_pkg([results], multiprocessing=multiprocessing, events_actions={typed: Action(results.pair)})
    output = Output(capfd, caplog)
    warning = ("topic '/typed': /results subscribes to it as std_msgs/msg/Float32, but /peer/typed_publisher "
               "publishes it as std_msgs/msg/Float64: none of those messages arrive")
    async with launcher:
        peer("level.py", TYPED, "1.0", "Float64", "typed_publisher")
        await until(lambda: warning in output.text, 20, "the type warning")
        assert await launcher.execute(Action(results.pair)) == [1.0, "a"]  # the component still serves
    assert output.text.count(warning) == 1


async def test_the_type_watch_warns_once_per_publisher_and_type(
        ros: Any, peer: Callable[..., object], caplog: pytest.LogCaptureFixture) -> None:
    node = ros.create_node("watcher")
    node.subscribe(TYPED, Float32, 10)
    peer("level.py", TYPED, "1.0", "Float64", "typed_publisher")
    await until(lambda: "/peer/typed_publisher publishes it as std_msgs/msg/Float64" in caplog.text, 20,
                "the type warning")
    for _ in range(3):
        ros._types.check()
    assert caplog.text.count("/peer/typed_publisher publishes it") == 1


async def test_a_clash_known_at_subscription_time_is_a_type_error_naming_both_types(ros: Any) -> None:
    publisher = ros.create_node("publisher")
    publisher.publisher("clash", Float64, 10)
    engine = EventEngine(ros.create_node("engine"))
    engine.add(Event(Topic("clash", "Float32"), name="clash"), [])
    with pytest.raises(TopicTypeError) as clash:  # not an ExceptionGroup around RCLError
        async with engine:
            pass
    assert (clash.value.topic, clash.value.ours, clash.value.theirs, clash.value.nodes) == (
        "/clash", "std_msgs/msg/Float32", ["std_msgs/msg/Float64"], ["/publisher"])
    assert isinstance(clash.value, TypeError) and "(by /publisher)" in str(clash.value)
    with pytest.raises(TopicTypeError, match="cannot create a publisher of type std_msgs/msg/Bool"):
        publisher.publisher("clash", Bool, 10)


async def test_a_clash_with_the_launchers_own_publisher_is_refused_or_warned_about(
        multiprocessing: bool, capfd: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture) -> None:
    """The Monitor (in the launcher's process) publishes Float64 on a topic a component watches as
    Float32: one process takes one type per topic, so in the launcher's process the component's
    subscription is refused at activation (a ``BringupError`` naming the ``TopicTypeError``); in
    a process of its own, it is warned about."""
    results = Results()
    clash = Topic("/clash", "Float32")
    launcher = Launcher()
    launcher.add_pkg([results], multiprocessing=multiprocessing, events_actions={
        Event(clash, name="clash"): Action(results.pair),
        Event(LEVEL.msg.data < 0.0, name="never"): actions.publish_message(Topic("/clash", "Float64"),
                                                                            Float64(data=1.0))})
    if not multiprocessing:
        with pytest.raises(BringupError, match="TopicTypeError: topic '/clash'.*std_msgs/msg/Float32.*"
                                               r"std_msgs/msg/Float64 \(by /monitor\)"):
            async with launcher:
                pass
        return
    output = Output(capfd, caplog)
    async with launcher:
        await until(lambda: "topic '/clash': /results subscribes to it as std_msgs/msg/Float32, but /monitor "
                            "publishes it as std_msgs/msg/Float64" in output.text, 20, "the type warning")


def test_the_execute_method_service_reports_what_a_method_raised_by_its_type_name() -> None:
    from aiosugar_interfaces.srv import ExecuteMethod

    from aiosugar._component.execute_method import result_of

    raised = ExecuteMethod.Response(success=False, error_msg="'m' raised ValueError: no luck")
    with pytest.raises(RemoteActionError, match="no luck") as error:
        result_of(raised, "c", "m")
    assert error.value.kind == "ValueError"
    refused = ExecuteMethod.Response(success=False, error_msg="component 'c' does not have a method ...")
    with pytest.raises(RemoteActionError) as error:
        result_of(refused, "c", "m")
    assert error.value.kind == "ExecuteMethodError"


async def test_a_run_report_over_the_channel_limit_leaves_the_trigger_messages_out(
        caplog: pytest.LogCaptureFixture) -> None:
    from std_msgs.msg import UInt8MultiArray

    from aiosugar._engine.outcomes import ActionOutcome, EventRun, Trigger
    from aiosugar._procs.control import LINE_LIMIT, parse
    from aiosugar._procs.remote_runs import RemoteRuns, run_line

    big = Event(Topic("big", "UInt8MultiArray"), name="big")
    run = EventRun(Trigger(big, {"big": UInt8MultiArray(data=bytes(LINE_LIMIT))}, {"/big": 7}, 1.0),
                   [ActionOutcome("pair", 1.0, 2.0, result=[1.0, "a"]),
                    ActionOutcome("message", 1.0, 2.0, result=Float64(data=2.0))])
    encoded = run_line(run, 1)
    assert len(encoded) <= LINE_LIMIT
    runs = RemoteRuns({big.id: (big, 2)})
    pending = asyncio.ensure_future(runs.wait_for(big, 5))
    await asyncio.sleep(0)
    runs.feed(parse(encoded)["run"])
    rebuilt = await pending
    assert rebuilt.data == {} and rebuilt.trigger.receptions == {"/big": 7}
    assert rebuilt.results == [[1.0, "a"], Float64(data=2.0)]
    assert "the messages of its trigger (big) were left out of the run's report" in caplog.text
