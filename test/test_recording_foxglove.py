"""Optional: Foxglove's TypeScript stack (@mcap/core, @foxglove/rosmsg,
@foxglove/rosmsg2-serialization, @foxglove/wasm-zstd for the zstd chunks as
Foxglove itself decompresses them) reads a BagWriter bag.

Skipped unless ``AFTDO_FOXGLOVE_NODE_MODULES`` names a ``node_modules`` folder
holding those npm packages (scripts/setup.sh installs ``test/js``; elsewhere
``npm install @mcap/core @foxglove/rosmsg @foxglove/rosmsg2-serialization
@foxglove/wasm-zstd``) and ``node`` is on PATH.
"""
import json
import os
import shutil
import subprocess

import pytest

from aftdo_ros.recording.bag import BagWriter
from aftdo_ros.recording.cdr import serialize

MODULES = os.environ.get('AFTDO_FOXGLOVE_NODE_MODULES', '')
pytestmark = pytest.mark.skipif(
    not (MODULES and os.path.isdir(os.path.join(MODULES, '@mcap', 'core'))
         and shutil.which('node')),
    reason='set AFTDO_FOXGLOVE_NODE_MODULES to a node_modules with @mcap/core etc.')

READ_JS = r'''
const fs = require('fs');
const { McapIndexedReader } = require('@mcap/core');
const { parse } = require('@foxglove/rosmsg');
const { MessageReader } = require('@foxglove/rosmsg2-serialization');
const zstd = require('@foxglove/wasm-zstd');
async function main() {
  await zstd.isLoaded;
  const compressions = new Set();
  const decompressHandlers = {
    zstd: (data, size) => {
      compressions.add('zstd');
      return zstd.decompress(data, Number(size));
    },
  };
  const buf = fs.readFileSync(process.argv[2]);
  const readable = {
    size: async () => BigInt(buf.length),
    read: async (offset, size) =>
      new Uint8Array(buf.buffer, buf.byteOffset + Number(offset), Number(size)),
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  const readers = new Map();
  const out = { profile: reader.header.profile,
                count: Number(reader.statistics.messageCount), topics: {} };
  for (const [id, ch] of reader.channelsById) {
    const schema = reader.schemasById.get(ch.schemaId);
    const text = new TextDecoder().decode(schema.data);
    readers.set(id, new MessageReader(parse(text, { ros2: true })));
    out.topics[ch.topic] = { type: schema.name, n: 0, first: null };
  }
  for await (const msg of reader.readMessages()) {
    const ch = reader.channelsById.get(msg.channelId);
    const dec = readers.get(msg.channelId).readMessage(msg.data);
    const t = out.topics[ch.topic];
    if (t.n === 0) t.first = { log: msg.logTime.toString(), msg: dec };
    t.n += 1;
  }
  const plain = (k, v) => (typeof v === 'bigint' ? v.toString()
    : (ArrayBuffer.isView(v) ? Array.from(v) : v));
  out.compressions = Array.from(compressions);
  out.chunk_compression = Array.from(new Set(reader.chunkIndexes.map((c) => c.compression)));
  console.log(JSON.stringify(out, plain));
}
main().catch((e) => { console.error(e); process.exit(1); });
'''


def read_with_foxglove(mcap_file, tmp_path) -> dict:
    """Decode every message of ``mcap_file`` with READ_JS; return its JSON summary."""
    script = tmp_path / 'read.js'
    script.write_text(READ_JS)
    env = dict(os.environ, NODE_PATH=MODULES)
    res = subprocess.run(['node', str(script), str(mcap_file)], capture_output=True,
                         text=True, env=env, timeout=60)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_foxglove_reads_bag(tmp_path):
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    bag = tmp_path / 'fox'
    with BagWriter(bag) as w:
        w.add_topic('/odom', 'nav_msgs/msg/Odometry')
        w.add_topic('/j', 'sensor_msgs/msg/JointState')
        w.add_topic('/s', 'std_msgs/msg/String')
        for i in range(20):
            o = Odometry()
            o.header.frame_id = 'odom'
            o.pose.pose.position.x = 0.5 * i
            w.write('/odom', serialize(o), 1000 + i, 1000 + i)
            w.write('/j', serialize(JointState(name=['motor1'], velocity=[float(i)])),
                    2000 + i, 2000 + i)
            w.write('/s', serialize(String(data=f'hi {i}')), 3000 + i, 3000 + i)
    out = read_with_foxglove(bag / 'fox_0.mcap', tmp_path)
    assert out['profile'] == 'ros2' and out['count'] == 60
    # the default chunk compression is zstd, and Foxglove's reader decompressed it
    assert out['chunk_compression'] == ['zstd'] and out['compressions'] == ['zstd']
    topics = out['topics']
    assert {k: (v['type'], v['n']) for k, v in topics.items()} == {
        '/odom': ('nav_msgs/msg/Odometry', 20), '/j': ('sensor_msgs/msg/JointState', 20),
        '/s': ('std_msgs/msg/String', 20)}
    assert topics['/odom']['first']['log'] == '1000'
    assert topics['/odom']['first']['msg']['header']['frame_id'] == 'odom'
    assert topics['/j']['first']['msg']['name'] == ['motor1']
    assert topics['/s']['first']['msg']['data'] == 'hi 0'


def test_foxglove_reads_tf_and_diagnostics(tmp_path):
    from aftdo_ros import diagnostics, topics
    from aftdo_ros.recording import tf as tfmod
    bag = tmp_path / 'foxtf'
    snap = diagnostics.first_snapshot(0.0)
    now = diagnostics.snapshot(1.0, {'sim/odom': 250}, {'sensors/odom': 2}, {})
    window = diagnostics.Window(snap, now, {'sim/odom': 250.0}, realtime=True)
    with BagWriter(bag) as w:
        w.add_topic(tfmod.TF_TOPIC, tfmod.TF_TYPE, tfmod.tf_qos_yaml())
        w.add_topic(topics.DIAGNOSTICS.name, topics.DIAGNOSTICS.type_name)
        for i in range(10):
            w.write('/tf', tfmod.tf_from_pose(i * 4_000_000, 'uav2/', 'base_link',
                                              [0.1 * i, 0.0, 5.0], [0.0, 0.0, 0.0, 1.0]),
                    i * 4_000_000, i * 4_000_000)
        w.write('/diagnostics', serialize(diagnostics.diagnostic_array(
            '/uav2/sim_node', window, 1_000_000_000)), 1_000_000_000, 1_000_000_000)
    out = read_with_foxglove(bag / 'foxtf_0.mcap', tmp_path)
    tf = out['topics']['/tf']
    assert tf['type'] == 'tf2_msgs/msg/TFMessage' and tf['n'] == 10
    first = tf['first']['msg']['transforms'][0]
    assert first['header']['frame_id'] == 'uav2/odom'
    assert first['child_frame_id'] == 'uav2/base_link'
    assert first['transform']['translation'] == {'x': 0.0, 'y': 0.0, 'z': 5.0}
    assert first['transform']['rotation']['w'] == 1.0
    diag = out['topics']['/diagnostics']['first']['msg']['status'][0]
    assert diag['name'] == '/uav2/sim_node' and diag['level'] == 1   # WARN: 2 rejected
    values = {kv['key']: kv['value'] for kv in diag['values']}
    assert values['rate sim/odom'] == '250.00' and values['rejected sensors/odom'] == '2'
