"""Launcher and CLI: configuration checks, node command lines, launch file, `aftdo fault`."""
import json
import os
from pathlib import Path
import py_compile
import shlex
import subprocess
import sys

import pytest
import yaml

from aftdo_ros.core import registry
from aftdo_ros import launcher, topics
from aftdo_ros.cli import build_parser
from aftdo_ros.commands import fault as fault_cmd
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.utils import CommandError

import graph_util

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize('field,value', [('mode', 'fast'), ('controller', 'lqr'),
                                         ('observer', 'kalman'), ('domain_id', 300),
                                         ('seed', -3), ('duration', 0.0)])
def test_config_errors_name_the_field(field, value):
    cfg = launcher.GraphConfig(scenario='paper_b', **{field: value})
    with pytest.raises(ConfigError, match=field):
        launcher.Graph(cfg)


def test_unknown_scenario_refused():
    with pytest.raises(FileNotFoundError, match='no_such_scenario'):
        launcher.Graph(launcher.GraphConfig(scenario='no_such_scenario'))


def test_node_command_lines(tmp_path):
    cfg = launcher.GraphConfig(scenario='paper_b', controller='smc', mode='lockstep',
                               out=str(tmp_path / 'o'), seed=7, duration=3.5, domain_id=42,
                               namespace='uav2', params={'sim_node': {'hold_s': 1.0}})
    g = launcher.Graph(cfg)
    assert cfg.observer == 'none'          # smc's default observer
    assert g.names == list(registry.graph_nodes(registry.DEFAULT_ESTIMATOR)) + ['recorder_node']
    env = g.environment()
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and env['ROS_DOMAIN_ID'] == '42'
    argv = g.node_argv('sim_node')
    assert argv[0].endswith('sim_node') or argv[:2] == [sys.executable, '-c']
    i = argv.index('--ros-args')
    rest = argv[i + 1:]
    assert rest[0] == '--params-file' and rest[1].endswith('config/nodes/sim_node.yaml')
    params = dict(rest[k + 1].split(':=', 1) for k in range(len(rest)) if rest[k] == '-p')
    assert params['scenario'].endswith('config/scenarios/paper_b.yaml')
    assert params['controller'] == 'smc' and params['observer'] == 'none'
    assert params['mode'] == 'lockstep' and params['use_sim_time'] == 'true'
    assert params['seed'] == '7' and params['duration'] == '3.5'
    assert params['hold_s'] == '1.0' and params['expect_recorder'] == 'true'
    assert params['stats_file'] == str(tmp_path / 'o' / 'stats' / 'sim_node.json')
    assert rest[-2:] == ['-r', '__ns:=/uav2']
    rec = g.node_argv('recorder_node')
    assert f'output:={tmp_path / "o" / "bag"}' in rec
    # every params file is valid ROS 2 parameter YAML, doubles written as doubles
    for f in (ROOT / 'config' / 'nodes').glob('*.yaml'):
        data = yaml.safe_load(f.read_text())
        assert list(data) == ['/**'] and 'ros__parameters' in data['/**'], f
        for key, value in data['/**']['ros__parameters'].items():
            if key.endswith('_s'):
                assert isinstance(value, float), (f, key)


def test_nodes_talk_udp_unless_the_user_chose_the_transports(tmp_path, monkeypatch):
    """The nodes carry their topics over UDP loopback (the Fast DDS profile of
    topics.fastdds_profile_file): with shared memory, the live nodes' writers blocked on
    the port of a node that was SIGKILLed (test_graph_chaos.py checks the processes)."""
    for var in launcher.FASTDDS_TRANSPORT_VARS:
        monkeypatch.delenv(var, raising=False)
    cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='realtime',
                               out=str(tmp_path / 'o'), domain_id=42)
    env = launcher.Graph(cfg).environment()
    profile = Path(env[topics.FASTDDS_PROFILE_ENV]).read_text()
    assert profile == topics.FASTDDS_PROFILE_XML
    assert ('<defaultUnicastLocatorList>' in profile and '<udpv4>' in profile
            and '<address>127.0.0.1</address>' in profile), profile
    assert 'FASTDDS_BUILTIN_TRANSPORTS' not in env
    for var, value in (('FASTDDS_BUILTIN_TRANSPORTS', 'SHM'),
                       ('FASTRTPS_DEFAULT_PROFILES_FILE', str(tmp_path / 'profiles.xml'))):
        monkeypatch.setenv(var, value)
        env = launcher.Graph(cfg).environment()
        assert env[var] == value
        assert env.get('FASTDDS_BUILTIN_TRANSPORTS') in (None, 'SHM')
        assert var == topics.FASTDDS_PROFILE_ENV or topics.FASTDDS_PROFILE_ENV not in env
        monkeypatch.delenv(var)
    cfg.env = {'FASTDDS_BUILTIN_TRANSPORTS': 'DEFAULT'}
    assert launcher.Graph(cfg).environment()['FASTDDS_BUILTIN_TRANSPORTS'] == 'DEFAULT'


def test_malformed_settings_refused_before_anything_starts(tmp_path, monkeypatch):
    """A mistyped $AFTDO_STALL_TRACE_S (or another numeric setting) is refused by the
    launcher (one message naming it),
    before the run folder exists or a node starts; a valid one reaches the nodes."""
    monkeypatch.setenv('AFTDO_STALL_TRACE_S', '50ms')
    cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='realtime',
                               out=str(tmp_path / 'o'), domain_id=42)
    with pytest.raises(CommandError, match='AFTDO_STALL_TRACE_S'):
        launcher.Graph(cfg)
    assert not (tmp_path / 'o').exists()
    monkeypatch.setenv('AFTDO_STALL_TRACE_S', '0.05')
    assert launcher.Graph(cfg).environment()['AFTDO_STALL_TRACE_S'] == '0.05'
    monkeypatch.delenv('AFTDO_STALL_TRACE_S')
    cfg.env = {'AFTDO_STALL_TRACE_S': '-1'}
    with pytest.raises(CommandError, match='AFTDO_STALL_TRACE_S'):
        launcher.Graph(cfg)
    for name, bad in (('AFTDO_UDP_RCVBUF', '4M'), ('AFTDO_RECORDER_DRAIN', '10ms'),
                      ('AFTDO_RECORDER_NICE', '20')):
        cfg.env = {name: bad}
        with pytest.raises(CommandError, match=name):
            launcher.Graph(cfg)
    assert not (tmp_path / 'o').exists()


def test_fastdds_profile_file_is_shared_and_rewritten_when_wrong(tmp_path):
    """One file per profile content, reused; a file of that name with other content is
    replaced (never half written: os.replace)."""
    a = topics.fastdds_profile_file(str(tmp_path))
    assert topics.fastdds_profile_file(str(tmp_path)) == a
    Path(a).write_text('<dds/>')
    assert topics.fastdds_profile_file(str(tmp_path)) == a
    assert Path(a).read_text() == topics.FASTDDS_PROFILE_XML
    assert sorted(p.name for p in tmp_path.iterdir()) == [Path(a).name]


def test_realtime_no_sim_time(tmp_path):
    g = launcher.Graph(launcher.GraphConfig(scenario='paper_a', mode='realtime',
                                            out=str(tmp_path), record=False))
    assert 'use_sim_time:=false' in g.node_argv('observer_node')
    assert 5 <= g.domain_id <= 95
    assert g.names == list(registry.graph_nodes(registry.DEFAULT_ESTIMATOR))


def test_launch_file_compiles(tmp_path):
    py_compile.compile(str(ROOT / 'launch' / 'aftdo.launch.py'),
                       cfile=str(tmp_path / 'l.pyc'), doraise=True)


def test_run_and_fault_parsers():
    p = build_parser()
    a = p.parse_args(['run', 'paper_b', '--controller', 'aftdo', '--mode', 'realtime',
                      '--seed', '3', '--duration', '2', '--domain-id', '50', '--no-record'])
    assert (a.mode, a.seed, a.duration, a.domain_id, a.no_record) == (
        'realtime', 3, 2.0, 50, True)
    with pytest.raises(SystemExit):
        p.parse_args(['run', 'paper_b'])           # --controller is required
    cases = [
        (['motor', '--index', '1', '--efficiency', '0.0'],
         {'op': 'add', 'fault': {'kind': 'loe', 'motor': 1, 'efficiency': 0.0}}),
        (['motor', '--index', '2', '--efficiency', '0.9', '--at', '4.5', '--id', 'm2'],
         {'op': 'add', 'fault': {'kind': 'loe', 'motor': 2, 'efficiency': 0.9},
          'id': 'm2', 'at': 4.5}),
        (['sensor', '--channel', 'z', '--bias', '0.5'],
         {'op': 'add', 'fault': {'kind': 'sensor_bias', 'channel': 'z', 'value': 0.5}}),
        (['clear', '--all'], {'op': 'clear', 'id': 'all'}),
        (['clear', '--id', 'm2'], {'op': 'clear', 'id': 'm2'}),
    ]
    for argv, expected in cases:
        assert fault_cmd.build_command(p.parse_args(['fault'] + argv)) == expected


@pytest.mark.parametrize('doc_path', ['docs/nodes.md', 'README.md'])
def test_docs_ros2_topic_pub_line_is_the_cli_json(doc_path):
    doc = (ROOT / doc_path).read_text()
    line = next(s.strip() for s in doc.splitlines()
                if s.strip().startswith('ros2 topic pub --once') and 'fault/command' in s)
    argv = shlex.split(line)
    # ros2 topic pub's own options: the message must not be lost when the publisher leaves
    import argparse
    pub = argparse.ArgumentParser()
    pub.add_argument('--once', action='store_true')
    pub.add_argument('-w', '--wait-matching-subscriptions', type=int)
    pub.add_argument('--keep-alive', type=float)
    pub.add_argument('topic')
    pub.add_argument('type')
    pub.add_argument('values')
    opts = pub.parse_args(argv[3:])
    assert argv[:3] == ['ros2', 'topic', 'pub'] and opts.once
    assert (opts.topic, opts.type) == ('fault/command', 'std_msgs/msg/String')
    assert opts.wait_matching_subscriptions >= 1 and opts.keep_alive >= 1.0
    data = yaml.safe_load(opts.values)['data']
    args = build_parser().parse_args(['fault', 'motor', '--index', '1', '--efficiency', '0.0'])
    assert json.loads(data) == fault_cmd.build_command(args)
    assert 'aftdo fault motor --index 1 --efficiency 0.0' in doc


def test_fault_cli_without_injector_is_a_timeout_exit_1():
    """No injector answering is a timeout: exit 1 (failed), as the README's table says for
    every command; --json gives the reason as one JSON line."""
    exe = Path(sys.executable).parent / 'aftdo'
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str((int(os.environ['ROS_DOMAIN_ID']) + 1) % 96 or 5)
    res = subprocess.run([str(exe), 'fault', '--timeout', '1.0', 'clear', '--all'],
                         capture_output=True, text=True, timeout=60, env=env)
    assert res.returncode == 1
    assert 'no fault_injector_node answered' in res.stderr
    assert f'domain {env["ROS_DOMAIN_ID"]}, namespace /' in res.stderr
    res = subprocess.run([str(exe), 'fault', '--json', '--timeout', '1.0', '--namespace',
                          'uav3', 'clear', '--all'],
                         capture_output=True, text=True, timeout=60, env=env)
    assert res.returncode == 1
    lines = res.stdout.splitlines()
    assert len(lines) == 1
    reply = json.loads(lines[0])
    assert reply['ok'] is False and reply['exit_code'] == 1 and reply['outcome'] == 'failed'
    assert reply['domain_id'] == int(env['ROS_DOMAIN_ID']) and reply['namespace'] == '/uav3'
    assert 'no fault_injector_node answered' in reply['error']


@pytest.mark.graph
@pytest.mark.slow
def test_aftdo_run_end_to_end(tmp_path):
    exe = Path(sys.executable).parent / 'aftdo'
    out = tmp_path / 'r'
    domain = graph_util.fresh_domain()
    res = subprocess.run([str(exe), 'run', 'paper_b', '--controller', 'aftdo', '--duration',
                          '1.0', '--out', str(out), '--domain-id', str(domain),
                          '--json', '--timeout', '100'],
                         capture_output=True, text=True, timeout=150)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary['ok'] and summary['sim_time_s'] == pytest.approx(1.0)
    assert set(summary['exit_codes'].values()) == {0}
    assert (out / 'bag' / 'metadata.yaml').is_file()
    # stderr is a pipe here: no progress bar (issue 13: quiet when not a terminal), no \r
    assert '\r' not in res.stderr
    # the first line says where the graph runs (a second shell needs it)
    first = res.stderr.splitlines()[0]
    assert first.startswith(f'aftdo run: ROS_DOMAIN_ID={domain} namespace=/: paper_b / aftdo')
    assert summary['domain_id'] == domain and summary['namespace'] == '/'
    assert len(res.stdout.splitlines()) == 1      # --json: one line
    stats = {f.stem: json.loads(f.read_text()) for f in (out / 'stats').glob('*.json')}
    assert stats['attitude_node']['published']['control/motor_cmd'] == 250
    launch = json.loads((out / 'launch.json').read_text())
    assert launch['sigkilled'] == [] and launch['failed'] == []
    assert (launch['domain_id'], launch['namespace'], launch['state']) == (domain, '', 'finished')


@pytest.mark.graph
@pytest.mark.slow
def test_failing_node_fails_the_run(tmp_path):
    # stale_periods=0 is outside the parameter's integer range: observer_node exits non-zero
    cfg = launcher.GraphConfig(scenario='paper_b', duration=1.0, out=str(tmp_path / 'f'),
                               domain_id=graph_util.fresh_domain(), record=False,
                               params={'observer_node': {'stale_periods': 0}})
    res = launcher.run_graph(cfg, timeout=100.0)
    assert not res.ok
    assert res.codes['observer_node'] not in (0, None)
    assert 'observer_node' in res.failed
    assert all(c is not None for c in res.codes.values())
    log = (tmp_path / 'f' / 'logs' / 'observer_node.log').read_text()
    assert 'stale_periods' in log and 'Traceback' not in log
    assert res.codes['observer_node'] == 2


_HANGER = '''
import json, signal, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
with open(sys.argv[1], 'w') as fh:
    json.dump({'closed': sys.argv[2] == 'closed', 'published': {}}, fh)
print('ready', flush=True)
time.sleep(60)
'''


def test_a_node_that_hangs_after_writing_all_its_output_does_not_fail_the_run(tmp_path):
    """stop(): a node whose final stats are written ('closed') and which then needs SIGKILL
    (a DDS teardown that hung) is reported in teardown_hung, not in failed; one that
    had not closed is a failure."""
    cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='lockstep',
                               out=str(tmp_path / 'o'), domain_id=42, record=False)
    graph = launcher.Graph(cfg)
    stats = graph.out / 'stats'
    stats.mkdir(parents=True)
    for name, state in (('position_node', 'closed'), ('observer_node', 'open')):
        p = subprocess.Popen([sys.executable, '-c', _HANGER, str(stats / f'{name}.json'),
                              state], stdout=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == 'ready'
        graph.procs[name] = p
    codes = graph.stop(drain_s=0.0, sigint_timeout=0.3, sigterm_timeout=0.3)
    assert codes == {'position_node': -9, 'observer_node': -9}
    assert graph.teardown_hung == ['position_node']
    assert graph.failed == ['observer_node']
    summary = json.loads((graph.out / 'launch.json').read_text())
    assert summary['teardown_hung'] == ['position_node']
    assert summary['failed'] == ['observer_node']
