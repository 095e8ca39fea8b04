"""Services through the bridge: loop-side servers, awaited calls, deadlines, bad input."""

import asyncio
import logging
import threading

import pytest
from std_srvs.srv import SetBool, Trigger

from aiosugar.ros import Bridge, CallTimeoutError, ServiceUnavailableError, UnknownTypeError


async def test_async_handler_answers_on_the_loop(ros: Bridge) -> None:
    node = ros.create_node("srv")
    threads: list[threading.Thread] = []

    async def handler(request: SetBool.Request) -> SetBool.Response:
        threads.append(threading.current_thread())
        await asyncio.sleep(0.01)
        return SetBool.Response(success=request.data, message="async")

    node.serve(SetBool, "set", handler)
    client = node.client("std_srvs/srv/SetBool", "set")
    response = await node.call(client, SetBool.Request(data=True), timeout=10)
    assert (response.success, response.message) == (True, "async")
    assert threads == [threading.main_thread()]


async def test_sync_handler_and_concurrent_calls(ros: Bridge) -> None:
    node = ros.create_node("srv")
    node.serve(SetBool, "echo", lambda req: SetBool.Response(success=req.data, message=str(req.data)))
    client = node.client(SetBool, "echo")
    # 10 in flight: the default service QoS keeps 10 requests (more are dropped by DDS, as in rclpy)
    responses = await asyncio.gather(
        *(node.call(client, SetBool.Request(data=i % 2 == 0), timeout=10) for i in range(10)))
    assert [r.success for r in responses] == [i % 2 == 0 for i in range(10)]


async def test_handler_exception_is_logged_and_answered(ros: Bridge, caplog) -> None:
    node = ros.create_node("srv")

    def handler(_request: Trigger.Request) -> Trigger.Response:
        raise RuntimeError("handler bug")

    node.serve(Trigger, "broken", handler)
    client = node.client(Trigger, "broken")
    with caplog.at_level(logging.ERROR, logger="aiosugar.ros"):
        response = await node.call(client, Trigger.Request(), timeout=10)
    assert response.success is False
    assert "handler of service 'broken' raised" in caplog.text and "handler bug" in caplog.text


async def test_wrong_response_type_is_logged(ros: Bridge, caplog) -> None:
    node = ros.create_node("srv")
    node.serve(Trigger, "wrong", lambda _req: "not a response")
    with caplog.at_level(logging.ERROR, logger="aiosugar.ros"):
        response = await node.call(node.client(Trigger, "wrong"), Trigger.Request(), timeout=10)
    assert response.success is False
    assert "not a Trigger_Response" in caplog.text


async def test_unknown_service_fails_at_the_deadline(ros: Bridge) -> None:
    node = ros.create_node("srv")
    with pytest.raises(ServiceUnavailableError, match="service 'no_such_service' is not available"):
        await node.call(node.client(Trigger, "no_such_service"), Trigger.Request(), timeout=0.3)


async def test_bad_request_and_bad_type(ros: Bridge) -> None:
    node = ros.create_node("srv")
    with pytest.raises(TypeError, match="takes a Trigger_Request"):
        await node.call(node.client(Trigger, "x"), SetBool.Request(), timeout=1)
    with pytest.raises(UnknownTypeError):
        node.client("std_srvs/srv/Nope", "x")


async def test_cross_process_call(ros: Bridge, servers) -> None:
    node = ros.create_node("caller")
    response = await node.call(node.client(Trigger, "/peer/trigger"), Trigger.Request(), timeout=10)
    assert (response.success, response.message) == (True, "peer")


async def test_timeout_then_the_bridge_keeps_working(ros: Bridge, servers) -> None:
    node = ros.create_node("caller")
    slow = node.client(Trigger, "/peer/slow")
    await node.call(node.client(Trigger, "/peer/trigger"), Trigger.Request(), timeout=10)  # discovery done
    with pytest.raises(CallTimeoutError, match=r"'/peer/slow' did not answer within 0\.5 s"):
        await node.call(slow, Trigger.Request(), timeout=0.5)
    response = await node.call(node.client(Trigger, "/peer/trigger"), Trigger.Request(), timeout=10)
    assert response.success
