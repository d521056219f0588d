"""One default per parameter: config/nodes/<node>.yaml agrees with the node's declared defaults.

Each node is constructed in this process without its parameter file (what a
bare ``ros2 run aftdo_ros <node>`` gets), and every value of its YAML file
(what ``aftdo run`` and the launch file pass) must equal the declared default,
with the same type; a YAML key the node does not declare is an error too (rcl
would apply it to nothing, silently).
"""
from pathlib import Path

import pytest
import yaml

from aftdo_ros.nodes.recorder_node import RecorderNode
from node_util import make_node, NODE_CLASSES

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'nodes'


def yaml_params(name: str) -> dict:
    """The ``/**: ros__parameters`` mapping of config/nodes/<name>.yaml."""
    doc = yaml.safe_load((CONFIG / f'{name}.yaml').read_text())
    return doc['/**']['ros__parameters']


def _node_name(cls) -> str:
    return {'SimNode': 'sim_node', 'FaultInjectorNode': 'fault_injector_node',
            'ObserverNode': 'observer_node', 'PositionNode': 'position_node',
            'AttitudeNode': 'attitude_node', 'EstimatorNode': 'estimator_node'}[cls.__name__]


def test_every_node_has_a_parameter_file():
    names = {p.stem for p in CONFIG.glob('*.yaml')}
    assert names == {_node_name(c) for c in NODE_CLASSES} | {'recorder_node'}


def _check(node, params):
    bad = []
    for key, value in params.items():
        if not node.has_parameter(key):
            bad.append(f'{key}: in the YAML, not declared by the node')
            continue
        declared = node.get_parameter(key).value
        if type(declared) is not type(value) or declared != value:
            bad.append(f'{key}: YAML {value!r}, declared default {declared!r}')
    return bad


@pytest.mark.parametrize('cls', NODE_CLASSES, ids=lambda c: c.__name__)
def test_yaml_values_are_the_declared_defaults(ctx, cls):
    node, _ = make_node(cls, ctx)
    try:
        bad = _check(node, yaml_params(_node_name(cls)))
    finally:
        node.destroy_node()
    assert not bad, '\n'.join(bad)


def test_recorder_yaml_values_are_the_declared_defaults(ctx, tmp_path):
    from rclpy.parameter import Parameter
    node = RecorderNode(context=ctx, parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'bag'))])
    try:
        bad = _check(node, yaml_params('recorder_node'))
    finally:
        node.destroy_node()
    assert not bad, '\n'.join(bad)


def test_a_disagreement_is_found(ctx):
    """The check itself: a YAML value other than the default, or of another type, or
    an undeclared key, is reported."""
    node, _ = make_node(NODE_CLASSES[0], ctx)
    try:
        declared = node.get_parameter('stale_periods').value
        assert _check(node, {'stale_periods': declared}) == []
        assert _check(node, {'stale_periods': declared + 1})
        assert _check(node, {'stale_periods': float(declared)})    # 10.0 is not 10
        assert _check(node, {'no_such_parameter': 1})
    finally:
        node.destroy_node()
