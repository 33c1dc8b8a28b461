"""In-process delivery between composed nodes (what rclcpp's intra-process communication does).

Every exo_teleop node derives from `TopicNode`. Run alone, it is a plain rclpy node. Composed
under an active `IntraProcess` hub (`nodes/compose.py --topology loop`):

- `publish(msg)` first hands `msg` to every composed subscription of that topic, in the
  publishing thread, depth-first, in the order the subscriptions were made (composition
  order), before it returns. Then, with a broadcaster (nodes/broadcast.py: the real-time loop
  starts one), it hands the message's CDR bytes to it for the subscribers outside the process
  and never publishes to DDS itself (its topics have no DDS writer in this process); without
  one, it publishes on DDS only while something outside is matched (nothing is serialized
  for nobody).
- A composed subscription on a topic that a composed node publishes takes that topic from
  inside only (no DDS reader, so a message never arrives twice, and nothing on the network
  can inject into the loop's own topics); a topic that no composed node publishes (an outside
  robot, /clock from outside, a test probe) is subscribed on DDS as usual.
- A raw subscription (the recorder) gets the serialized bytes, serialized once per publish
  (bag/cdr.py for the hot types: a third of rclpy's cost).
- A subscription made with `from_dds=True` takes its topic from DDS only, from every publisher
  in this process and outside it, never by hand-off: for a topic that many processes publish
  (/diagnostics: the mock's, the teleop link's), which the recorder must not lose.

Delivered messages are shared, not copied: subscribers must not modify what they receive (no
node here does). An exception in one subscriber is logged and counted; the publisher and the
other subscribers carry on.
"""

import inspect
import time

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message

from ..bag import cdr

_HUB = None  # the active hub of this process, or None (every node runs alone)


def active_hub():
    """The hub composed nodes register with, or None."""
    return _HUB


def _takes_one(callback) -> bool:
    """Whether callback(msg) binds (else it wants (msg, message_info)), as rclpy decides."""
    try:
        inspect.signature(callback).bind(object())
        return True
    except TypeError:
        return False


class LocalSubscription:
    """One composed subscription: its node, callback, whether it wants bytes."""

    def __init__(self, node, topic: str, msg_type, callback, raw: bool, args: tuple,
                 kwargs: dict, from_dds: bool = False):
        self.node, self.topic, self.msg_type = node, topic, msg_type
        self.callback, self.raw, self.from_dds = callback, raw, from_dds
        self.args, self.kwargs = args, kwargs  # for a DDS subscription, made if needed
        self.dds = None  # the rclpy Subscription when the topic is taken from DDS
        self.active = True
        self.errors = 0
        self._call = callback if _takes_one(callback) else (lambda msg: callback(msg, {}))

    def destroy(self) -> None:
        """Stop delivering (and destroy the DDS subscription if there is one)."""
        self.active = False
        if self.dds is not None:
            Node.destroy_subscription(self.node, self.dds)
            self.dds = None


def _serialize(msg) -> bytes:
    return cdr.serialize(msg, serialize_message)


class Unwired:
    """The stand-in for a composed publisher's DDS writer while a broadcaster carries its
    topic outside: what a publisher tells about itself, and nobody matched."""

    def __init__(self, msg_type, topic_name: str, qos_profile):
        self.msg_type, self.topic_name, self.qos_profile = msg_type, topic_name, qos_profile

    def get_subscription_count(self) -> int:
        return 0

    def publish(self, msg) -> None:
        raise RuntimeError(f'{self.topic_name}: a composed topic goes out through the '
                           'broadcaster, not from this process')


class IntraPublisher:
    """A publisher that delivers in-process first (see the module docstring)."""

    def __init__(self, hub, publisher, topic: str, node_name: str = ''):
        self._hub = hub
        self._publisher = publisher
        self.topic, self.node_name = topic, node_name
        self.msg_type, self.qos_profile = publisher.msg_type, publisher.qos_profile
        self._local = hub.subscribers_of(topic)  # the hub's list: later subscribers show up
        self.published = 0
        self.serialized = 0  # messages that went over DDS

    def publish(self, msg) -> None:
        """Deliver to every composed subscriber, then to DDS if anyone outside listens.
        Counted once delivered: a message that ROS's shutdown cut off mid-delivery is not.
        `msg` may be its CDR bytes already (as rclpy's publish takes them): a subscriber that
        wants the message gets it deserialized once."""
        data = None
        if isinstance(msg, bytes):
            data, msg = msg, None
        for sub in self._local:
            if not sub.active or sub.from_dds:
                continue
            try:
                if sub.raw:
                    if data is None:
                        data = cdr.serialize(msg, serialize_message)
                    sub.callback(data)
                else:
                    if msg is None:
                        msg = deserialize_message(data, self.msg_type)
                    sub._call(msg)
            except Exception as err:  # noqa: BLE001 - one subscriber must not stop the cycle
                if not sub.node.context.ok():
                    raise  # ROS is shutting down: the publisher's caller ends quietly
                sub.errors += 1
                self._hub.errors += 1
                sub.node.get_logger().error(f'{self.topic} callback raised {err!r}',
                                            throttle_duration_sec=1.0)
        self.published += 1
        broadcaster = self._hub.broadcaster
        if broadcaster is not None:
            broadcaster.offer(self, msg, data, _serialize)
        elif self._publisher.get_subscription_count() > 0:
            self._publisher.publish(data if msg is None else msg)
            self.serialized += 1

    def dds_subscription_count(self) -> int:
        """Subscriptions matched on DDS (outside this process)."""
        return self._publisher.get_subscription_count()

    def get_subscription_count(self) -> int:
        """Subscriptions matched on DDS plus the composed ones."""
        return self.dds_subscription_count() + sum(
            s.active and not s.from_dds for s in self._local)

    def __getattr__(self, name):
        return getattr(self._publisher, name)


class IntraProcess:
    """The process-wide table of composed publishers and subscriptions (one per process)."""

    def __init__(self):
        self._subscribers = {}  # topic -> [LocalSubscription] in creation order
        self._publishers = {}  # topic -> [IntraPublisher]
        self._pending = []  # subscriptions made before finalize()
        self.finalized = False
        self.errors = 0
        self.loop = None  # the RealTimeLoop that owns the devices, if any
        self.broadcaster = None  # nodes/broadcast.Broadcaster: the topics' way outside, if any
        self.clock_ns = None  # lockstep: the simulated time the loop last put on /clock [ns]

    def __enter__(self):
        global _HUB
        if _HUB is not None:
            raise RuntimeError('an IntraProcess hub is already active in this process')
        _HUB = self
        return self

    def __exit__(self, *exc):
        global _HUB
        _HUB = None

    def subscribers_of(self, topic: str) -> list:
        return self._subscribers.setdefault(topic, [])

    def publishers_of(self, topic: str) -> list:
        return self._publishers.get(topic, [])

    def add_publisher(self, node, publisher) -> IntraPublisher:
        wrapped = IntraPublisher(self, publisher, publisher.topic_name, node.get_name())
        self._publishers.setdefault(wrapped.topic, []).append(wrapped)
        if self.broadcaster is not None:  # its DDS publisher made now, as a node's would be
            self.broadcaster.announce(wrapped)
        return wrapped

    def edges(self) -> list[tuple[str, str, str]]:
        """(consumer node, topic, producer node) of every composed hand-off."""
        out = []
        for topic, subs in self._subscribers.items():
            for sub in subs:
                if not sub.active or sub.from_dds:
                    continue
                out += [(sub.node.get_name(), topic, pub.node_name)
                        for pub in self._publishers.get(topic, [])]
        return out

    def composed_topics(self) -> dict:
        """{topic: [IntraPublisher]} of every composed publisher."""
        return {topic: list(pubs) for topic, pubs in self._publishers.items()}

    def add_subscription(self, sub: LocalSubscription) -> None:
        self.subscribers_of(sub.topic).append(sub)
        if self.finalized:
            self._connect(sub)
        else:
            self._pending.append(sub)

    def finalize(self) -> None:
        """Every node is built: topics nobody composed publishes are subscribed on DDS."""
        self.finalized = True
        for sub in self._pending:
            self._connect(sub)
        self._pending.clear()

    def _connect(self, sub: LocalSubscription) -> None:
        if (sub.topic in self._publishers and not sub.from_dds) or not sub.active:
            return
        sub.dds = Node.create_subscription(sub.node, sub.msg_type, sub.topic, sub.callback,
                                           *sub.args, raw=sub.raw, **sub.kwargs)

    def dds_topics(self) -> list[str]:
        """Topics the composed nodes take from DDS."""
        return sorted({s.topic for subs in self._subscribers.values() for s in subs
                       if s.dds is not None})

    def counts(self) -> dict:
        """{topic: (published, serialized)} over every composed publisher."""
        return {topic: (sum(p.published for p in pubs), sum(p.serialized for p in pubs))
                for topic, pubs in self._publishers.items()}


class TopicNode(Node):
    """rclpy Node whose topics go through the process's hub when one is active."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # use_sim_time as last set (rclpy's TimeSource switches the clock to /clock on it):
        # a bool to read, where ROSClock.ros_time_is_active takes a lock and a call into C
        # each time (~3 us, and a node asks about 25 times per loop cycle)
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self.add_post_set_parameters_callback(self._note_sim_time)

    def _note_sim_time(self, params) -> None:
        for param in params:
            if param.name == 'use_sim_time':
                self._sim_time = bool(param.value)

    def now_s(self) -> float:
        """The node's clock [s] (now_ns)."""
        return self.now_ns() * 1e-9

    def now_ns(self) -> int:
        """The node's clock [ns]: /clock with use_sim_time, else the system time (what the
        node's ROS clock then returns, at a tenth of the cost of Clock.now())."""
        if self._sim_time:
            hub = _HUB
            if hub is not None and hub.clock_ns is not None:
                return hub.clock_ns  # lockstep: the /clock just handed to every node's clock
            return self.get_clock().now().nanoseconds
        return time.time_ns()

    def stamp_now(self) -> TimeMsg:
        """now_ns as a header stamp (what get_clock().now().to_msg() gives, cheaper)."""
        sec, nanosec = divmod(self.now_ns(), 1_000_000_000)
        return TimeMsg(sec=sec, nanosec=nanosec)

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        hub = active_hub()
        if hub is not None and hub.broadcaster is not None:
            qos = qos_profile if isinstance(qos_profile, QoSProfile) else \
                QoSProfile(depth=int(qos_profile))
            return hub.add_publisher(self, Unwired(msg_type, self.resolve_topic_name(topic),
                                                   qos))
        publisher = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        return publisher if hub is None else hub.add_publisher(self, publisher)

    def create_subscription(self, msg_type, topic, callback, qos_profile, *, raw=False,
                            from_dds=False, **kwargs):
        """rclpy's create_subscription; composed, `from_dds` takes the topic from DDS only
        (the module docstring)."""
        hub = active_hub()
        if hub is None:
            return super().create_subscription(msg_type, topic, callback, qos_profile,
                                               raw=raw, **kwargs)
        sub = LocalSubscription(self, self.resolve_topic_name(topic), msg_type, callback, raw,
                                (qos_profile,), kwargs, from_dds=from_dds)
        hub.add_subscription(sub)
        return sub

    def destroy_subscription(self, subscription) -> bool:
        if isinstance(subscription, LocalSubscription):
            subscription.destroy()
            return True
        return super().destroy_subscription(subscription)

    def destroy_publisher(self, publisher) -> bool:
        if isinstance(publisher, IntraPublisher):
            publisher = publisher._publisher
        if isinstance(publisher, Unwired):
            return True
        return super().destroy_publisher(publisher)
