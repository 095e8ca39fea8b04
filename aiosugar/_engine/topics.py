"""Topics: the inputs of conditions, and how their blackboard keys are formed."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from aiosugar._core.checks import is_positive_finite
from aiosugar.ros.names import resolve_topic_name
from aiosugar.ros.qos import QoSProfile, is_qos, qos_from_dict, qos_to_dict, reliable
from aiosugar.ros.types import resolve_type, type_name

if TYPE_CHECKING:
    from aiosugar._engine.conditions import Condition, MsgPath, SilentFor


@dataclass(frozen=True, eq=False)
class Topic:
    """A ROS topic that events watch: name, message type, QoS and the TTL of its data.

    ``msg_type`` is a message class, ``"std_msgs/msg/Float32"``, or a short name (``"Float32"``,
    ``"Odometry"``, ``"ComponentStatus"``). ``qos_profile`` is an rclpy ``QoSProfile``, a history
    depth, or None (reliable, volatile, keep-last 10). ``data_timeout`` is how long (seconds, > 0) a
    message counts as valid for conditions; every condition leaf carries it.

    Names follow ROS resolution: ``"battery"`` is relative and resolves in the owner's namespace,
    ``"/battery"`` is absolute, ``"~/battery"`` is private to the owner node. The blackboard key of a
    topic is its fully resolved name (``key(namespace, node)``), which is also the name the owner
    subscribes to, so ``Topic("battery")`` and ``Topic("/robot/battery")`` share one entry in an
    owner whose namespace is ``/robot``.
    """

    name: str
    msg_type: Any
    qos_profile: Any = None
    data_timeout: float = 1.0
    ros_msg_type: type = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip("/~"):
            raise ValueError(f"a topic name must be a non-empty string, not {self.name!r}")
        if not is_positive_finite(self.data_timeout):
            raise ValueError(f"topic '{self.name}': data_timeout must be a positive number of seconds, "
                             f"not {self.data_timeout!r}")
        object.__setattr__(self, "ros_msg_type", resolve_type(self.msg_type, "msg"))
        object.__setattr__(self, "msg_type", type_name(self.ros_msg_type))
        object.__setattr__(self, "qos_profile", _as_qos(self.qos_profile))

    def __repr__(self) -> str:
        return f"Topic({self.name!r}, {self.msg_type!r}, data_timeout={self.data_timeout})"

    def key(self, namespace: str = "/", node: str = "aiosugar") -> str:
        """The blackboard key: the name resolved as an owner node ``node`` in ``namespace`` would."""
        return resolve_name(self.name, namespace, node)

    @property
    def msg(self) -> MsgPath:
        """Root of the condition builder: ``topic.msg.data > 3``, ``topic.msg.ranges[0] < 0.5``."""
        from aiosugar._engine.conditions import MsgPath

        return MsgPath(self, ())

    def silent_for(self, seconds: float) -> SilentFor:
        """A deadline trigger: ``Event(topic.silent_for(2.0))`` fires once when no message arrived for
        2 s (since the last one, or since the owner started watching if none came), and again after
        each later message is followed by as long a silence. See ``SilentFor``."""
        from aiosugar._engine.conditions import SilentFor

        return SilentFor(self, seconds)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Topic) and self._identity() == other._identity()

    def __hash__(self) -> int:
        return hash(self._identity())

    def _identity(self) -> tuple[Any, ...]:
        qos = tuple(qos_to_dict(self.qos_profile).items())
        return (self.name, self.msg_type, qos, float(self.data_timeout))

    def __and__(self, other: Topic | Condition) -> Condition:
        return self._presence() & other

    def __rand__(self, other: Condition) -> Condition:
        return other & self._presence()

    def __or__(self, other: Topic | Condition) -> Condition:
        return self._presence() | other

    def __ror__(self, other: Condition) -> Condition:
        return other | self._presence()

    def _presence(self) -> Condition:
        from aiosugar._engine.conditions import Leaf

        return Leaf(self, (), None, None)

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as its JSON form (rclpy's QoSProfile does not pickle): specs reach child processes."""
        return (Topic.from_dict, (self.to_dict(),))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "msg_type": self.msg_type, "qos": qos_to_dict(self.qos_profile),
                "data_timeout": float(self.data_timeout)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Topic:
        try:
            return cls(data["name"], data["msg_type"], qos_from_dict(data["qos"]), data["data_timeout"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"invalid topic JSON {data!r}: {exc}") from None


def resolve_name(name: str, namespace: str = "/", node: str = "aiosugar") -> str:
    """A topic name fully resolved (ROS rules) for node ``node`` in ``namespace`` (a relative
    namespace, such as ``robot2``, is taken from the root, as a node takes it)."""
    return resolve_topic_name(name, namespace, node)


def _as_qos(qos: Any) -> QoSProfile:
    if qos is None:
        return reliable(10)
    if is_qos(qos):
        return qos
    if isinstance(qos, int) and not isinstance(qos, bool) and qos > 0:
        return reliable(qos)
    raise TypeError(f"qos_profile must be an rclpy QoSProfile, a positive depth or None, not {qos!r}")
