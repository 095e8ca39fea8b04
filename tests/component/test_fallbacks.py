"""Component fallbacks: the exact attempt sequence, giveup, resets on recovery, which fallback runs
for which failure, the loop never blocked, pickling, and the same behaviour in a component process."""

import asyncio
import pickle
import threading
from collections.abc import AsyncIterator

import anyio
import pytest
from aiosugar_interfaces.msg import ComponentStatus
from std_msgs.msg import Bool

from aiosugar import (
    Action,
    BaseComponent,
    Bridge,
    ComponentConfig,
    ComponentFallbacks,
    Fallback,
    Launcher,
    Topic,
    actions,
    component_action,
    component_fallback,
)
from tests._support.waiting import until

#: attempts 5 ms apart: the sequences run quickly (the default is 1 Hz)
RATE = 200.0
EVENT_ONLY = ComponentConfig(run_type="event", status_rate=20.0)


def scripted(calls: list[str], name: str, results: list[object], is_async: bool = False) -> Action:
    """An action recording its name in ``calls`` and returning (or raising) the next of ``results``
    (False once they run out)."""
    pending = iter(results)

    def step() -> object:
        calls.append(name)
        result = next(pending, False)
        if isinstance(result, Exception):
            raise result
        return result

    async def step_async() -> object:
        return step()

    return Action(step_async if is_async else step, name=name)


class Patient(BaseComponent):
    def __init__(self, fallbacks: ComponentFallbacks | None = None, name: str = "patient") -> None:
        super().__init__(name, config=EVENT_ONLY, fallbacks=fallbacks)


def attempts(component: BaseComponent) -> list[tuple[str, str, int, bool]]:
    return [(a.slot, a.action, a.number, a.recovered) for a in component.fallbacks_state.attempts]


def settled(component: BaseComponent) -> bool:
    """No attempt running or due."""
    return not component.fallbacks_state.running


async def failure_then_healthy(statuses: AsyncIterator[ComponentStatus], failure: int) -> None:
    """Until the status topic shows ``failure``, then healthy (the fallback's recovery)."""
    for wanted in (failure, ComponentStatus.STATUS_HEALTHY):
        async for status in statuses:
            if status.status == wanted:
                break


async def started(component: BaseComponent, ros: Bridge) -> BaseComponent:
    await component.attach(ros)
    assert await component.start()
    return component


def test_declarations_single_action_equals_one_element_list_and_are_checked() -> None:
    a, b = Action(print, name="a"), Action(print, name="b")
    assert [x.name for x in Fallback([a, b], max_retries=2).sequence()] == ["a", "a", "b", "b"]
    assert Fallback(a, max_retries=3).sequence() == Fallback([a], max_retries=3).sequence() == [a, a, a]
    assert Fallback(a).sequence() == Fallback([a]).sequence() == [a]  # None: one attempt per action
    slots = ComponentFallbacks(on_any_fail=a, on_component_fail=[a, b], on_giveup=Fallback(b))
    assert slots.on_any_fail.actions == (a,) and slots.on_component_fail.actions == (a, b)
    slots.on_system_fail = b  # assignments are coerced and checked too
    assert slots.on_system_fail.actions == (b,)
    assert slots.slot_for(ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL) == "on_any_fail"
    assert slots.slot_for(ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL) == "on_component_fail"
    assert slots.slot_for(ComponentStatus.STATUS_GENERAL_FAILURE) == "on_any_fail"
    assert slots.slot_for(ComponentStatus.STATUS_HEALTHY) is None
    for bad in (0, -1, True, 1.5):
        with pytest.raises(ValueError, match="max_retries"):
            Fallback(a, max_retries=bad)
    with pytest.raises(ValueError, match="at least one"):
        Fallback([])
    with pytest.raises(TypeError, match="Action objects"):
        Fallback([a, print])
    with pytest.raises(ValueError, match="trigger data"):
        Fallback(Action(print, args=(Topic("level", "Float32").msg.data,)))
    with pytest.raises(TypeError, match="on_giveup"):
        ComponentFallbacks(on_giveup="restart")
    with pytest.raises(ValueError, match="rate"):
        ComponentFallbacks(rate=0)
    with pytest.raises(TypeError, match="ComponentFallbacks"):
        Patient(fallbacks=Fallback(a))


async def test_the_exact_sequence_a_a_b_b_giveup_once_then_nothing_until_recovery(ros: Bridge) -> None:
    calls: list[str] = []
    a = scripted(calls, "a", [False, RuntimeError("boom")])  # a falsy result, an exception
    b = scripted(calls, "b", [None, 0])
    giveup = scripted(calls, "giveup", [False])
    patient = await started(Patient(ComponentFallbacks(on_any_fail=Fallback([a, b], max_retries=2),
                                                       on_giveup=giveup, rate=RATE)), ros)
    patient.health_status.set_fail_component()
    await until(lambda: patient.fallbacks_state.gave_up and settled(patient))
    assert calls == ["a", "a", "b", "b", "giveup"]
    assert attempts(patient) == [("on_any_fail", "a", 1, False), ("on_any_fail", "a", 2, False),
                                 ("on_any_fail", "b", 1, False), ("on_any_fail", "b", 2, False),
                                 ("on_giveup", "giveup", 1, False)]
    assert "boom" in patient.fallbacks_state.attempts[1].error
    assert patient.fallbacks_state.attempts[0].error is None
    assert patient.health_status.code == ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL  # not rewritten
    patient.health_status.set_fail_system(msg="worse")  # given up: a new failure runs nothing
    assert patient.fallbacks_state.running
    await until(lambda: settled(patient))
    assert calls == ["a", "a", "b", "b", "giveup"]
    await patient.detach()


@pytest.mark.parametrize("declare", [lambda a: Fallback(a, max_retries=3),
                                     lambda a: Fallback([a], max_retries=3), lambda a: a, lambda a: [a]],
                         ids=["single", "one-element list", "bare action", "bare list"])
async def test_a_single_action_and_a_one_element_list_behave_the_same(ros: Bridge, declare) -> None:
    calls: list[str] = []
    patient = await started(Patient(ComponentFallbacks(on_algorithm_fail=declare(scripted(calls, "a", [])),
                                                       rate=RATE)), ros)
    patient.health_status.set_fail_algorithm(["astar"])
    await until(lambda: patient.fallbacks_state.gave_up and settled(patient))
    expected = 3 if isinstance(declare(Action(print)), Fallback) else 1  # None: one attempt
    assert calls == ["a"] * expected
    assert [a[2] for a in attempts(patient)] == list(range(1, expected + 1))
    await patient.detach()


async def test_budgets_reset_and_giveup_clears_on_recovery(ros: Bridge) -> None:
    calls: list[str] = []
    a = scripted(calls, "a", [False, True] + [False] * 10)
    b = scripted(calls, "b", [False] * 10)
    giveup = scripted(calls, "giveup", [False] * 10)
    patient = await started(Patient(ComponentFallbacks(on_system_fail=Fallback([a, b], max_retries=2),
                                                       on_giveup=giveup, rate=RATE)), ros)
    patient.health_status.set_fail_system(topic_names=["/map"])
    await until(lambda: patient.health_status.is_healthy and settled(patient))  # a failed, then a recovered
    assert calls == ["a", "a"] and not patient.fallbacks_state.gave_up
    calls.clear()
    patient.health_status.set_fail_system(topic_names=["/map"])  # a's budget starts again: not b, b
    await until(lambda: patient.fallbacks_state.gave_up and settled(patient))
    assert calls == ["a", "a", "b", "b", "giveup"]
    patient.health_status.set_healthy()  # recovered by someone else: giveup cleared, budgets reset
    assert not patient.fallbacks_state.gave_up
    calls.clear()
    patient.health_status.set_fail_system(topic_names=["/odom"])
    await until(lambda: patient.fallbacks_state.gave_up and settled(patient))
    assert calls == ["a", "a", "b", "b", "giveup"]
    assert [a[2] for a in attempts(patient)[-5:]] == [1, 2, 1, 2, 1]
    await patient.detach()


@pytest.mark.parametrize("is_async", [False, True], ids=["sync", "async"])
async def test_a_truthy_result_sets_the_component_healthy(ros: Bridge, is_async: bool) -> None:
    threads: list[int] = []

    def heal() -> str:
        threads.append(threading.get_ident())
        return "healed"  # truthy, not True

    async def heal_async() -> str:
        return heal()

    action = Action(heal_async if is_async else heal, name="heal")
    patient = await started(Patient(ComponentFallbacks(on_any_fail=action, rate=RATE)), ros)
    manager = ros.create_node("manager")
    statuses = manager.subscribe("/patient/status", ComponentStatus, 10)
    async with asyncio.timeout(10):
        await anext(statuses)  # matched: the heartbeat arrives
        patient.health_status.set_failure("lost")
        await failure_then_healthy(statuses, ComponentStatus.STATUS_GENERAL_FAILURE)
    assert attempts(patient) == [("on_any_fail", "heal", 1, True)]
    on_loop = threads == [threading.get_ident()]
    assert on_loop == is_async  # sync fallbacks run in a worker thread
    await patient.detach()


async def test_which_fallback_runs_for_which_failure(ros: Bridge) -> None:
    calls: list[str] = []
    every = ComponentFallbacks(rate=RATE, **{slot: scripted(calls, slot, [True] * 10) for slot in
                                             ("on_any_fail", "on_component_fail", "on_algorithm_fail",
                                              "on_system_fail")})
    only_any = ComponentFallbacks(on_any_fail=scripted(calls, "any", [True] * 10), rate=RATE)
    only_component = ComponentFallbacks(on_component_fail=scripted(calls, "component", [True] * 10),
                                        rate=RATE)
    first = await started(Patient(every, name="every"), ros)
    second = await started(Patient(only_any, name="only_any"), ros)
    third = await started(Patient(only_component, name="only_component"), ros)

    async def fail(component: BaseComponent, setter: str) -> list[str]:
        calls.clear()
        getattr(component.health_status, setter)()
        await until(lambda: settled(component))
        return list(calls)

    assert await fail(first, "set_fail_algorithm") == ["on_algorithm_fail"]
    assert await fail(first, "set_fail_component") == ["on_component_fail"]
    assert await fail(first, "set_fail_system") == ["on_system_fail"]
    assert await fail(first, "set_failure") == ["on_any_fail"]  # general failure
    for setter in ("set_fail_algorithm", "set_fail_component", "set_fail_system", "set_failure"):
        assert await fail(second, setter) == ["any"]
    assert await fail(third, "set_fail_algorithm") == []  # no fallback for it: nothing runs, no giveup
    assert not third.health_status.is_healthy and not third.fallbacks_state.gave_up
    assert await fail(third, "set_fail_component") == ["component"]
    assert third.health_status.is_healthy
    for component in (first, second, third):
        await component.detach()


async def test_fallbacks_never_block_the_loop_and_never_overlap(ros: Bridge) -> None:
    running = threading.Event()
    release = threading.Event()
    concurrent = [0, 0]  # now, most

    def slow_heal() -> bool:  # a sync fallback that holds its worker thread until the loop lets it go
        concurrent[0] += 1
        concurrent[1] = max(concurrent)
        running.set()
        released = release.wait(10)
        concurrent[0] -= 1
        return released

    heal = Fallback(Action(slow_heal, name="slow_heal"), max_retries=5)
    patient = await started(Patient(ComponentFallbacks(on_any_fail=heal, rate=RATE)), ros)
    await anyio.to_thread.run_sync(patient.health_status.set_fail_component)  # reported from a thread
    await until(running.is_set)
    ticks = asyncio.Queue()
    timer = patient.node.timer(0.005, lambda: ticks.put_nowait(None))
    async with asyncio.timeout(10):
        for _ in range(3):  # the loop keeps ticking while the fallback runs
            await ticks.get()
    timer.cancel()
    patient.health_status.set_fail_algorithm(["astar"])  # new failures while an attempt runs: no second one
    await anyio.to_thread.run_sync(patient.health_status.set_fail_system)
    await asyncio.sleep(0)
    assert concurrent == [1, 1] and len(patient.fallbacks_state.attempts) == 0
    release.set()
    await until(lambda: patient.health_status.is_healthy and settled(patient))
    assert attempts(patient) == [("on_any_fail", "slow_heal", 1, True)] and concurrent == [0, 1]
    await patient.detach()


async def test_detach_stops_an_attempt_in_progress(ros: Bridge) -> None:
    entered = asyncio.Event()

    async def hang() -> bool:
        entered.set()
        await asyncio.Event().wait()
        return True

    patient = await started(Patient(ComponentFallbacks(on_any_fail=Action(hang), rate=RATE)), ros)
    patient.health_status.set_failure()
    async with asyncio.timeout(10):
        await entered.wait()
    assert patient.fallbacks_state.running
    await patient.detach()
    assert not patient.fallbacks_state.running and patient.fallbacks_state.attempts == ()


class Fragile(BaseComponent):
    """Its activation fails ``failures`` times (each failure is a component failure, from on_error);
    its fallback restarts it."""

    def __init__(self, failures: int, max_retries: int) -> None:
        super().__init__("fragile", config=EVENT_ONLY, fallbacks=ComponentFallbacks(
            on_component_fail=Fallback(Action(self.restart), max_retries=max_retries), rate=RATE))
        self.failures = failures

    def custom_on_activate(self) -> None:
        if self.failures > 0:
            self.failures -= 1
            raise RuntimeError("activation failed")


@pytest.mark.parametrize("failures, expected", [(2, [1, True]), (100, [2, False])],
                         ids=["recovers on the 2nd restart", "gives up after 2 restarts"])
async def test_a_restart_through_a_healthy_configure_is_judged_when_it_ends(ros: Bridge, failures: int,
                                                                            expected: list) -> None:
    fragile = Fragile(failures, max_retries=2)
    await fragile.attach(ros)
    assert not await fragile.start()  # on_error: a component failure, and the fallback restarts it
    await until(lambda: fragile.fallbacks_state.attempts and settled(fragile))
    restarts = [(a.action, a.recovered) for a in fragile.fallbacks_state.attempts]
    last, recovered = expected
    assert restarts == [("BaseComponent.restart", False)] * last + ([("BaseComponent.restart", True)]
                                                                    if recovered else [])
    assert fragile.fallbacks_state.gave_up is not recovered
    assert fragile.lifecycle_state == ("active" if recovered else "unconfigured")
    await fragile.detach()


async def test_a_system_action_fallback_runs_on_the_component_node(ros: Bridge) -> None:
    alarm = actions.publish_message(Topic("alarm", "Bool"), Bool(data=True))
    patient = await started(Patient(ComponentFallbacks(on_any_fail=alarm, rate=RATE)), ros)
    patient.health_status.set_failure()
    await until(lambda: patient.health_status.is_healthy)  # publish_message returns 1: truthy
    assert attempts(patient) == [("on_any_fail", "publish_message(alarm)", 1, True)]
    await patient.detach()


class Healer(BaseComponent):
    """Heals on the ``heal_on``-th call of its fallback; importable by a component process."""

    def __init__(self, name: str = "healer", heal_on: int = 3) -> None:
        super().__init__(name, config=EVENT_ONLY, fallbacks=ComponentFallbacks(
            on_any_fail=Fallback(Action(self.heal), max_retries=5), on_giveup=Action(self.restart),
            rate=RATE))
        self.heal_on = heal_on
        self.heals: list[int] = []

    @component_fallback
    def heal(self) -> bool:
        self.heals.append(len(self.heals) + 1)
        return len(self.heals) % self.heal_on == 0

    @component_action
    def break_it(self) -> None:  # sync: the failure is reported from a worker thread
        self.health_status.set_fail_component()

    @component_action
    def report(self) -> dict:
        state = self.fallbacks_state
        return {"heals": len(self.heals), "healthy": self.health_status.is_healthy, "gave_up": state.gave_up,
                "attempts": [[a.slot, a.action, a.number, a.recovered] for a in state.attempts]}


async def test_pickling_binds_the_fallbacks_to_the_new_instance(ros: Bridge) -> None:
    healer = Healer(heal_on=2)
    clone = pickle.loads(pickle.dumps(healer))
    assert clone is not healer
    assert clone.fallbacks.on_any_fail.actions[0].method.__self__ is clone
    assert clone.fallbacks.on_giveup.actions[0].method.__self__ is clone
    assert (clone.fallbacks.on_any_fail.max_retries, clone.fallbacks.rate) == (5, RATE)

    declared = ComponentFallbacks(rate=RATE)  # a constructor argument, filled in afterwards
    patient = Patient(declared)
    declared.on_any_fail = Action(patient.restart)
    twin = pickle.loads(pickle.dumps(patient))
    assert twin.fallbacks.on_any_fail.actions[0].method.__self__ is twin

    await started(clone, ros)
    clone.health_status.set_fail_component()
    await until(lambda: clone.health_status.is_healthy and settled(clone))
    assert clone.heals == [1, 2] and healer.heals == []
    await clone.detach()


@pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
async def test_the_component_runs_its_fallbacks_wherever_it_runs(multiprocessing: bool) -> None:
    healer = Healer("healer_mp", heal_on=3)
    launcher = Launcher()
    launcher.add_pkg([healer], multiprocessing=multiprocessing)
    async with launcher:
        statuses = launcher.monitor.node.subscribe("/healer_mp/status", ComponentStatus, 10)
        async with asyncio.timeout(20):
            await anext(statuses)  # matched
            await launcher.execute(Action(healer.break_it))
            await failure_then_healthy(statuses, ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL)
        report = await launcher.execute(Action(healer.report))
    assert report == {"heals": 3, "healthy": True, "gave_up": False, "attempts": [
        ["on_any_fail", "Healer.heal", 1, False], ["on_any_fail", "Healer.heal", 2, False],
        ["on_any_fail", "Healer.heal", 3, True]]}
    assert (len(healer.heals) == 0) is multiprocessing  # the child ran them, on its own instance
