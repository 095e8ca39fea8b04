"""The bridge's graph queries (``RosNode.topic_names_and_types``, ``service_names_and_types``,
``publishers_of``, ``subscribers_of``) on real nodes of this process, and the subscription
profile ``qos.matching`` picks for the publishers they show."""

from __future__ import annotations

from std_msgs.msg import Int32
from std_srvs.srv import Trigger

from aiosugar.ros import qos
from aiosugar.ros.abc import Endpoint
from aiosugar.ros.graph import wait_for_graph


async def test_topics_services_and_endpoints_as_the_graph_shows_them(ros) -> None:
    talker = ros.create_node("graph_talker", "graph")
    listener = ros.create_node("graph_listener")
    best_effort = qos.reliable(5)
    best_effort.reliability = qos.ReliabilityPolicy.BEST_EFFORT
    talker.publisher("chatter", Int32, best_effort)
    listener.subscribe("/graph/chatter", Int32, 10, handler=lambda msg: None)
    talker.serve(Trigger, "~/poke", lambda request: Trigger.Response(success=True))

    def shown() -> bool:
        topic = "/graph/chatter"
        return (bool(listener.publishers_of(topic)) and bool(listener.subscribers_of(topic))
                and any(name == "/graph/graph_talker/poke" for name, _ in
                        listener.service_names_and_types("/graph/graph_talker")))

    await wait_for_graph(shown, 10.0, "the talker's endpoints")
    assert ("/graph/chatter", ["std_msgs/msg/Int32"]) in listener.topic_names_and_types()
    assert listener.publishers_of("/graph/chatter") == [
        Endpoint(node="/graph/graph_talker", type="std_msgs/msg/Int32", reliable=False,
                 transient_local=False)]
    (subscriber,) = listener.subscribers_of("/graph/chatter")
    assert subscriber.node == "/graph_listener" and subscriber.reliable
    services = dict(listener.service_names_and_types("/graph/graph_talker"))
    assert services["/graph/graph_talker/poke"] == ["std_srvs/srv/Trigger"]
    assert "/graph/graph_talker/list_parameters" in services
    assert "/graph/graph_talker/poke" in dict(listener.service_names_and_types())
    assert listener.service_names_and_types("/graph/nobody") == []
    assert listener.publishers_of("/graph/nothing") == [] == listener.subscribers_of("/graph/nothing")


async def test_published_messages_are_acknowledged_by_a_matched_subscription(ros) -> None:
    talker, listener = ros.create_node("ack_talker"), ros.create_node("ack_listener")
    received: list[int] = []
    publisher = talker.publisher("/acked", Int32, 10)
    listener.subscribe("/acked", Int32, 10, handler=lambda msg: received.append(msg.data))
    await wait_for_graph(lambda: publisher.get_subscription_count() == 1, 10.0, "the subscription")
    for data in range(3):
        publisher.publish(Int32(data=data))
    assert await talker.acknowledged(publisher, 5.0) is True
    await wait_for_graph(lambda: len(received) == 3, 5.0, "the messages")
    lossy = qos.reliable(1)
    lossy.reliability = qos.ReliabilityPolicy.BEST_EFFORT
    assert await talker.acknowledged(talker.publisher("/lossy", Int32, lossy), 0.0) is True


def test_the_matching_profile_hears_every_publisher() -> None:
    reliable = Endpoint("/a", "std_msgs/msg/Int32", reliable=True, transient_local=True)
    lossy = Endpoint("/b", "std_msgs/msg/Int32", reliable=False, transient_local=False)
    assert qos.matching([reliable]).reliability == qos.ReliabilityPolicy.RELIABLE
    assert qos.matching([reliable]).durability == qos.DurabilityPolicy.TRANSIENT_LOCAL
    both = qos.matching([reliable, lossy], depth=3)
    assert both.reliability == qos.ReliabilityPolicy.BEST_EFFORT
    assert both.durability == qos.DurabilityPolicy.VOLATILE and both.depth == 3
    assert qos.matching([]).durability == qos.DurabilityPolicy.VOLATILE
