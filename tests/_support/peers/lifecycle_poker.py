"""Plain-rclpy peer: sends invalid, then valid, transition requests to lifecycle node NAME.

Prints one line per request (``<request> success=<bool>``), then ``state=<id>`` and ``done``.
"""

import sys

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from lifetime import until_interrupted

_TIMEOUT_S = 10.0


def call(node, client, request):
    if not client.wait_for_service(timeout_sec=_TIMEOUT_S):
        raise TimeoutError(f"{client.srv_name} not available")
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=_TIMEOUT_S)
    if future.result() is None:
        raise TimeoutError(f"{client.srv_name} did not answer")
    return future.result()


def main() -> None:
    name = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node("lifecycle_poker")
    change = node.create_client(ChangeState, f"/{name}/change_state")
    state = node.create_client(GetState, f"/{name}/get_state")
    print("ready", flush=True)
    with until_interrupted(node):
        for label, transition in (("id=99", Transition(id=99)), ("label=fly", Transition(label="fly")),
                                  ("id=activate", Transition(id=Transition.TRANSITION_ACTIVATE)),
                                  ("id=configure", Transition(id=Transition.TRANSITION_CONFIGURE))):
            response = call(node, change, ChangeState.Request(transition=transition))
            print(f"{label} success={response.success}", flush=True)
        print(f"state={call(node, state, GetState.Request()).current_state.id}", flush=True)
        print("done", flush=True)
        rclpy.spin(node)


if __name__ == "__main__":
    main()
