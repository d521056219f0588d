"""No command kills the fault injector: property-based fuzzing of the ``fault/command`` path.

Three layers, the same generated inputs (random bytes, random text, random and
deeply nested JSON, valid-looking commands with wrong fields):

* the core handler (``FaultInjector.command``), 10,000 examples: it never
  raises, and every refused command leaves the fault state unchanged;
* the node's handler (``FaultInjectorNode._on_command``, node in this
  process, publishes captured), the same 10,000 examples: it never raises,
  answers every command with one ``fault/status`` JSON reply of bounded size,
  and a refusal leaves the fault state unchanged;

  both in one hypothesis test, each example given to both handlers (drawing the
  examples is most of the test's time, the handlers a fraction of a millisecond);
* a live ``fault_injector_node`` process on the private domain: hostile
  commands over DDS, then a 1000/s burst of 200 valid ones: the process
  stays alive and every command gets its reply.
"""
import json
import math
import os
import subprocess
import time

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from aftdo_ros.core.faults import FaultInjector
from aftdo_ros.core.faults import injector as injmod
from aftdo_ros.core.faults.schedule import KINDS
from aftdo_ros.core.plant import load_preset
from aftdo_ros.nodes.fault_injector_node import MAX_ECHO_CHARS

N_EXAMPLES = 10_000
SCHEDULE = [{'kind': 'loe', 'motor': 2, 'efficiency': 0.5, 'start': 8.5, 'id': 'f0'},
            {'kind': 'constant', 'velocity': [1.0, 0.0, 0.0], 'id': 'w0'}]
KEYS = ('kind', 'start', 'end', 'id', 'motor', 'ramp', 'efficiency', 'speed', 'channel',
        'value', 'probability', 'velocity', 'amplitude', 'duration', 'airspeed', 'altitude',
        'sigma', 'w20', 'scale_lengths', 'mean', 'heading', 'dt', 'seed', 'op', 'at', 'fault')

_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-2 ** 70, max_value=2 ** 70),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20),
    st.sampled_from(['all', 'f0', 'w0', 'x', 'motor1', 'z', '']))
_json_values = st.recursive(
    _scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                      st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=20)


@st.composite
def _valid_looking(draw):
    """A command dict shaped like a real one, with wrong or missing fields."""
    fault = {k: draw(_json_values) for k in draw(st.lists(st.sampled_from(KEYS), max_size=6))}
    if draw(st.booleans()):
        fault['kind'] = draw(st.sampled_from(KINDS))
    if draw(st.booleans()):
        fault['motor'] = draw(st.integers(min_value=-2, max_value=6))
    cmd = {'op': draw(st.sampled_from(['add', 'clear', 'remove', None, 1]))}
    if draw(st.booleans()):
        cmd['fault'] = fault
    for key in draw(st.lists(st.sampled_from(('id', 'at', 'extra')), max_size=3)):
        cmd[key] = draw(_json_values)
    return cmd


def _nested(n: int, kind: str) -> str:
    if kind == 'list':
        return '[' * n + ']' * n
    if kind == 'dict':
        return '{"a":' * n + '1' + '}' * n
    return '{"op": "add", "fault": ' + '[' * n + ']' * n + '}'


COMMANDS = st.one_of(
    st.binary(max_size=200),                                        # random bytes
    st.binary(max_size=200).map(lambda b: b.decode('latin-1')),     # the same as text
    st.text(max_size=200),
    _json_values.map(lambda v: json.dumps(v, allow_nan=True)),      # random JSON
    _valid_looking().map(lambda c: json.dumps(c, allow_nan=True)),  # wrong fields
    _valid_looking(),                                               # the dict form of the API
    st.tuples(st.integers(min_value=1, max_value=20_000),
              st.sampled_from(['list', 'dict', 'cmd'])).map(lambda a: _nested(*a)),
    st.integers(min_value=0, max_value=40_000).map(lambda n: '"' + 'x' * n + '"'),
    st.integers(min_value=1, max_value=40_000).map(
        lambda n: json.dumps({'op': 'clear', 'id': 'i' * n})),
)


def _state(inj: FaultInjector):
    """Everything a command may change: entries, their windows, the command counter."""
    return (inj.ids, tuple((e.t_from, e.t_until) for e in inj._entries), inj._n_cmd,
            json.dumps(inj.active(9.0), sort_keys=True, default=str))


@pytest.fixture(scope='module')
def params():
    return load_preset('realistic')


#: the hypothesis settings of the fuzz test: N_EXAMPLES generated commands, no
#: deadline (a 1 MB command takes its time), no example database (runs are independent)
FUZZ = settings(max_examples=N_EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])


def _check_core(params, cmd) -> None:
    """A fresh injector: ``command`` never raises; a refusal leaves the state unchanged."""
    inj = FaultInjector(params, SCHEDULE, seed=3)
    inj.actuate(1.0, np.full(4, 600.0))
    before = _state(inj)
    ok, reason = inj.command(cmd)
    assert isinstance(ok, bool) and isinstance(reason, str)
    assert len(reason) <= injmod.MAX_REASON_CHARS
    if not ok:
        assert _state(inj) == before, reason
    # the injector still works after any command
    w = inj.actuate(9.0, np.full(4, 600.0))
    assert w.shape == (4,) and np.all(np.isfinite(w))


def test_limits_are_checked_before_parsing():
    inj = FaultInjector(load_preset('realistic'), SCHEDULE)
    ok, reason = inj.command('[' * 100_000 + ']' * 100_000)
    assert not ok and 'bytes' in reason
    ok, reason = inj.command('[' * 5000 + ']' * 5000)
    assert not ok and 'nested' in reason
    ok, reason = inj.command(' ' * (injmod.MAX_COMMAND_BYTES + 1))
    assert not ok and 'bytes' in reason
    ok, reason = inj.command(json.dumps({'op': 'clear', 'id': 'i' * 1_000_000}))
    assert not ok and 'bytes' in reason
    ok, reason = inj.command(json.dumps({'op': 'add', 'id': 'i' * 100,
                                         'fault': {'kind': 'loe', 'motor': 1,
                                                   'efficiency': 0.5}}))
    assert not ok and 'command.id' in reason
    assert inj.ids == ('f0', 'w0')


# ------------------------------------------------------------------ node handler


@pytest.fixture(scope='module')
def injector_node():
    import rclpy
    from rclpy.parameter import Parameter
    from aftdo_ros.nodes.fault_injector_node import FaultInjectorNode
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = FaultInjectorNode(context=ctx, parameter_overrides=[
        Parameter('scenario', value='paper_b'), Parameter('mode', value='lockstep')])
    sent = []
    node.publish = lambda topic, msg, t_ns=None: sent.append((topic.name, msg))
    yield node, sent
    node.destroy_node()
    rclpy.shutdown(context=ctx)


def _check_node(injector_node, cmd) -> None:
    """The node's handler never raises and answers once, bounded; a refusal changes nothing."""
    from std_msgs.msg import String
    node, sent = injector_node
    inj = node.stage._inj
    if len(inj.ids) > 50:   # valid commands accumulate: start over from the schedule
        inj._entries = [e for e in inj._entries if e.id in ('f0', 'f1', 'w0')]
    text = cmd.decode('latin-1') if isinstance(cmd, bytes) else (
        json.dumps(cmd, allow_nan=True) if isinstance(cmd, dict) else cmd)
    before = _state(inj)
    del sent[:]
    node._on_command(String(data=text))
    replies = [json.loads(msg.data) for name, msg in sent if name == 'fault/status']
    assert len(replies) == 1
    reply = replies[0]
    assert set(reply) <= {'ok', 'message', 't', 'request', 'id'}
    # bounded: reason and quoted request are clipped (JSON escapes at most 6 chars each)
    assert len(sent[0][1].data) <= 6 * (injmod.MAX_REASON_CHARS + MAX_ECHO_CHARS) + 200
    if not reply['ok']:
        assert _state(inj) == before, reply['message']
    assert not (reply.get('id') and len(reply['id']) > injmod.MAX_ID_CHARS)
    assert math.isfinite(reply['t'])


@pytest.mark.slow
@pytest.mark.timeout(900)
@FUZZ
@given(cmd=COMMANDS)
def test_core_and_node_handlers_never_raise_and_refusals_change_nothing(
        params, injector_node, cmd):
    _check_core(params, cmd)
    _check_node(injector_node, cmd)


# ------------------------------------------------------------------ live node


def _start_injector(tmp_path):
    from aftdo_ros import launcher
    from aftdo_ros.core import paths
    import graph_util
    # A domain of its own: the module's injector_node fixture (a FaultInjectorNode in this
    # process, alive until the module ends) subscribes fault/command and publishes
    # fault/status on the session domain; counted as "the injector", it let the probe
    # start before the live node had matched, and those commands reached nobody.
    graph_util.fresh_domain()
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    argv = launcher.node_command('fault_injector_node') + [
        '--ros-args', '-p', f'scenario:={paths.resolve("scenarios", "paper_b")}',
        '-p', 'mode:=realtime', '-p', f'stats_file:={tmp_path / "injector.json"}']
    log = open(tmp_path / 'injector.log', 'wb')
    return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env), log


@pytest.mark.graph
@pytest.mark.timeout(240)
def test_live_node_survives_hostile_commands_and_answers_a_1000_per_s_burst(tmp_path):
    import random
    from std_msgs.msg import String
    from aftdo_ros.bench.graph import Probe
    proc, log = _start_injector(tmp_path)
    probe = Probe(['fault/status'])
    try:
        # the injector matched both ways: our command writer by its reader, its status
        # writer by ours (volatile: a message sent before that reaches nobody)
        assert probe.wait_injector(timeout=60.0)
        # hostile commands: the same generators, drawn with a fixed seed
        rng = random.Random(11)
        hostile = ['[' * 100_000 + ']' * 100_000, '{"op": "add", "fault": ' + '[' * 50_000,
                   json.dumps({'op': 'clear', 'id': 'i' * 1_000_000}), '\x00\xff' * 500,
                   'NaN', json.dumps({'op': 'add', 'fault': {'kind': 'loe', 'motor': 1,
                                                             'efficiency': float('nan')}})]
        for _ in range(300):
            n = rng.randint(1, 300)
            hostile.append(''.join(chr(rng.randint(0, 0xD7FF)) for _ in range(n)))
            hostile.append(json.dumps({'op': rng.choice(['add', 'clear', 'x']),
                                       'fault': {'kind': rng.choice(KINDS),
                                                 rng.choice(KEYS): rng.random() * 1e9}}))
        n0 = probe.count('fault/status')
        for text in hostile:
            probe.publish('fault/command', String(data=text))
            time.sleep(0.002)
        deadline = time.monotonic() + 60.0
        while probe.count('fault/status') - n0 < len(hostile) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.poll() is None, 'fault_injector_node died'
        assert probe.count('fault/status') - n0 == len(hostile)
        replies = [r[2] for r in probe.snapshot('fault/status')[n0:]]
        assert not any(r['ok'] for r in replies[:6])
        # the burst: 200 valid commands at 1000/s, each answered (matched by id)
        n1 = probe.count('fault/status')
        t0 = time.monotonic()
        for i in range(200):
            cmd = {'op': 'add', 'id': f'burst{i}',
                   'fault': {'kind': 'sensor_bias', 'channel': 'z', 'value': 0.0}}
            probe.publish('fault/command', String(data=json.dumps(cmd)))
            while time.monotonic() < t0 + (i + 1) * 1e-3:
                pass
        rate = 200 / (time.monotonic() - t0)
        deadline = time.monotonic() + 30.0
        while probe.count('fault/status') - n1 < 200 and time.monotonic() < deadline:
            time.sleep(0.05)
        ids = {r[2].get('id') for r in probe.snapshot('fault/status')[n1:] if r[2]['ok']}
        print(f'burst: 200 commands at {rate:.0f}/s, {len(ids)} accepted replies')
        assert ids == {f'burst{i}' for i in range(200)}
        assert rate > 500
        assert proc.poll() is None
    finally:
        probe.close()
        proc.terminate()
        proc.wait(timeout=20)
        log.close()
    assert proc.returncode == 0, (tmp_path / 'injector.log').read_text()[-2000:]
