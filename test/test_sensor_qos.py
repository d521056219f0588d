"""``sensor_qos``: a best-effort odometry source (PX4, MAVROS, Aerostack2 style) feeds the graph.

observer_node runs as a real process (realtime mode, private domain of
conftest.py, ``estimator:=none``: an outside odometry is already an estimate, so the
node reads ``sensors/odom`` itself); this process publishes ``sensors/odom`` BEST_EFFORT, as the
flight stacks' odometry topics do, and counts the node's
``observer/disturbance`` answers. With ``sensor_qos:=best_effort`` every
odometry message that arrives is answered; with the default ``reliable`` the
subscription does not match a best-effort publisher and nothing arrives (the
silent failure the parameter exists for).
"""
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from aftdo_ros import messages as m
from aftdo_ros import topics

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]
N = 60


def _run(sensor_qos: str, tmp_path):
    import rclpy
    from geometry_msgs.msg import AccelStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    log = open(tmp_path / f'observer_{sensor_qos}.log', 'w')
    proc = subprocess.Popen(
        [sys.executable, '-c', 'import sys; from aftdo_ros.nodes.observer_node import main; '
         'sys.exit(main())', '--ros-args', '-p', 'scenario:=paper_b', '-p', 'mode:=realtime',
         '-p', 'estimator:=none', '-p', f'sensor_qos:={sensor_qos}'],
        stdout=log, stderr=subprocess.STDOUT, env=env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f'px4_like_{sensor_qos}', context=ctx)
    got = []
    try:
        be = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        pub = node.create_publisher(Odometry, topics.SENSORS_ODOM.name, be)
        node.create_subscription(AccelStamped, topics.OBSERVER_DISTURBANCE.name,
                                 lambda msg: got.append(m.from_time(msg.header.stamp)),
                                 topics.qos_profile(topics.OBSERVER_DISTURBANCE))
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 60.0
        # the node is up once its observer/disturbance publisher shows
        while node.count_publishers(topics.OBSERVER_DISTURBANCE.name) < 1:
            assert proc.poll() is None and time.monotonic() < deadline, 'observer_node died'
            ex.spin_once(timeout_sec=0.05)
        t_match = time.monotonic() + 2.0
        while time.monotonic() < t_match:
            ex.spin_once(timeout_sec=0.05)
        matched = pub.get_subscription_count()
        x = np.zeros(13)
        x[2], x[9] = 5.0, 1.0
        for k in range(N):
            pub.publish(m.odometry(x, k * 4_000_000))
            t_next = time.monotonic() + 0.02
            while time.monotonic() < t_next:
                ex.spin_once(timeout_sec=0.005)
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        proc.terminate()
        proc.wait(timeout=20)
        log.close()
    return matched, got, proc.returncode


def test_best_effort_source_reaches_the_observer(tmp_path):
    matched, got, code = _run('best_effort', tmp_path)
    print(f'best-effort odometry: {len(got)} of {N} answered by observer_node')
    assert code == 0
    assert matched == 1
    # best effort on loopback may drop a few; each answer carries its input's stamp
    assert len(got) >= N * 0.8, (len(got), N)
    assert set(got) <= {k * 4_000_000 for k in range(N)}


def test_reliable_subscription_gets_nothing_from_a_best_effort_source(tmp_path):
    matched, got, code = _run('reliable', tmp_path)
    assert code == 0
    assert matched == 0 and got == []
