"""``aftdo goto X Y Z``: send a position goal to a running graph (publishes ``control/goal``).

Publishes one ``geometry_msgs/PoseStamped`` (frame ``odom``, ENU, m; yaw
``--yaw`` deg about +z; stamp 0 = the next position tick, or ``--at`` s of
sim time) from a short-lived rclpy node once position_node's subscription is
matched (and the recorder's, when the run records), waits for its reply on
``control/goal_status`` and for every subscriber's acknowledgement (so the
bag has the goal too) and prints the reply (JSON).
Equivalent to::

    ros2 topic pub --once control/goal geometry_msgs/msg/PoseStamped \\
        "{header: {frame_id: odom}, pose: {position: {x: 1.0, y: 0.0, z: 5.0}}}"

The graph is found by ``--run DIR`` (the folder of a running ``aftdo run``:
its ``launch.json`` gives the domain and namespace), or ``--domain-id`` /
``$ROS_DOMAIN_ID`` and ``--namespace``. Exit code 0 when the goal was
accepted, 1 when it was refused (the reason is printed), 2 on bad input or
when no position_node answered within ``--timeout``.
"""
import json
import math
import os
from pathlib import Path
import sys
import time

from aftdo_ros import topics
from aftdo_ros.commands.target import (add_target_args, normalise_namespace, read_run_info,
                                       resolve_target)
from aftdo_ros.utils import CommandError, check_domain_id


def add_parser(subparsers) -> None:
    """Register ``aftdo goto``."""
    p = subparsers.add_parser(
        'goto', help='send a position goal (control/goal) to a running node graph',
        description='Publish a goal on control/goal (odom, ENU, m), wait for position_node\'s '
                    'reply on control/goal_status and print it.')
    p.add_argument('x', type=float, help='x, m (odom, east)')
    p.add_argument('y', type=float, help='y, m (odom, north)')
    p.add_argument('z', type=float, help='z, m (odom, up)')
    p.add_argument('--yaw', type=float, default=0.0, help='yaw, deg about +z (default 0)')
    p.add_argument('--at', type=float, default=None,
                   help='sim time (s) from which the goal is the reference (default: at once)')
    add_target_args(p)
    p.add_argument('--timeout', type=float, default=10.0,
                   help='wall seconds to wait for position_node (default 10)')
    p.set_defaults(func=run)


def run_target(folder: 'str | Path'):
    """Return ``(domain_id, namespace)`` of the run in ``folder``; refused when it has ended."""
    info = read_run_info(folder)
    if info.get('state') == 'finished':
        raise CommandError(f'--run: the run in {folder} has ended')
    return (check_domain_id(info['domain_id'], f'--run: domain_id of {folder}'),
            normalise_namespace(info.get('namespace')))


#: longest wait for the recorder's subscription to the goal topic, wall s (the recorder
#: subscribes to the user topics at its start: nodes/recorder_node.py)
RECORDER_WAIT_S = 3.0
#: the node name of a discovered endpoint whose node is not known yet (rmw's graph cache:
#: the endpoints are discovered before the participant's node names arrive)
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


def goal_matched(node, pub, recorder: bool = False) -> bool:
    """True once position_node's subscription of ``control/goal`` is matched (and, with
    ``recorder``, the recorder's, which it makes once it discovered this publisher:
    a goal sent before would be missing from the bag). Every subscription discovered
    must be matched; the recorder's may not be named yet (:data:`UNKNOWN_NODE`)."""
    infos = node.get_subscriptions_info_by_topic(
        node.resolve_topic_name(topics.CONTROL_GOAL.name))
    names = [i.node_name for i in infos]
    if 'position_node' not in names or pub.get_subscription_count() < len(infos):
        return False
    return not recorder or 'recorder_node' in names or UNKNOWN_NODE in names


def recorder_running(node) -> bool:
    """True when the graph in the node's namespace has a recorder_node (or a subscription
    of ``control/goal`` whose node is not named yet: the names come last)."""
    ns = node.get_namespace()
    if any(name == 'recorder_node' and space == ns
           for name, space in node.get_node_names_and_namespaces()):
        return True
    infos = node.get_subscriptions_info_by_topic(
        node.resolve_topic_name(topics.CONTROL_GOAL.name))
    return any(i.node_name == UNKNOWN_NODE for i in infos)


def send(position, yaw_rad: float, at_s, namespace: str, timeout: float,
         recorder: 'bool | None' = None):
    """Publish the goal; return position_node's reply (dict) or None after ``timeout``.

    ``at_s`` (sim s) or None (at once: stamp 0). With a time, the stamp is
    ``run/info``'s ``stamp_epoch_ns`` + ``at_s`` (the epoch is 0 in lockstep).
    ``recorder``: the run records (its ``launch.json``), so the goal waits for the
    recorder's subscription; None: when the graph shows one (:func:`recorder_running`).
    """
    import rclpy   # rclpy and the messages: only a goal that is sent pays them
    from rclpy import duration, executors, node as rclpy_node   # as above
    from geometry_msgs.msg import PoseStamped   # as above
    from std_msgs.msg import String   # as above
    from aftdo_ros import messages as m   # as above
    msg = PoseStamped()
    msg.header.frame_id = topics.FRAME_WORLD
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position
    msg.pose.orientation.z = math.sin(0.5 * yaw_rad)
    msg.pose.orientation.w = math.cos(0.5 * yaw_rad)
    want = [msg.pose.position.x, msg.pose.position.y, msg.pose.position.z]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy_node.Node(f'aftdo_goto_cli_{os.getpid()}', namespace=namespace or '/',
                           context=ctx)
    replies, infos = [], []
    stamp = [0]

    def on_info(info):
        try:
            infos.append(json.loads(info.data))
        except ValueError:
            pass

    def on_status(reply):
        try:
            data = json.loads(reply.data)
        except ValueError:
            return
        req = data.get('request') if isinstance(data, dict) else None
        if data.get('source') == 'goal' and isinstance(req, dict) \
                and req.get('position') == want and req.get('stamp_ns') == stamp[0]:
            replies.append(data)

    try:
        node.create_subscription(String, topics.CONTROL_GOAL_STATUS.name, on_status,
                                 topics.qos_profile(topics.CONTROL_GOAL_STATUS))
        pub = node.create_publisher(PoseStamped, topics.CONTROL_GOAL.name,
                                    topics.qos_profile(topics.CONTROL_GOAL))
        ex = executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + timeout
        if at_s is not None:
            node.create_subscription(String, topics.RUN_INFO.name, on_info,
                                     topics.qos_profile(topics.RUN_INFO))
            while not infos and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            if not infos:
                return None
            stamp[0] = int(infos[0].get('stamp_epoch_ns') or 0) + int(round(at_s * 1e9))
            msg.header.stamp = m.to_time(stamp[0])
        while not goal_matched(node, pub) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if not goal_matched(node, pub):
            return None
        # the run records: wait (at most RECORDER_WAIT_S more) for the recorder to match
        # (the graph's node names lag behind its endpoints: a run folder says it for sure)
        if recorder if recorder is not None else recorder_running(node):
            rec_deadline = min(deadline, time.monotonic() + RECORDER_WAIT_S)
            while not goal_matched(node, pub, recorder=True) and \
                    time.monotonic() < rec_deadline:
                ex.spin_once(timeout_sec=0.05)
        # the reply comes back on our subscription: wait until position_node matched it too
        while node.count_publishers(topics.CONTROL_GOAL_STATUS.name) < 1 and \
                time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        pub.publish(msg)
        while not replies and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        # reliable delivery needs this writer alive until every reader (the recorder) has it
        left = max(0.5, min(3.0, deadline - time.monotonic()))
        pub.wait_for_all_acked(duration.Duration(seconds=left))
        return replies[0] if replies else None
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def run(args) -> int:
    """Send the goal and print position_node's reply."""
    for name in ('x', 'y', 'z', 'yaw'):
        if not math.isfinite(getattr(args, name)):
            raise CommandError(f'{name}: {getattr(args, name)} is not a finite number')
    if args.at is not None and not (math.isfinite(args.at) and args.at >= 0.0):
        raise CommandError(f'--at: {args.at} must be a sim time >= 0 s')
    if args.run is not None:
        if args.domain_id is not None or args.namespace is not None:
            raise CommandError('--run takes the domain id and namespace from the run folder: '
                               'give --run or --domain-id/--namespace, not both')
        domain, namespace = run_target(args.run)
    else:
        domain, namespace = resolve_target(args)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    records = read_run_info(args.run).get('record') if args.run is not None else None
    reply = send((args.x, args.y, args.z), math.radians(args.yaw), args.at, namespace,
                 args.timeout, recorder=None if records is None else bool(records))
    if reply is None:
        print(f'aftdo goto: no position_node answered on control/goal_status within '
              f'{args.timeout:g} s (domain {os.environ.get("ROS_DOMAIN_ID", "0")}, '
              f'namespace {namespace or "/"})', file=sys.stderr)
        return 2
    print(json.dumps(reply))
    if not reply.get('ok'):
        print(f'aftdo goto: refused: {reply.get("message")}', file=sys.stderr)
    return 0 if reply.get('ok') else 1
