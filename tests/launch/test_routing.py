"""Routing: every branch of the decision tree, multi-owner events, refusals, Sugarcoat's counts."""

import pytest
from std_msgs.msg import Float32

from aiosugar import Action, BaseComponent, Event, Topic, actions, component_action
from aiosugar._launch.routing import bridge_topic, route

STATUS = Topic("component_a/status", "ComponentStatus")
TEST_TOPIC = Topic("test_topic", "Float32")


class Worker(BaseComponent):
    @component_action
    def test_action(self) -> bool:
        return True

    @component_action
    def test_parsing_from_topic(self, topic_data: float) -> bool:
        return topic_data == 3.0


def recipe_method() -> None:
    """A recipe function: the Launcher runs it."""


@pytest.fixture
def worker() -> Worker:
    return Worker("component_a")


def test_topic_condition_branches(worker: Worker) -> None:
    event = Event(TEST_TOPIC.msg.data > 1.0)
    component = Action(worker.test_action)
    system = actions.publish_message(TEST_TOPIC, Float32(data=1.0))
    recipe, lifecycle, log = Action(recipe_method), actions.restart(worker), actions.log("hi")
    plan = route({event: [component, system, recipe, lifecycle, log]}, [worker])
    assert [r.actions for r in plan.components["component_a"]] == [(component,)]
    assert [r.actions for r in plan.monitor] == [(system,)]
    assert [r.actions for r in plan.launcher] == [(recipe, lifecycle, log)]
    assert plan.bridges == []


def test_callable_condition_branches(worker: Worker) -> None:
    event = Event(lambda: True)
    component, system = Action(worker.test_action), actions.publish_message(TEST_TOPIC, Float32())
    recipe, lifecycle = Action(recipe_method), actions.stop(worker)
    plan = route({event: [component, system, recipe, lifecycle]}, [worker])
    assert plan.components == {"component_a": []}
    (bridge,) = plan.bridges
    assert (bridge.component, bridge.actions) == ("component_a", (component,))
    assert bridge.topic == bridge_topic(event, "component_a") == f"/event_bridge/e_{event.id}_component_a"
    assert [r.actions for r in plan.monitor] == [(system,)]
    assert [r.actions for r in plan.launcher] == [(recipe, lifecycle)]


def test_a_component_s_own_lifecycle_methods_go_to_the_launcher(worker: Worker) -> None:
    event = Event(STATUS)
    own = [Action(worker.stop), Action(worker.restart), Action(worker.test_action)]
    plan = route({event: own}, [worker])
    launched = [a.name for r in plan.launcher for a in r.actions]
    assert launched == ["BaseComponent.stop", "BaseComponent.restart"]
    assert [a.name for r in plan.components["component_a"] for a in r.actions] == ["Worker.test_action"]


def test_an_event_with_three_owners_goes_to_each(worker: Worker) -> None:
    other = Worker("component_b")
    event = Event(STATUS)
    plan = route({event: [Action(worker.test_action), Action(other.test_action),
                          actions.publish_message(TEST_TOPIC, Float32()), Action(recipe_method)]},
                 [worker, other])
    owners = [name for name, routes in plan.components.items() if routes]
    assert owners == ["component_a", "component_b"] and len(plan.monitor) == len(plan.launcher) == 1
    assert {r.event for routes in plan.components.values() for r in routes} == {event}


def test_sugarcoat_actions_test_routing_counts(worker: Worker) -> None:
    first = Event(STATUS, handle_once=True)
    second = Event(TEST_TOPIC, handle_once=True)
    plan = route({
        first: [Action(recipe_method), Action(worker.test_action),
                actions.publish_message(TEST_TOPIC, Float32(data=3.0))],
        second: [actions.log("received"),
                 Action(worker.test_parsing_from_topic, args=(TEST_TOPIC.msg.data,))],
    }, [worker])
    assert len(plan.launcher) == 2
    assert sum(len(routes) for routes in plan.components.values()) == 2
    assert len(plan.monitor) == 1
    assert "component component_a" in plan.describe() and "monitor:" in plan.describe()


def test_refusals(worker: Worker) -> None:
    stranger = Worker("stranger")
    with pytest.raises(ValueError, match="component 'stranger', which is not in the recipe"):
        route({Event(STATUS): Action(stranger.test_action)}, [worker])
    with pytest.raises(ValueError, match="not in the recipe"):
        route({Event(STATUS): actions.start(stranger)}, [worker])
    with pytest.raises(ValueError, match="two components are named 'component_a'"):
        route({}, [worker, Worker("component_a")])
    with pytest.raises(TypeError, match="actions must be Action objects"):
        route({Event(STATUS): [recipe_method]}, [worker])
    with pytest.raises(TypeError, match="expected an Event"):
        route({"status": Action(recipe_method)}, [worker])
    with pytest.raises(TypeError, match="expected components"):
        route({}, ["component_a"])
    with pytest.raises(TypeError, match="expected a component"):
        actions.start("component_a")
