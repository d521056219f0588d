"""config/foxglove/aftdo.json: every topic, field and TF frame it names exists in a bag.

Here on an offline bag (``aftdo sim --out``, same topics and types as the
graph); test_graph_recording.py checks the same on the lockstep graph bag,
which also holds the graph-only topics (``/diagnostics``, ``fault/status``,
``robot_description``).
"""
import json

import pytest

from graph_util import (FOXGLOVE_LAYOUT, bag_messages, layout_references, offline_bag,
                        plain, resolve_path)

# graph-only: the health reports, command replies and the vehicle model (sim_node's URDF)
GRAPH_ONLY = {'/diagnostics', '/fault/status', '/robot_description'}


def test_layout_is_a_foxglove_layout_with_the_panels():
    doc = json.loads(FOXGLOVE_LAYOUT.read_text())
    kinds = sorted({k.split('!')[0] for k in doc['configById']})
    assert kinds == ['3D', 'DiagnosticSummary', 'Plot', 'StateTransitions']

    def leaves(node):
        if isinstance(node, str):
            return [node]
        return leaves(node['first']) + leaves(node['second'])
    assert sorted(leaves(doc['layout'])) == sorted(doc['configById'])
    titles = [c.get('title', '') for c in doc['configById'].values()]
    for ch in ('x', 'y', 'z', 'phi', 'theta', 'psi'):   # estimate vs truth per channel
        assert any(t.startswith(f'disturbance d_{ch}:') for t in titles), ch
    assert any('altitude' in t for t in titles) and any('rotor' in t for t in titles)


@pytest.fixture(scope='module')
def sim_bag(tmp_path_factory):
    return offline_bag(tmp_path_factory.mktemp('fox') / 'bag')


def test_every_path_and_frame_exists_in_an_offline_bag(sim_bag):
    paths, topic_names, frames = layout_references()
    _meta, msgs = bag_messages(sim_bag)
    assert topic_names - set(msgs) == GRAPH_ONLY
    for topic, fields in paths:
        if topic in GRAPH_ONLY:
            continue
        values = [resolve_path(m, fields) for _t, m in msgs[topic]]
        assert values, topic
        assert all(isinstance(v, (int, float, str)) for v in values), (topic, fields)
    seen = {t.child_frame_id for _l, m in msgs['/tf'] for t in m.transforms}
    seen |= {t.header.frame_id for _l, m in msgs['/tf'] for t in m.transforms}
    assert frames <= seen, frames - seen
    # the fault timeline changes at the 8.5 s fault
    states = [plain(m)['data'] for _l, m in msgs['/fault/active']]
    assert len(set(states)) >= 2
