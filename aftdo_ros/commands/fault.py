"""``aftdo fault``: inject or clear a fault in a running graph (publishes on ``fault/command``).

Builds the JSON command of docs/internals.md, publishes it once on
``fault/command`` from a short-lived rclpy node, waits for the
fault_injector_node's reply on ``fault/status`` and prints it as one line of
JSON. The graph is named by ``--run DIR`` (domain id and namespace from the
run folder, :mod:`aftdo_ros.commands.target`) or by ``--domain-id`` and
``--namespace``. Equivalent to::

    ros2 topic pub --once fault/command std_msgs/msg/String \\
        "{data: '{\\"op\\": \\"add\\", \\"fault\\": {\\"kind\\": \\"loe\\", ...}}'}"

Exit codes (:mod:`aftdo_ros.commands.status`): 0 the injector accepted the
command, 1 it refused it (the reply says why) or no injector answered within
``--timeout`` (a timeout, like ``aftdo run --timeout``), 2 bad input (the
command is checked before anything is sent).
"""
import json
import os
import sys
import time

from aftdo_ros import topics
from aftdo_ros.commands.output import add_json_flag
from aftdo_ros.commands.status import CODES, EXIT_FAILED, EXIT_OK
from aftdo_ros.commands.target import add_target_args, resolve_target
from aftdo_ros.utils import injector_matched, print_json


def add_parser(subparsers) -> None:
    """Register ``aftdo fault``."""
    p = subparsers.add_parser(
        'fault', help='inject or clear a fault in a running node graph',
        description='Publish a JSON fault command on fault/command, wait for the reply on '
                    'fault/status and print it. The same JSON can be sent with '
                    '`ros2 topic pub --once fault/command std_msgs/msg/String`.')
    add_target_args(p)
    p.add_argument('--timeout', type=float, default=10.0,
                   help='wall seconds to wait for the injector (default 10)')
    p.add_argument('--print-only', action='store_true',
                   help='print the JSON command and exit without publishing')
    add_json_flag(p, 'the injector\'s reply (or, when none came, the reason)')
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
        add_target_args(q, repeat=True)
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
    import rclpy.executors   # rclpy and its messages: only a command that is sent pays them
    import rclpy.node   # as above
    from std_msgs.msg import String   # as above

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.node.Node(f'aftdo_fault_cli_{os.getpid()}', namespace=namespace or '/',
                           context=ctx)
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
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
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
    """Send the command and print the injector's reply (one line of JSON on stdout)."""
    from aftdo_ros.core.faults.injector import check_command   # numba: paid by this verb only
    cmd = build_command(args)
    check_command(cmd)     # refused here, before waiting for an injector (ConfigError: 2)
    text = json.dumps(cmd, separators=(',', ':'))
    if args.print_only:
        print(text)
        return EXIT_OK
    domain, namespace = resolve_target(args)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    reply = send(text, namespace, args.timeout)
    if reply is None:
        why = (f'no fault_injector_node answered on fault/status within {args.timeout:g} s '
               f'(domain {domain}, namespace {namespace or "/"})')
        print(f'aftdo fault: {why}', file=sys.stderr)
        if args.json:
            print_json({'ok': False, 'outcome': CODES[EXIT_FAILED], 'exit_code': EXIT_FAILED,
                        'error': why, 'request': text, 'domain_id': domain,
                        'namespace': namespace or '/'})
        return EXIT_FAILED
    print_json(reply)
    return EXIT_OK if reply.get('ok') else EXIT_FAILED
