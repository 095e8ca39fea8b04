"""Topics through the bridge: delivery on the loop, order, handlers, overflow, cross-process."""

import asyncio
import logging
import threading

import pytest
from std_msgs.msg import Float64

from aiosugar.ros import Bridge, UnknownTypeError
from tests._support.waiting import matched


async def test_iterator_gets_every_message_in_order(ros: Bridge) -> None:
    node = ros.create_node("subs")
    sub = node.subscribe("numbers", "std_msgs/msg/Float64", 100)
    pub = node.publisher("numbers", Float64, 100)
    await matched(pub)
    for i in range(50):
        pub.publish(Float64(data=float(i)))
    async with asyncio.timeout(10):
        got = [(await anext(sub)).data for _ in range(50)]
    assert got == [float(i) for i in range(50)]
    assert sub.topic == "/numbers"


async def test_sync_handler_runs_inline_on_the_loop_thread(ros: Bridge) -> None:
    node = ros.create_node("subs")
    threads: list[threading.Thread] = []
    done = asyncio.Event()

    def handler(msg: Float64) -> None:
        threads.append(threading.current_thread())
        if msg.data == 9.0:
            done.set()

    node.subscribe("inline", Float64, 100, handler=handler)
    pub = node.publisher("inline", Float64, 100)
    await matched(pub)
    for i in range(10):
        pub.publish(Float64(data=float(i)))
    await asyncio.wait_for(done.wait(), 10)
    assert set(threads) == {threading.main_thread()}


async def test_async_handler_is_awaited_in_order(ros: Bridge) -> None:
    node = ros.create_node("subs")
    seen: list[float] = []
    done = asyncio.Event()

    async def handler(msg: Float64) -> None:
        await asyncio.sleep(0.001 * (10 - msg.data))  # later messages finish faster if overlapped
        seen.append(msg.data)
        if len(seen) == 10:
            done.set()

    node.subscribe("ordered", Float64, 100, handler=handler)
    pub = node.publisher("ordered", Float64, 100)
    await matched(pub)
    for i in range(10):
        pub.publish(Float64(data=float(i)))
    await asyncio.wait_for(done.wait(), 10)
    assert seen == [float(i) for i in range(10)]


async def test_handler_exception_is_logged_and_delivery_continues(ros: Bridge, caplog) -> None:
    node = ros.create_node("subs")
    good: list[float] = []
    done = asyncio.Event()

    def handler(msg: Float64) -> None:
        if msg.data == 0.0:
            raise ValueError("bad message")
        good.append(msg.data)
        done.set()

    node.subscribe("faulty", Float64, 10, handler=handler)
    pub = node.publisher("faulty", Float64, 10)
    await matched(pub)
    with caplog.at_level(logging.ERROR, logger="aiosugar.ros"):
        pub.publish(Float64(data=0.0))
        pub.publish(Float64(data=1.0))
        await asyncio.wait_for(done.wait(), 10)
    assert good == [1.0]
    assert "handler of topic '/faulty' raised" in caplog.text
    assert "bad message" in caplog.text


async def test_full_buffer_drops_oldest_with_a_warning(ros: Bridge, caplog) -> None:
    node = ros.create_node("subs")
    sub = node.subscribe("burst", Float64, 100, buffer=5)
    pub = node.publisher("burst", Float64, 100)
    await matched(pub)
    with caplog.at_level(logging.WARNING, logger="aiosugar.ros"):
        for i in range(20):
            pub.publish(Float64(data=float(i)))
        async with asyncio.timeout(10):
            while sub.dropped < 15:  # the loop delivers while this task waits
                await asyncio.sleep(0.01)
    got = [(await anext(sub)).data for _ in range(5)]
    assert got == [15.0, 16.0, 17.0, 18.0, 19.0]
    assert "buffer full" in caplog.text


async def test_unknown_type_is_a_clear_error_and_the_bridge_keeps_running(ros: Bridge) -> None:
    node = ros.create_node("subs")
    with pytest.raises(UnknownTypeError, match="Flot64"):
        node.subscribe("x", "Flot64")
    sub = node.subscribe("after", Float64)
    pub = node.publisher("after", Float64)
    await matched(pub)
    pub.publish(Float64(data=2.0))
    assert (await asyncio.wait_for(anext(sub), 10)).data == 2.0


async def test_closed_iterator_ends(ros: Bridge) -> None:
    node = ros.create_node("subs")
    sub = node.subscribe("closing", Float64)
    reader = asyncio.create_task(anext(sub, None))
    await asyncio.sleep(0)
    sub.close()
    assert await asyncio.wait_for(reader, 5) is None


async def test_cross_process_messages_all_arrive_in_order(ros: Bridge, peer) -> None:
    node = ros.create_node("listener")
    sub = node.subscribe("/peer/numbers", Float64, 1000)
    talker = peer("talker.py", "/peer/numbers", "500")
    talker.wait_for_line("sent")
    async with asyncio.timeout(20):
        got = [(await anext(sub)).data for _ in range(500)]
    assert got == [float(i) for i in range(500)]
    assert sub.dropped == 0
