"""Nodes built in the test process (no spinning): one rclpy context a module, outputs captured.

Shared by test_nodes.py and test_node_parameters.py (``from node_util import
NODE_CLASSES, make_node``); their rclpy context is conftest.py's ``ctx`` fixture.
"""
from rclpy.parameter import Parameter

from aftdo_ros.nodes.attitude_node import AttitudeNode
from aftdo_ros.nodes.estimator_node import EstimatorNode
from aftdo_ros.nodes.fault_injector_node import FaultInjectorNode
from aftdo_ros.nodes.observer_node import ObserverNode
from aftdo_ros.nodes.position_node import PositionNode
from aftdo_ros.nodes.sim_node import SimNode

#: The graph's node classes that take the common parameters (the recorder does not).
NODE_CLASSES = [SimNode, FaultInjectorNode, EstimatorNode, ObserverNode, PositionNode,
                AttitudeNode]


def make_node(cls, ctx, defaults=None, **params):
    """Build node ``cls`` with parameter overrides ``defaults`` + ``params``.

    Returns ``(node, sent)``; ``node.publish`` is replaced by a capture that
    appends ``(topic name, message)`` to ``sent``. A message published
    serialized (the nodes' ``*_cdr`` builders) is deserialized into the
    topic's message type first, so the capture holds what a subscriber takes.
    """
    values = dict(defaults or {})
    values.update(params)
    node = cls(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                 for k, v in values.items()])
    sent = []

    def capture(topic, msg, t_ns=None):
        if isinstance(msg, bytes):
            from rclpy.serialization import deserialize_message
            from aftdo_ros.topics import message_class
            msg = deserialize_message(msg, message_class(topic))
        sent.append((topic.name, msg))
    node.publish = capture
    return node, sent
