"""aftdo_ros.recording.drain: subscriptions outside the executor, taken in receive order."""
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(60)]


def test_drain_takes_every_message_in_receive_order_with_its_times():
    import rclpy
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    from aftdo_ros.recording.drain import Drain

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('drain_test', context=context)
        qos = QoSProfile(depth=1000)
        pubs = {name: node.create_publisher(String, name, qos) for name in ('/d/a', '/d/b')}
        got = []
        drain = Drain(node)
        for name in pubs:
            drain.subscribe(String, name, qos,
                            lambda data, rx, src, name=name: got.append((name, data, rx, src)))
        # the drained subscriptions are ordinary DDS readers, not the node's rclpy ones
        assert not any(s.topic_name in pubs for s in node.subscriptions)
        t0 = time.monotonic()
        while any(p.get_subscription_count() < 1 for p in pubs.values()):
            assert time.monotonic() - t0 < 20, 'no match'
            time.sleep(0.02)
        before = time.time_ns()
        for i in range(40):
            pubs['/d/a' if i % 2 == 0 else '/d/b'].publish(String(data=str(i)))
            time.sleep(0.001)
        t0 = time.monotonic()
        while len(got) < 40 and time.monotonic() - t0 < 10:
            drain.drain()
            time.sleep(0.01)
        after = time.time_ns()
        # every message once, in publication order across the two topics (receive order)
        assert [name for name, *_ in got] == ['/d/a' if i % 2 == 0 else '/d/b'
                                              for i in range(40)]
        assert [bytes(data)[8:-1].decode().rstrip('\x00') for _, data, _, _ in got] == [
            str(i) for i in range(40)]
        rx = [r for _, _, r, _ in got]
        assert rx == sorted(rx) and before <= rx[0] and rx[-1] <= after
        assert all(0 < src <= r for _, _, r, src in got)
        assert drain.drain() == 0
        drain.destroy()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
