"""Tests of the topic table (aftdo_ros.topics) and its generated documentation."""
from pathlib import Path
import re

import pytest

from aftdo_ros import topics

ROOT = Path(__file__).resolve().parent.parent


def test_every_internals_topic_is_in_the_table_with_its_type():
    # The contract table of docs/internals.md is parsed independently.
    text = (ROOT / 'docs' / 'internals.md').read_text()
    rows = re.findall(r'^\| `([^`]+)` \| ([a-z0-9_]+)/(\w+) \|', text, flags=re.M)
    assert len(rows) >= 16
    for name, pkg, cls in rows:
        assert topics.get(name).type_name == f'{pkg}/msg/{cls}'
    assert len(topics.TOPICS) == len(rows)


def test_names_relative_except_the_global_ones_and_unique():
    names = topics.names()
    assert len(set(names)) == len(names)
    # one per graph, as ROS 2 tools expect them: the clock, the TF tree, diagnostics
    assert [n for n in names if n.startswith('/')] == ['/clock', '/diagnostics', '/tf',
                                                       '/tf_static']
    # every topic is live: /tf and /tf_static come from sim_node and fault_injector_node
    assert [t.name for t in topics.TOPICS if not t.live] == []


@pytest.mark.parametrize('topic', topics.TOPICS, ids=lambda t: t.name)
def test_qos_profiles(topic):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
    prof = topics.qos_profile(topic)
    assert prof.reliability == ReliabilityPolicy.RELIABLE
    assert prof.history == HistoryPolicy.KEEP_LAST
    # /diagnostics too: the recorder subscribes when it discovers it (not in the handshake)
    if topic.name in ('fault/active', 'run/info', 'fault/isolation', 'control/mode',
                      'sim/loss_of_control', '/diagnostics', '/tf_static',
                      'robot_description'):
        assert prof.durability == DurabilityPolicy.TRANSIENT_LOCAL
    else:
        assert prof.durability == DurabilityPolicy.VOLATILE
    if topic.rate in (topics.RATE_CONTROL, topics.RATE_POSITION):
        assert prof.depth >= 100
    # tf2_msgs included: scripts/build_tf2_msgs.sh builds it into the venv
    cls = topics.message_class(topic)
    assert cls.__name__ == topic.type_name.split('/')[-1]


def test_nominal_rates():
    assert topics.nominal_rate_hz(topics.SIM_ODOM, 250.0, 50.0) == 250.0
    assert topics.nominal_rate_hz(topics.CONTROL_REFERENCE, 250.0, 50.0) == 50.0
    assert topics.nominal_rate_hz(topics.FAULT_ACTIVE) is None
    # /tf: once per tick from each of its two publishers (sim_node, fault_injector_node)
    assert topics.nominal_rate_hz(topics.TF, 250.0, 50.0) == 250.0
    assert topics.nominal_rate_hz(topics.DIAGNOSTICS, 250.0, 50.0) == 1.0


def test_sensor_qos_override():
    from rclpy.qos import ReliabilityPolicy
    prof = topics.qos_profile(topics.SENSORS_ODOM, 'best_effort')
    assert prof.reliability == ReliabilityPolicy.BEST_EFFORT and prof.depth == 1000
    assert topics.qos_profile(topics.SENSORS_ODOM, 'reliable').reliability == \
        ReliabilityPolicy.RELIABLE
    with pytest.raises(ValueError, match='reliability'):
        topics.qos_profile(topics.SENSORS_ODOM, 'sometimes')


def test_unknown_topic_named_in_error():
    with pytest.raises(KeyError, match='nope'):
        topics.get('nope')


def test_markdown_table_shape_and_docs_copy():
    table = topics.markdown_table()
    lines = table.splitlines()
    assert len(lines) == 2 + len(topics.TOPICS)
    assert all(line.count('|') == 9 for line in lines)
    doc = (ROOT / 'docs' / 'nodes.md').read_text()
    assert table in doc


def test_docs_table_is_current():
    doc = (ROOT / 'docs' / 'nodes.md').read_text()
    assert topics.update_markdown(doc) == doc
    stale = doc.replace('`sim/odom` |', '`sim/odometry` |', 1)
    assert topics.update_markdown(stale) == doc


def test_readme_points_to_the_current_table():
    """The README links the topic table of docs/nodes.md (current: the test above) and
    holds no copy of its own that could go stale."""
    readme = (ROOT / 'README.md').read_text()
    assert '](docs/nodes.md#topics)' in readme
    assert topics.markdown_table() in (ROOT / 'docs' / 'nodes.md').read_text()
    assert topics.TABLE_BEGIN not in readme and '| `sim/odom` |' not in readme
