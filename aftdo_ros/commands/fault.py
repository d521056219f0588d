"""``aftdo fault``: inject or clear a fault in a running graph (publishes on ``fault/command``).

Builds the JSON command of docs/internals.md, publishes it once on
``fault/command`` (in ``--ns``) from a short-lived rclpy node, waits for the
fault_injector_node's reply on ``fault/status`` and prints it. Equivalent to::

    ros2 topic pub --once fault/command std_msgs/msg/String \\
        "{data: '{\\"op\\": \\"add\\", \\"fault\\": {\\"kind\\": \\"loe\\", ...}}'}"

Exit code 0 when the injector accepted the command, 1 when it refused it
(the reason is printed), 2 when no injector answered within ``--timeout``.
"""
import json
import os
import sys
import time

from aftdo_ros import topics
from aftdo_ros.utils import check_domain_id, env_domain_id, injector_matched


def add_parser(subparsers) -> None:
    """Register ``aftdo fault``."""
    p = subparsers.add_parser(
        'fault', help='inject or clear a fault in a running node graph',
        description='Publish a JSON fault command on fault/command, wait for the reply on '
                    'fault/status and print it. The same JSON can be sent with '
                    '`ros2 topic pub --once fault/command std_msgs/msg/String`.')
    p.add_argument('--ns', default='', help='vehicle namespace (default: none)')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID)')
    p.add_argument('--timeout', type=float, default=10.0,
                   help='wall seconds to wait for the injector (default 10)')
    p.add_argument('--print-only', action='store_true',
                   help='print the JSON command and exit without publishing')
    sub = p.add_subparsers(dest='fault_kind', metavar='KIND')
    sub.required = True
    m = sub.add_parser('motor', help='loss of effectiveness of one motor (speed efficiency)')
    m.add_argument('--index', type=int, required=True, help='motor 1..4')
    m.add_argument('--efficiency', type=float, required=True,
                   help='speed efficiency 0..1 (0 = complete failure; thrust ~ efficiency^2)')
    m.add_argument('--ramp', type=float, default=None, help='ramp time, s (default: step)')
    s = sub.add_parser('sensor', help='step bias on one measured channel')
    s.add_argument('--channel', required=True,
                   help='x|y|z|vx|vy|vz|roll|pitch|yaw|p|q|r')
    s.add_argument('--bias', type=float, required=True, help='bias value (SI units of the '
                   'channel: m, m/s, rad, rad/s)')
    c = sub.add_parser('clear', help='remove a runtime or scheduled fault')
    g = c.add_mutually_exclusive_group(required=True)
    g.add_argument('--id', help='fault id to clear')
    g.add_argument('--all', action='store_true', help='clear every fault')
    for q in (m, s, c):
        q.add_argument('--at', type=float, default=None,
                       help='sim time (s) at which it takes effect (default: at once)')
    for q in (m, s):
        q.add_argument('--id', default=None, help='id to give the fault (for a later clear)')
        q.add_argument('--end', type=float, default=None, help='end time, s (default: none)')
    p.set_defaults(func=run)


def build_command(args) -> dict:
    """Return the JSON command (a dict) for the parsed arguments."""
    if args.fault_kind == 'clear':
        cmd = {'op': 'clear', 'id': 'all' if args.all else args.id}
    else:
        if args.fault_kind == 'motor':
            spec = {'kind': 'loe', 'motor': args.index, 'efficiency': args.efficiency}
            if args.ramp is not None:
                spec['ramp'] = args.ramp
        else:
            spec = {'kind': 'sensor_bias', 'channel': args.channel, 'value': args.bias}
        if args.end is not None:
            spec['end'] = args.end
        cmd = {'op': 'add', 'fault': spec}
        if args.id:
            cmd['id'] = args.id
    if args.at is not None:
        cmd['at'] = args.at
    return cmd


def send(text: str, namespace: str = '', timeout: float = 10.0):
    """Publish ``text`` on ``fault/command`` and return the matching ``fault/status`` dict.

    Returns None when no reply arrived within ``timeout`` wall seconds.
    """
    import rclpy   # rclpy and its messages: only a command that is sent pays them
    from rclpy.executors import SingleThreadedExecutor   # as above
    from rclpy.node import Node   # as above
    from std_msgs.msg import String   # as above

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node(f'aftdo_fault_cli_{os.getpid()}', namespace=namespace or '/', context=ctx)
    replies = []

    def on_status(msg):
        try:
            data = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(data, dict) and data.get('request') == text:
            replies.append(data)

    try:
        sub = node.create_subscription(String, topics.FAULT_STATUS.name, on_status,
                                       topics.qos_profile(topics.FAULT_STATUS))
        pub = node.create_publisher(String, topics.FAULT_COMMAND.name,
                                    topics.qos_profile(topics.FAULT_COMMAND))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + timeout
        # the injector itself matched both ways (not just the recorder's reader)
        while not injector_matched(node, pub, sub) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if not injector_matched(node, pub, sub):
            return None
        pub.publish(String(data=text))
        while not replies and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        return replies[0] if replies else None
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def run(args) -> int:
    """Send the command and print the injector's reply."""
    from aftdo_ros.core.faults.injector import check_command   # numba: paid by this verb only
    cmd = build_command(args)
    check_command(cmd)     # refused here, before waiting for an injector (ConfigError: 2)
    text = json.dumps(cmd, separators=(',', ':'))
    if args.print_only:
        print(text)
        return 0
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if args.domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(check_domain_id(args.domain_id, '--domain-id'))
    env_domain_id()
    reply = send(text, args.ns, args.timeout)
    if reply is None:
        print(f'aftdo fault: no fault_injector_node answered on fault/status within '
              f'{args.timeout:g} s (domain {os.environ.get("ROS_DOMAIN_ID", "0")}, '
              f'namespace {args.ns or "/"})', file=sys.stderr)
        return 2
    print(json.dumps(reply))
    return 0 if reply.get('ok') else 1
