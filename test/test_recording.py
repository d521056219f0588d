"""BagWriter, schemas, QoS YAML and recovery, checked against independent readers.

Readers: ``mcap`` + ``mcap_ros2`` (decoder from the bag's schemas) and ``rosbags``
(``rosbag2.Reader`` on the folder, ``highlevel.AnyReader`` with an empty
typestore so every type comes from the bag itself).
"""
import os
from pathlib import Path
import shutil
import sys
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml

from aftdo_ros.core.errors import ConfigError
from aftdo_ros.recording import cdr as cdrmod
from aftdo_ros.recording import qos as qosmod
from aftdo_ros.recording import schemas
from aftdo_ros.recording.bag import BagWriter
from aftdo_ros.recording.recover import is_complete, recover_bag

rclpy_ser = pytest.importorskip('rclpy.serialization')
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

SHARE = os.path.join(sys.prefix, 'share')


def _read(pkg, name):
    with open(os.path.join(SHARE, pkg, 'msg', name + '.msg'), encoding='utf-8') as fh:
        return fh.read()


def test_odometry_schema_matches_hand_built_reference():
    # Dependency order worked out by hand from the .msg files: sorted per level, depth first.
    order = [('geometry_msgs', 'PoseWithCovariance'), ('geometry_msgs', 'Pose'),
             ('geometry_msgs', 'Point'), ('geometry_msgs', 'Quaternion'),
             ('geometry_msgs', 'TwistWithCovariance'), ('geometry_msgs', 'Twist'),
             ('geometry_msgs', 'Vector3'), ('std_msgs', 'Header'),
             ('builtin_interfaces', 'Time')]
    ref = _read('nav_msgs', 'Odometry')
    for pkg, name in order:
        ref += '\n' + '=' * 80 + f'\nMSG: {pkg}/{name}\n' + _read(pkg, name)
    assert schemas.schema_text('nav_msgs/msg/Odometry') == ref
    assert schemas.schema_text('std_msgs/msg/String') == _read('std_msgs', 'String')


@pytest.mark.parametrize('type_name', ['nav_msgs/msg/Odometry', 'sensor_msgs/msg/JointState',
                                       'geometry_msgs/msg/AccelStamped',
                                       'rosgraph_msgs/msg/Clock', 'std_msgs/msg/String'])
def test_schema_parses_and_hash_matches_rosbags(type_name):
    text = schemas.schema_text(type_name)
    # rosbags parses each section of the concatenated definition.
    sections = text.split('\n' + '=' * 80 + '\n')
    types = {}
    for i, sec in enumerate(sections):
        if i == 0:
            name, body = type_name, sec
        else:
            head, body = sec.split('\n', 1)
            assert head.startswith('MSG: ')
            pkg, typ = head[5:].split('/')
            name = f'{pkg}/msg/{typ}'
        types.update(get_types_from_msg(body, name))
    assert type_name in types
    # Type hash from the installed JSON equals rosbags' own RIHS01 computation.
    assert schemas.type_hash(type_name) == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(
        type_name)


def test_unknown_type_raises_config_error():
    with pytest.raises(ConfigError, match='no_such_pkg/msg/Thing'):
        schemas.schema_text('no_such_pkg/msg/Thing')
    with pytest.raises(ConfigError, match='type_name'):
        schemas.schema_text('not a type')


def test_qos_yaml_round_trip_and_rosbags_parse():
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
    from rosbags.rosbag2.metadata import parse_qos
    prof = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=7,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL,
                      deadline=Duration(seconds=1, nanoseconds=5))
    text = qosmod.profiles_to_yaml([prof, QoSProfile(depth=3)])
    lines = text.splitlines()
    assert lines[0] == '- history: keep_last'
    assert '  reliability: best_effort' in lines and '  durability: transient_local' in lines
    dicts = yaml.safe_load(text)
    assert dicts[0]['deadline'] == {'sec': 1, 'nsec': 5}
    assert dicts[1]['reliability'] == 'reliable' and dicts[1]['depth'] == 3
    back = qosmod.profile_from_dict(qosmod.load_profiles(text)[0])
    assert back.depth == 7 and back.reliability == ReliabilityPolicy.BEST_EFFORT
    assert back.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert back.deadline.nanoseconds == 1_000_000_005
    parsed = parse_qos(text)
    assert parsed[0].reliability.name == 'BEST_EFFORT' and parsed[0].depth == 7
    assert parsed[0].durability.name == 'TRANSIENT_LOCAL'
    assert qosmod.normalise_yaml(text) == text
    with pytest.raises(ConfigError, match='reliability'):
        qosmod.load_profiles(text.replace('best_effort', 'sometimes'))


def test_adapt_request_to_offers():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    rel_tl = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    be = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    q = qosmod.adapt_request_to_offers([rel_tl, rel_tl])
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL and q.depth == 1000
    q = qosmod.adapt_request_to_offers([rel_tl, be], depth=5)
    assert q.reliability == ReliabilityPolicy.BEST_EFFORT
    assert q.durability == DurabilityPolicy.VOLATILE and q.depth == 5


def _messages():
    """Return {topic: (type, [(log_ns, pub_ns, msg)])} of several types."""
    out = {'/chatter': ('std_msgs/msg/String', []), '/odom': ('nav_msgs/msg/Odometry', []),
           '/joints': ('sensor_msgs/msg/JointState', []),
           '/vec': ('geometry_msgs/msg/Vector3Stamped', [])}
    for i in range(200):
        t = 1_700_000_000_000_000_000 + i * 4_000_000
        out['/chatter'][1].append((t, t - 7, String(data=f'hello {i}')))
        o = Odometry()
        o.header.stamp.sec, o.header.stamp.nanosec = divmod(t, 1_000_000_000)
        o.header.frame_id = 'odom'
        o.child_frame_id = 'base_link'
        o.pose.pose.position.x = 0.5 * i
        o.pose.pose.orientation.w = 1.0
        o.twist.twist.angular.z = -0.25 * i
        o.pose.covariance[35] = float(i)
        out['/odom'][1].append((t + 1, t + 1, o))
        if i % 2 == 0:
            j = JointState()
            j.name = ['motor1', 'motor2', 'motor3', 'motor4']
            j.velocity = [float(i), float(i + 1), float(i + 2), float(i + 3)]
            out['/joints'][1].append((t + 2, t, j))
        if i % 5 == 0:
            v = Vector3Stamped()
            v.vector.x, v.vector.y, v.vector.z = 1.0 * i, 2.0, -3.0
            out['/vec'][1].append((t + 3, t + 3, v))
    return out


def _write_bag(folder, data, **kw):
    """Write ``data`` in log-time order; return {topic: [cdr bytes written]}.

    (CDR padding bytes are not deterministic between serialize calls, so raw
    payloads are compared with the bytes actually written.)
    """
    qos_text = qosmod.dump_profiles([qosmod.profile_dict(depth=1000)])
    written = {topic: [] for topic in data}
    with BagWriter(folder, **kw) as w:
        for topic, (typ, _) in data.items():
            w.add_topic(topic, typ, qos_text)
        rows = sorted((log, topic, pub, i) for topic, (_, msgs) in data.items()
                      for i, (log, pub, _) in enumerate(msgs))
        for log, topic, pub, i in rows:
            cdr = cdrmod.serialize(data[topic][1][i][2])
            written[topic].append(cdr)
            w.write(topic, cdr, log, pub)
    return written


def _check_fields(topic, got, want):
    if topic == '/chatter':
        assert got.data == want.data
    elif topic == '/odom':
        assert got.header.frame_id == 'odom' and got.child_frame_id == 'base_link'
        assert got.header.stamp.sec == want.header.stamp.sec
        assert got.header.stamp.nanosec == want.header.stamp.nanosec
        assert got.pose.pose.position.x == want.pose.pose.position.x
        assert got.twist.twist.angular.z == want.twist.twist.angular.z
        assert list(got.pose.covariance)[35] == want.pose.covariance[35]
    elif topic == '/joints':
        assert list(got.name) == list(want.name)
        assert list(got.velocity) == list(want.velocity)
    else:
        assert (got.vector.x, got.vector.y, got.vector.z) == (
            want.vector.x, want.vector.y, want.vector.z)


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_round_trip_three_readers(tmp_path, compression):
    data = _messages()
    folder = tmp_path / 'run1'
    written = _write_bag(folder, data, compression=compression, chunk_size=16 * 1024)
    assert sorted(os.listdir(folder)) == ['metadata.yaml', 'run1_0.mcap']
    meta = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == ['run1_0.mcap']
    total = sum(len(m) for _, m in data.values())
    assert meta['message_count'] == total
    first = min(m[0][0] for _, m in data.values())
    last = max(m[-1][0] for _, m in data.values())
    assert meta['starting_time']['nanoseconds_since_epoch'] == first
    assert meta['duration']['nanoseconds'] == last - first
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts == {k: len(v[1]) for k, v in data.items()}

    # 1) mcap + mcap_ros2: decode with the bag's schemas.
    with open(folder / 'run1_0.mcap', 'rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == total
        for ch in summary.channels.values():
            assert ch.message_encoding == 'cdr'
            sch = summary.schemas[ch.schema_id]
            assert sch.encoding == 'ros2msg' and sch.name == data[ch.topic][0]
            assert ch.metadata['topic_type_hash'] == schemas.type_hash(sch.name)
            tm = next(t['topic_metadata'] for t in meta['topics_with_message_count']
                      if t['topic_metadata']['name'] == ch.topic)
            assert yaml.safe_load(ch.metadata['offered_qos_profiles']) == \
                tm['offered_qos_profiles']
        meta_recs = list(reader.iter_metadata())
        assert meta_recs and meta_recs[-1].name == 'rosbag2'
        inner = yaml.safe_load(meta_recs[-1].metadata['serialized_metadata'])
        assert inner['message_count'] == total
        seen = {k: 0 for k in data}
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            log, pub, want = data[channel.topic][1][seen[channel.topic]]
            assert (message.log_time, message.publish_time) == (log, pub)
            _check_fields(channel.topic, decoded, want)
            seen[channel.topic] += 1
        assert seen == counts

    # 2) rosbags Reader on the folder.
    with Reader(folder) as rd:
        assert rd.message_count == total
        assert {c.topic: c.msgtype for c in rd.connections} == {
            k: v[0] for k, v in data.items()}
        n = {k: 0 for k in data}
        for conn, ts, raw in rd.messages():
            log, _, want = data[conn.topic][1][n[conn.topic]]
            assert ts == log
            assert raw == written[conn.topic][n[conn.topic]]
            _check_fields(conn.topic, rclpy_ser.deserialize_message(raw, type(want)), want)
            n[conn.topic] += 1
        assert n == counts

    # 2b) rosbags Reader on the bare .mcap file (no metadata.yaml involved).
    with Reader(folder / 'run1_0.mcap') as rd:
        assert rd.message_count == total
        assert [ts for c, ts, _ in rd.messages() if c.topic == '/odom'] == [
            log for log, _, _ in data['/odom'][1]]

    # 3) AnyReader with an empty typestore: types only from the bag.
    with AnyReader([Path(folder)], default_typestore=get_typestore(Stores.EMPTY)) as ar:
        n = {k: 0 for k in data}
        for conn, ts, raw in ar.messages():
            got = ar.deserialize(raw, conn.msgtype)
            log, _, want = data[conn.topic][1][n[conn.topic]]
            assert ts == log
            _check_fields(conn.topic, got, want)
            n[conn.topic] += 1
        assert n == counts


def test_exact_cdr_matches_rosbags_serializer():
    ts = get_typestore(Stores.ROS2_JAZZY)
    msgs = [msg for _, (_, rows) in _messages().items() for _, _, msg in rows[:7]]
    msgs += [JointState(), JointState(name=['m1'], effort=[0.5]), String(data='ab'),
             String(data='')]
    for msg in msgs:
        t = type(msg)
        name = f'{t.__module__.split(".")[0]}/msg/{t.__name__}'
        exact = cdrmod.serialize(msg)
        # rosbags' own serializer gives the reference length and rejects padded buffers.
        again = bytes(ts.serialize_cdr(ts.deserialize_cdr(exact, name), name))
        assert len(exact) == len(again) == cdrmod.cdr_size(msg)
        assert rclpy_ser.deserialize_message(again, t) == msg


def test_writer_errors_and_idempotent_close(tmp_path):
    with pytest.raises(ConfigError, match='compression'):
        BagWriter(tmp_path / 'a', compression='gzip')
    w = BagWriter(tmp_path / 'b')
    with pytest.raises(ConfigError, match='no_pkg/msg/X'):
        w.add_topic('/x', 'no_pkg/msg/X')
    with pytest.raises(ConfigError, match='/nope'):
        w.write('/nope', b'\x00', 1, 1)
    w.add_topic('/s', 'std_msgs/msg/String')
    with pytest.raises(ConfigError, match='/s'):
        w.add_topic('/s', 'std_msgs/msg/Header')
    w.close()
    w.close()
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / 'b')
    with Reader(tmp_path / 'b') as rd:
        assert rd.message_count == 0 and [c.topic for c in rd.connections] == ['/s']


def test_split_by_size(tmp_path):
    folder = tmp_path / 'split'
    payload = String(data='x' * 1000)
    cdr = rclpy_ser.serialize_message(payload)
    n = 600
    # uncompressed chunks: the file sizes below follow from the payload sizes (zstd
    # would shrink this repetitive payload ~100x; the split size is a size on disk)
    with BagWriter(folder, chunk_size=32 * 1024, split_size=150 * 1024,
                   compression='none') as w:
        w.add_topic('/big', 'std_msgs/msg/String')
        for i in range(n):
            w.write('/big', cdr, 1000 + i, 1000 + i)
    meta = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    files = meta['relative_file_paths']
    assert len(files) >= 3
    assert files == [f'split_{i}.mcap' for i in range(len(files))]
    assert sorted(os.listdir(folder)) == sorted(files + ['metadata.yaml'])
    per_file = []
    for rel, info in zip(files, meta['files']):
        assert info['path'] == rel
        with open(folder / rel, 'rb') as fh:
            summary = make_reader(fh).get_summary()
        per_file.append(summary.statistics.message_count)
        assert info['message_count'] == summary.statistics.message_count
        assert info['starting_time']['nanoseconds_since_epoch'] == \
            summary.statistics.message_start_time
        # Every file but the last is near the split size (one chunk may overshoot).
        if rel != files[-1]:
            assert 150 * 1024 <= os.path.getsize(folder / rel) <= 150 * 1024 + 40 * 1024
        with Reader(folder / rel) as rd:  # each file readable on its own
            assert rd.message_count == summary.statistics.message_count
    assert sum(per_file) == n == meta['message_count']
    with Reader(folder) as rd:
        stamps = [ts for _, ts, _ in rd.messages()]
    assert stamps == list(range(1000, 1000 + n))


def test_split_by_duration(tmp_path):
    folder = tmp_path / 'dur'
    cdr = rclpy_ser.serialize_message(String(data='d'))
    with BagWriter(folder, split_duration=1.0) as w:
        w.add_topic('/d', 'std_msgs/msg/String')
        for i in range(35):  # 0.0 .. 3.4 s in 0.1 s steps
            w.write('/d', cdr, i * 100_000_000, i * 100_000_000)
    meta = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert [f['message_count'] for f in meta['files']] == [10, 10, 10, 5]
    assert [f['starting_time']['nanoseconds_since_epoch'] for f in meta['files']] == [
        0, 1_000_000_000, 2_000_000_000, 3_000_000_000]


@pytest.mark.parametrize('fraction', [0.0, 0.31, 0.5, 0.77, 0.999])
def test_recover_truncated_keeps_complete_chunks(tmp_path, fraction):
    src = tmp_path / 'full'
    cdr = [rclpy_ser.serialize_message(String(data=f'msg {i}')) for i in range(3000)]
    with BagWriter(src, chunk_size=8 * 1024) as w:
        w.add_topic('/a', 'std_msgs/msg/String')
        for i, c in enumerate(cdr):
            w.write('/a', c, 10_000 + i, 5_000 + i)
    path = src / 'full_0.mcap'
    data = path.read_bytes()
    with open(path, 'rb') as fh:
        summary = make_reader(fh).get_summary()
    # Independent expectation from the complete file's chunk index: the messages of
    # every chunk that ends before the cut (log times are consecutive integers, so a
    # chunk holds end - start + 1 messages).
    cut = int(len(data) * fraction)
    expected = sum(ci.message_end_time - ci.message_start_time + 1
                   for ci in summary.chunk_indexes
                   if ci.chunk_start_offset + ci.chunk_length <= cut)
    assert len(summary.chunk_indexes) > 5
    bad = tmp_path / 'bad'
    bad.mkdir()
    (bad / 'bad_0.mcap').write_bytes(data[:cut])
    assert not is_complete(bad / 'bad_0.mcap')
    report = recover_bag(str(bad))
    assert report.message_count == expected
    assert is_complete(bad / 'bad_0.mcap')
    with Reader(bad) as rd:
        got = [(ts, raw) for _, ts, raw in rd.messages()]
    assert [ts for ts, _ in got] == [10_000 + i for i in range(expected)]
    assert [raw for _, raw in got] == cdr[:expected]
    with open(bad / 'bad_0.mcap', 'rb') as fh:
        pubs = [m.publish_time for _, _, m in make_reader(fh).iter_messages()]
    assert pubs == [5_000 + i for i in range(expected)]


def test_flush_period_bounds_loss(tmp_path):
    folder = tmp_path / 'live'
    w = BagWriter(folder, chunk_size=1 << 20, flush_period=0.2)
    w.add_topic('/t', 'std_msgs/msg/String')
    cdr = rclpy_ser.serialize_message(String(data='tick'))
    t0 = time.monotonic()
    n = 0
    while time.monotonic() - t0 < 1.0:
        w.write('/t', cdr, 1 + n, 1 + n)
        n += 1
        time.sleep(0.005)
    # Snapshot the file as a SIGKILL would leave it (the writer is still open).
    crash = tmp_path / 'crash'
    crash.mkdir()
    shutil.copy(folder / 'live_0.mcap', crash / 'crash_0.mcap')
    w.close()
    report = recover_bag(str(crash))
    # At most flush_period (0.2 s) of 5 ms writes may be missing; allow sleep jitter.
    per_s = n / 1.0
    assert n - report.message_count <= 0.2 * per_s + 5
    assert report.message_count > 0


def test_cli_recover_and_info(tmp_path, capsys):
    from aftdo_ros import cli
    src = tmp_path / 'orig'
    cdr = rclpy_ser.serialize_message(String(data='z'))
    with BagWriter(src, chunk_size=2048) as w:
        w.add_topic('/z', 'std_msgs/msg/String')
        for i in range(1000):
            w.write('/z', cdr, i + 1, i + 1)
    data = (src / 'orig_0.mcap').read_bytes()
    bag = tmp_path / 'cut'
    bag.mkdir()
    (bag / 'cut_0.mcap').write_bytes(data[:len(data) // 2])
    assert cli.main(['bag', 'info', str(bag)]) == 1
    assert 'INCOMPLETE' in capsys.readouterr().out
    out = tmp_path / 'fixed'
    assert cli.main(['bag', 'recover', str(bag), '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    with Reader(out) as rd:
        n = rd.message_count
        assert n == sum(1 for _ in rd.messages()) and 0 < n < 1000
    assert f'recovered {n} messages' in printed
    assert cli.main(['bag', 'info', str(out)]) == 0
    assert f'/z  std_msgs/msg/String  {n}' in capsys.readouterr().out


@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_recover_split_bag_with_truncated_last_file(tmp_path, compression):
    folder = tmp_path / 'sp'
    # seeded random hex: zstd halves it, so both compressions split into several files
    import random
    cdr = [rclpy_ser.serialize_message(String(
        data=f'{i:05d}' + random.Random(i).getrandbits(1200).to_bytes(150, 'big').hex()))
        for i in range(1500)]
    with BagWriter(folder, chunk_size=8 * 1024, split_size=50 * 1024,
                   compression=compression) as w:
        w.add_topic('/s', 'std_msgs/msg/String')
        for i, c in enumerate(cdr):
            w.write('/s', c, 1 + i, 1 + i)
        paths = w.paths
    assert len(paths) >= 4
    last = Path(paths[-1])
    with open(last, 'rb') as fh:
        summary = make_reader(fh).get_summary()
    data = last.read_bytes()
    cut = len(data) // 2
    lost = sum(ci.message_end_time - ci.message_start_time + 1
               for ci in summary.chunk_indexes
               if ci.chunk_start_offset + ci.chunk_length > cut)
    last.write_bytes(data[:cut])
    (folder / 'metadata.yaml').unlink()
    report = recover_bag(str(folder))
    assert report.complete_inputs == [True] * (len(paths) - 1) + [False]
    assert report.message_count == len(cdr) - lost
    with Reader(folder) as rd:
        got = [raw for _, _, raw in rd.messages()]
    assert got == cdr[:len(cdr) - lost]


def test_bag_close_parses_each_qos_profile_text_once(tmp_path, monkeypatch):
    """Rendering the metadata (MCAP record at close, metadata.yaml) parses each
    distinct offered-QoS text once: the re-parses (PyYAML, pure Python) were 95 % of a
    23-topic recorder's bag close, seconds of wall time on a starved machine."""
    calls = []
    real = qosmod.load_profiles
    monkeypatch.setattr(qosmod, 'load_profiles', lambda text: calls.append(text) or real(text))
    # depths no other test uses: texts not parsed before in this process
    texts = [qosmod.dump_profiles([qosmod.profile_dict(depth=d)]) for d in (4321, 4322)]
    w = BagWriter(tmp_path / 'b')
    for i in range(6):
        w.add_topic(f'/chatter{i}', 'std_msgs/msg/String', texts[i % 2])
        w.write(f'/chatter{i}', cdrmod.serialize(String(data='x')), 10 + i, 10 + i)
    del calls[:]    # add_topic canonicalises each text: once per topic, not at close
    w.close()       # renders the metadata twice (MCAP record, metadata.yaml): 6 topics each
    assert len(calls) == len(set(calls)) == 2, len(calls)
    meta = yaml.safe_load((tmp_path / 'b' / 'metadata.yaml').read_text())
    topics = meta['rosbag2_bagfile_information']['topics_with_message_count']
    assert [t['topic_metadata']['offered_qos_profiles'][0]['depth'] for t in topics] == \
        [4321, 4322] * 3


def test_default_is_zstd_chunks_and_one_metadata_record_per_file(tmp_path):
    """BagWriter's defaults: zstd chunks (rosbag2's MCAP plugin option ``compression:
    Zstd``) and one ``rosbag2`` metadata record per file, written at its close, as
    rosbag2 writes it; a split file gets its own."""
    from aftdo_ros.recording.bag import DEFAULT_COMPRESSION
    assert DEFAULT_COMPRESSION == 'zstd'
    data = _messages()
    folder = tmp_path / 'z'
    _write_bag(folder, data, chunk_size=16 * 1024)
    with open(folder / 'z_0.mcap', 'rb') as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary.chunk_indexes
        assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
        assert sum(c.compressed_size for c in summary.chunk_indexes) < sum(
            c.uncompressed_size for c in summary.chunk_indexes)
        recs = list(reader.iter_metadata())
    assert [r.name for r in recs] == ['rosbag2']
    inner = yaml.safe_load(recs[0].metadata['serialized_metadata'])
    assert inner['message_count'] == sum(len(m) for _, m in data.values())
    assert {t['topic_metadata']['name'] for t in inner['topics_with_message_count']} == set(data)
    # rosbags reads the zstd bag (the third reader, Foxglove's: test_recording_foxglove.py)
    with Reader(folder) as rd:
        assert rd.message_count == inner['message_count']
        assert sum(1 for _ in rd.messages()) == rd.message_count
    split = tmp_path / 's'
    with BagWriter(split, chunk_size=4 * 1024, split_size=16 * 1024) as w:
        w.add_topic('/s', 'std_msgs/msg/String')
        for i in range(400):
            w.write('/s', cdrmod.serialize(String(data=os.urandom(100).hex())), 1 + i, 1 + i)
        paths = w.paths
    assert len(paths) >= 3
    for path in paths:
        with open(path, 'rb') as fh:
            assert [r.name for r in make_reader(fh).iter_metadata()] == ['rosbag2']
