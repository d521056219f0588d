"""recorder_node as a real process: several types and QoS, SIGTERM, SIGKILL + recover,
split by size, include/exclude, sim time.

Publishers run in a separate rclpy process on the private test domain (conftest.py).
"""
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

from graph_util import bag_messages as _bag_messages

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

# Publisher process. Config JSON in argv[1]: topics to publish, N, period, etc.
# Each data message carries its index i; prints one JSON line per event.
PUB = r'''
import json, sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
from std_msgs.msg import String
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import JointState
from rosgraph_msgs.msg import Clock

cfg = json.loads(sys.argv[1])
rclpy.init()
node = rclpy.create_node('test_pub')
REL = QoSProfile(depth=1000)
BE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
TL = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
kinds = {'string': (String, REL), 'vector_be': (Vector3Stamped, BE),
         'joints': (JointState, REL), 'latched': (String, TL), 'string_be': (String, BE)}
pubs = {name: node.create_publisher(kinds[k][0], name, kinds[k][1])
        for name, k in cfg['topics'].items()}
# A second publisher (other QoS) on an existing topic: [name, kind].
second = {n: node.create_publisher(kinds[k][0], n, kinds[k][1]) for n, k in cfg.get('second', [])}
clock_pub = node.create_publisher(Clock, '/clock', REL) if cfg.get('clock') else None
pad = 'p' * cfg.get('pad', 0)

def make(kind, i, stamp_ns):
    if kind in ('string', 'latched', 'string_be'):
        return String(data=f'{kind} {i} {pad}')
    if kind == 'vector_be':
        m = Vector3Stamped()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1000000000)
        m.vector.x, m.vector.y, m.vector.z = float(i), 2.0 * i, -1.0
        return m
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1000000000)
    m.name = ['motor1', 'motor2', 'motor3', 'motor4']
    m.velocity = [float(i), i + 0.5, i + 0.25, -float(i)]
    return m

for name, k in cfg['topics'].items():
    if k == 'latched':
        pubs[name].publish(make(k, 0, 0))  # before anyone subscribed: needs transient local
wait = [n for n in cfg['topics'] if n not in cfg.get('unwatched', [])]
t0 = time.monotonic()
while any(p.get_subscription_count() < 1 for p in [pubs[n] for n in wait] + list(second.values())):
    if time.monotonic() - t0 > 30:
        print(json.dumps({'event': 'no_subscriber'}), flush=True)
        sys.exit(3)
    time.sleep(0.05)
if clock_pub is not None:
    while clock_pub.get_subscription_count() < 1:
        time.sleep(0.05)
time.sleep(0.5)
for name in cfg.get('before_clock', []):  # published before the first /clock
    pubs[name].publish(make(cfg['topics'][name], -1, 0))
time.sleep(0.3)
print(json.dumps({'event': 'start', 'time': time.time()}), flush=True)
period = cfg['period']
for i in range(cfg['n']):
    stamp = cfg.get('clock_base', 0) + i * 1000000
    if clock_pub is not None:
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(stamp, 1000000000)
        clock_pub.publish(c)
    for name, k in cfg['topics'].items():
        if k != 'latched':
            pubs[name].publish(make(k, i, stamp))
    for name, k in cfg.get('second', []):
        second[name].publish(make(k, i, stamp))
    if cfg.get('progress') and i % 20 == 0:
        print(json.dumps({'event': 'sent', 'i': i, 'time': time.time()}), flush=True)
    time.sleep(period)
time.sleep(0.5)
print(json.dumps({'event': 'done', 'time': time.time()}), flush=True)
node.destroy_node()
rclpy.try_shutdown()
'''


def _env():
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def _start_recorder(out, *params):
    args = [sys.executable, '-m', 'aftdo_ros.nodes.recorder_node', '--ros-args',
            '-p', f'output:={out}', '-p', 'discovery_period:=0.2']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=_env())


def _run_publisher(cfg, timeout=90):
    proc = subprocess.run([sys.executable, '-c', PUB, json.dumps(cfg)], capture_output=True,
                          text=True, timeout=timeout, env=_env())
    events = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith('{')]
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return events


def _stop(rec, sig=signal.SIGTERM):
    rec.send_signal(sig)
    out, err = rec.communicate(timeout=30)
    return rec.returncode, out, err


def test_sigterm_gives_complete_bag_with_every_message(tmp_path):
    n = 200
    bag = tmp_path / 'rec1'
    rec = _start_recorder(str(bag), "include:=['^/t/', '^/other$']", "exclude:=['excluded']")
    topics = {'/t/chat': 'string', '/t/vec': 'vector_be', '/t/joints': 'joints',
              '/t/latched': 'latched', '/t/excluded': 'string', '/other_topic': 'string'}
    try:
        _run_publisher({'topics': topics, 'n': n, 'period': 0.002, 'clock_base': 10**18,
                        'unwatched': ['/t/excluded', '/other_topic']})
        time.sleep(0.5)
    finally:
        rc, out, err = _stop(rec)
    assert rc == 0, err
    assert 'Traceback' not in err
    assert 'closed' in err + out
    meta, msgs = _bag_messages(bag)
    # include/exclude: only the wanted topics, no /rosout, /parameter_events, /t/excluded.
    assert sorted(msgs) == ['/t/chat', '/t/joints', '/t/latched', '/t/vec']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts == {'/t/chat': n, '/t/vec': n, '/t/joints': n, '/t/latched': 1}
    assert [m.data for _, m in msgs['/t/chat']] == [f'string {i} ' for i in range(n)]
    assert [m.vector.x for _, m in msgs['/t/vec']] == [float(i) for i in range(n)]
    assert [list(m.velocity) for _, m in msgs['/t/joints']] == [
        [float(i), i + 0.5, i + 0.25, -float(i)] for i in range(n)]
    assert msgs['/t/latched'][0][1].data == 'latched 0 '
    # Log times: wall-clock receive times, increasing per topic, inside the run.
    logs = [t for t, _ in msgs['/t/chat']]
    assert logs == sorted(logs)
    assert abs(logs[0] / 1e9 - time.time()) < 120
    # QoS recorded as offered (best effort publisher on /t/vec, transient local latched).
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles'][0]
           for t in meta['topics_with_message_count']}
    assert qos['/t/vec']['reliability'] == 'best_effort'
    assert qos['/t/chat']['reliability'] == 'reliable'
    assert qos['/t/latched']['durability'] == 'transient_local'
    hashes = {t['topic_metadata']['name']: t['topic_metadata']['type_description_hash']
              for t in meta['topics_with_message_count']}
    with open(bag / 'rec1_0.mcap', 'rb') as fh:
        summary = make_reader(fh).get_summary()
    for ch in summary.channels.values():
        type_name = summary.schemas[ch.schema_id].name
        assert ch.metadata['topic_type_hash'] == hashes[ch.topic] == \
            get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name)
    received = json.loads(meta['custom_data']['aftdo.received'])
    assert received == counts
    # Both independent readers open it.
    with Reader(bag) as rd:
        assert rd.message_count == 3 * n + 1
        assert sum(1 for _ in rd.messages()) == 3 * n + 1
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.EMPTY)) as ar:
        vals = [ar.deserialize(raw, c.msgtype).velocity[0]
                for c, _, raw in ar.messages() if c.topic == '/t/joints']
    assert vals == [float(i) for i in range(n)]


@pytest.mark.parametrize('executor, drain', [('events', 0.0), ('single', 0.0),
                                             ('events', 0.01)])
def test_sigint_closes_cleanly_with_either_executor(tmp_path, executor, drain):
    bag = tmp_path / 'rec_int'
    rec = _start_recorder(str(bag), "include:=['^/s/']", f'executor:={executor}',
                          f'drain_period:={drain}')
    try:
        _run_publisher({'topics': {'/s/a': 'string'}, 'n': 50, 'period': 0.002})
        time.sleep(0.3)
    finally:
        rc, out, err = _stop(rec, signal.SIGINT)
    assert rc == 0 and 'Traceback' not in err, err
    assert f'executor {executor}, drain {drain:g} s' in err + out
    _, msgs = _bag_messages(bag)
    assert [m.data for _, m in msgs['/s/a']] == [f'string {i} ' for i in range(50)]
    with open(bag / 'rec_int_0.mcap', 'rb') as fh:
        times = [(m.log_time, m.publish_time) for _, _, m in make_reader(fh).iter_messages()]
    if executor == 'single' or drain > 0:
        # publish_time is the publisher's source timestamp: before receipt, within 1 s
        # (drained: log_time is the receive time of the sample's message info).
        assert all(0 <= log - pub < 10**9 for log, pub in times)
        assert any(log != pub for log, pub in times)
    else:
        assert all(log == pub for log, pub in times)


def test_sigkill_loses_at_most_about_one_second_and_recovers(tmp_path):
    bag = tmp_path / 'killed'
    rate = 200.0
    n = 800  # 4 s of publishing
    rec = _start_recorder(str(bag), "include:=['^/k/']")
    cfg = {'topics': {'/k/chat': 'string'}, 'n': n, 'period': 1.0 / rate, 'progress': True}
    pub = subprocess.Popen(
        [sys.executable, '-c', PUB, json.dumps(cfg)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    sent = []
    try:
        for line in pub.stdout:
            ev = json.loads(line)
            if ev['event'] == 'sent':
                sent.append((ev['time'], ev['i']))
                if ev['i'] >= 500:
                    break
        rec.kill()
        kill_time = time.time()
        rec.communicate(timeout=30)
    finally:
        pub.kill()
        pub.communicate(timeout=30)
    assert rec.returncode == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()
    path = bag / 'killed_0.mcap'
    # Indexed readers fail (no summary); a streaming read gets what was flushed.
    with pytest.raises(Exception):
        with Reader(path) as rd:
            list(rd.messages())
    streamed = 0
    with open(path, 'rb') as fh:
        try:
            for rec_ in StreamReader(fh).records:
                streamed += type(rec_).__name__ == 'Message'
        except Exception:
            pass
    # Messages published more than ~1 s (flush period) before the kill were flushed.
    must_have = max(i for t, i in sent if t <= kill_time - 1.3)
    assert streamed >= must_have + 1
    res = subprocess.run([sys.executable, '-m', 'aftdo_ros.cli', 'bag', 'recover', str(bag)],
                         capture_output=True, text=True, env=_env(), timeout=60)
    assert res.returncode == 0, res.stderr
    meta, msgs = _bag_messages(bag)
    got = [m.data for _, m in msgs['/k/chat']]
    assert len(got) >= must_have + 1 and len(got) >= streamed
    assert got == [f'string {i} ' for i in range(len(got))]
    with Reader(bag) as rd:
        assert rd.message_count == len(got)


def test_split_by_size_node(tmp_path):
    bag = tmp_path / 'split'
    n = 300
    # uncompressed: the padded payload would shrink ~100x in zstd chunks, and the split
    # size is a size on disk
    rec = _start_recorder(str(bag), "include:=['^/p/']", 'split_size:=60000',
                          'chunk_size:=16384', 'compression:=none')
    try:
        _run_publisher({'topics': {'/p/big': 'string'}, 'n': n, 'period': 0.002, 'pad': 500})
        time.sleep(0.3)
    finally:
        rc, _, err = _stop(rec)
    assert rc == 0, err
    meta, msgs = _bag_messages(bag)
    files = meta['relative_file_paths']
    assert len(files) >= 2 and files == [f'split_{i}.mcap' for i in range(len(files))]
    total = 0
    for rel in files:
        with Reader(bag / rel) as rd:
            total += sum(1 for _ in rd.messages())
    assert total == n == meta['message_count']
    assert [m.data.split()[1] for _, m in msgs['/p/big']] == [str(i) for i in range(n)]


@pytest.mark.parametrize('base', [0, 100 * 10**9])
def test_sim_time_waits_for_first_clock(tmp_path, base):
    bag = tmp_path / 'sim'
    n = 100
    rec = _start_recorder(str(bag), 'use_sim_time:=true', "include:=['^/c/', '^/clock$']")
    try:
        _run_publisher({'topics': {'/c/a': 'string', '/c/latched': 'latched'}, 'n': n,
                        'period': 0.003,
                        'clock': True, 'before_clock': ['/c/a'], 'clock_base': base})
        time.sleep(0.3)
    finally:
        rc, _, err = _stop(rec)
    assert rc == 0, err
    meta, msgs = _bag_messages(bag)
    clocks = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in msgs['/clock']]
    assert clocks == [base + i * 10**6 for i in range(n)]
    assert [t for t, _ in msgs['/clock']] == clocks  # /clock stamped with its own time
    # The message sent before any /clock (and the latched one) is held and stamped with
    # the first /clock's time; nothing is stamped earlier.
    data = [m.data for _, m in msgs['/c/a']]
    assert data == ['string -1 '] + [f'string {i} ' for i in range(n)]
    assert msgs['/c/a'][0][0] == clocks[0]
    assert [(t, m.data) for t, m in msgs['/c/latched']] == [(clocks[0], 'latched 0 ')]
    # Data log times are sim times of a /clock already received (a sim time of 0 s
    # included), never wall-clock times.
    logs = [t for t, _ in msgs['/c/a']]
    assert set(logs) <= set(clocks) and logs == sorted(logs)
    assert json.loads(meta['custom_data']['aftdo.held_until_first_clock']) == 2
    assert 'aftdo.dropped_before_clock' not in meta['custom_data']


@pytest.mark.parametrize('param, key', [('compression:=gzip', 'compression'),
                                        ("include:=['(']", 'include')])
def test_bad_parameter_exits_2_naming_it(tmp_path, param, key):
    rec = _start_recorder(str(tmp_path / 'bad'), param)
    out, err = rec.communicate(timeout=60)
    assert rec.returncode == 2
    assert 'Traceback' not in err and f'error: {key}' in err


def test_existing_bag_is_not_overwritten(tmp_path):
    bag = tmp_path / 'taken'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('x')
    rec = _start_recorder(str(bag))
    _, err = rec.communicate(timeout=60)
    assert rec.returncode == 2 and 'already holds a bag' in err and 'Traceback' not in err
    assert (bag / 'metadata.yaml').read_text() == 'x'


def test_mixed_qos_publishers_are_both_recorded(tmp_path):
    # rosbag2's rule: one best-effort publisher makes the request best effort, so the
    # recorder hears both publishers; both offers are stored.
    bag = tmp_path / 'mixed'
    n = 100
    rec = _start_recorder(str(bag), "include:=['^/m/']")
    try:
        _run_publisher({'topics': {'/m/x': 'string'}, 'second': [['/m/x', 'string_be']],
                        'n': n, 'period': 0.004})
        time.sleep(0.3)
    finally:
        rc, out, err = _stop(rec)
    assert rc == 0, err
    assert 'recording /m/x [std_msgs/msg/String] best_effort volatile' in err + out
    meta, msgs = _bag_messages(bag)
    data = sorted(m.data for _, m in msgs['/m/x'])
    assert data == sorted([f'string {i} ' for i in range(n)]
                          + [f'string_be {i} ' for i in range(n)])
    offers = meta['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles']
    assert sorted(o['reliability'] for o in offers) == ['best_effort', 'reliable']
