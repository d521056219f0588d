"""Recorder benchmark: how many messages/s recorder_node sustains with zero loss, and its CPU.

For each rate (increasing) and repeat, a fresh ``recorder_node`` process records
one topic (``geometry_msgs/Vector3Stamped``, reliable, publisher keep last
``--depth``, default 1000 as the graph's streams) while a
publisher process sends at that rate for ``--duration`` seconds. Figures per
rate (medians over repeats): the rate the publisher achieved, messages lost
(sent minus recorded, from the bag's metadata.yaml), the recorder's CPU (user +
system from ``/proc/<pid>/stat`` over the publishing window) as % of one core
and per 1k msg/s. The sustained rate is the highest achieved rate whose median
loss is zero (also reported: the highest whose every repeat lost nothing).
The publisher sends pre-serialized CDR so that it, not the recorder, is cheap.

Runs on loopback with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a private
``ROS_DOMAIN_ID`` (set if absent).
"""
import argparse
import json
import os
import random
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Optional

import yaml

from aftdo_ros.utils import print_json

TOPIC = '/bench/rec'

PUBLISHER = r'''
import json, sys, time
import rclpy
from rclpy.qos import QoSProfile
from geometry_msgs.msg import Vector3Stamped
rate, duration, depth = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[4])
rclpy.init()
node = rclpy.create_node('bench_pub')
pub = node.create_publisher(Vector3Stamped, sys.argv[3], QoSProfile(depth=depth))
t0 = time.monotonic()
while pub.get_subscription_count() < 1:
    if time.monotonic() - t0 > 30:
        sys.exit(3)
    time.sleep(0.02)
time.sleep(0.5)
from rclpy.serialization import serialize_message
msg = Vector3Stamped()
msg.header.frame_id = 'odom'
data = serialize_message(msg)  # publish pre-serialized CDR: the cheapest publisher
print(json.dumps({'event': 'start'}), flush=True)
sent = 0
start = time.monotonic()
end = start + duration
while True:
    now = time.monotonic()
    if now >= end:
        break
    due = int((now - start) * rate) + 1
    while sent < due:
        pub.publish(data)
        sent += 1
    time.sleep(0.0005)
elapsed = time.monotonic() - start
print(json.dumps({'event': 'end', 'sent': sent, 'elapsed': elapsed}), flush=True)
time.sleep(1.0)
node.destroy_node()
rclpy.try_shutdown()
'''


def _cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process, from /proc/<pid>/stat."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as fh:
        fields = fh.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _env() -> dict:
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if 'ROS_DOMAIN_ID' not in env:
        env['ROS_DOMAIN_ID'] = str(random.Random(os.getpid()).randint(5, 95))
    env['PYTHONUNBUFFERED'] = '1'
    return env


def trial(rate: float, duration: float, workdir: str, executor: str, env: dict,
          depth: int = 1000, rec_depth: Optional[int] = None) -> dict:
    """Run one publisher/recorder pair at ``rate`` msg/s; return its figures."""
    bag = os.path.join(workdir, f'bag_{int(rate)}_{time.monotonic_ns()}')
    rec = subprocess.Popen(
        [sys.executable, '-m', 'aftdo_ros.nodes.recorder_node', '--ros-args',
         '-p', f'output:={bag}', '-p', f"include:=['^{TOPIC}$']",
         '-p', 'discovery_period:=0.2', '-p', f'executor:={executor}']
        + (['-p', f'history_depth:={rec_depth}'] if rec_depth else []),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    pub = subprocess.Popen([sys.executable, '-c', PUBLISHER, str(rate), str(duration), TOPIC,
                            str(depth)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    cpu0 = cpu1 = None
    end = None
    try:
        for line in pub.stdout:
            ev = json.loads(line)
            if ev['event'] == 'start':
                cpu0 = _cpu_seconds(rec.pid)
                pcpu0 = _cpu_seconds(pub.pid)
            elif ev['event'] == 'end':
                cpu1 = _cpu_seconds(rec.pid)
                pcpu1 = _cpu_seconds(pub.pid)
                end = ev
                break
        pub.communicate(timeout=60)
        time.sleep(1.0)  # let the recorder drain
    finally:
        if pub.poll() is None:
            pub.kill()
            pub.communicate()
        rec.send_signal(signal.SIGTERM)
        _, err = rec.communicate(timeout=60)
    if end is None or cpu0 is None:
        raise RuntimeError(f'benchmark trial at {rate} msg/s failed: {err[-500:]}')
    with open(os.path.join(bag, 'metadata.yaml'), encoding='utf-8') as fh:
        meta = yaml.safe_load(fh)['rosbag2_bagfile_information']
    shutil.rmtree(bag, ignore_errors=True)
    achieved = end['sent'] / end['elapsed']
    cpu = (cpu1 - cpu0) / end['elapsed']
    return {'rate': rate, 'achieved': achieved, 'sent': end['sent'],
            'recorded': meta['message_count'], 'lost': end['sent'] - meta['message_count'],
            'cpu_core': cpu, 'cpu_per_1k': cpu / (achieved / 1000.0),
            'pub_cpu_core': (pcpu1 - pcpu0) / end['elapsed'],
            'exit': rec.returncode}


def main(argv=None) -> int:
    """Run the recorder benchmark; print a table and the sustained zero-loss rate."""
    parser = argparse.ArgumentParser(
        prog='aftdo bench recorder',
        description='The message rate (msg/s) recorder_node sustains with zero loss, and '
                    'its CPU use.')
    parser.add_argument('--rates', default='2000,5000,10000,15000,20000',
                        help='comma-separated publish rates, msg/s (increasing)')
    parser.add_argument('--repeats', type=int, default=3, help='trials per rate')
    parser.add_argument('--duration', type=float, default=3.0,
                        help='seconds of publishing per trial')
    parser.add_argument('--executor', choices=['events', 'single'], default='events',
                        help="recorder executor (default events)")
    parser.add_argument('--depth', type=int, default=1000,
                        help='history depth of the publisher (keep last; default 1000 as the '
                             'graph streams)')
    parser.add_argument('--rec-depth', type=int, default=None,
                        help="recorder history_depth (default: the node's default)")
    parser.add_argument('--json', action='store_true', help='print results as JSON')
    args = parser.parse_args(argv)
    rates = [float(r) for r in args.rates.split(',') if r.strip()]
    env = _env()
    workdir = tempfile.mkdtemp(prefix='aftdo_bench_rec_')
    rows = []
    try:
        for rate in rates:
            trials = [trial(rate, args.duration, workdir, args.executor, env, args.depth,
                            args.rec_depth)
                      for _ in range(args.repeats)]
            row = {
                'rate': rate,
                'achieved': statistics.median(t['achieved'] for t in trials),
                'lost_median': statistics.median(t['lost'] for t in trials),
                'lost_max': max(t['lost'] for t in trials),
                'sent_median': statistics.median(t['sent'] for t in trials),
                'cpu_core': statistics.median(t['cpu_core'] for t in trials),
                'cpu_per_1k': statistics.median(t['cpu_per_1k'] for t in trials),
                'pub_cpu_core': statistics.median(t['pub_cpu_core'] for t in trials),
                'exit_codes': sorted({t['exit'] for t in trials}),
            }
            rows.append(row)
            if not args.json:
                print(f"rate {rate:8.0f}  achieved {row['achieved']:8.0f} msg/s  "
                      f"lost median {row['lost_median']:6.0f} max {row['lost_max']:6.0f} "
                      f"of {row['sent_median']:.0f}  recorder CPU {100 * row['cpu_core']:5.1f} %"
                      f"  ({100 * row['cpu_per_1k']:.2f} % per 1k msg/s)  publisher CPU "
                      f"{100 * row['pub_cpu_core']:5.1f} %  exit {row['exit_codes']}",
                      flush=True)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    sustained = max((r['achieved'] for r in rows if r['lost_median'] == 0), default=0.0)
    strict = max((r['achieved'] for r in rows if r['lost_max'] == 0), default=0.0)
    result = {'executor': args.executor, 'repeats': args.repeats, 'depth': args.depth,
              'rec_depth': args.rec_depth,
              'duration_s': args.duration, 'rows': rows,
              'sustained_zero_loss_msg_per_s': sustained,
              'sustained_zero_loss_all_repeats_msg_per_s': strict}
    if args.json:
        print_json(result)
    else:
        print(f'sustained with zero loss (median of {args.repeats} repeats): {sustained:.0f} '
              f'msg/s; in every repeat: {strict:.0f} msg/s (executor {args.executor}, publisher '
              f'depth {args.depth}, recorder depth {args.rec_depth or "default"}; '
              f'target >= 15000; the machine is shared, so loss under outside load counts)')
    return 0
