"""``aftdo fault`` finds the graph: ``--run DIR``, ``--namespace`` (hidden ``--ns``), ``--json``.

Unit tests of the target resolution (no ROS), the option names of every
subcommand, and a graph test: ``aftdo run`` (realtime) in one process, ``aftdo
fault --run DIR motor --index 1 --efficiency 0.5`` from a second one whose
environment has no ``ROS_DOMAIN_ID``; the fault is in the run's bag.
"""
import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np
import pytest

from aftdo_ros.cli import build_parser, main
from aftdo_ros.commands.target import read_run_info, resolve_target
import graph_util

AFTDO = str(Path(sys.executable).parent / 'aftdo')


def _subparsers(parser, path=()):
    """Yield ``(path, parser)`` of every (sub)parser of the CLI."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _subparsers(sub, path + (name,))


def test_namespace_is_spelled_namespace_everywhere():
    """No visible ``--ns``; every namespace option is ``--namespace``."""
    seen = []
    for path, parser in _subparsers(build_parser()):
        for action in parser._actions:
            for opt in action.option_strings:
                if 'ns' == opt.lstrip('-') and action.help != argparse.SUPPRESS:
                    pytest.fail(f'aftdo {" ".join(path)}: {opt} is shown in --help')
            if action.dest == 'namespace' and action.help != argparse.SUPPRESS:
                assert '--namespace' in action.option_strings, path
                seen.append(path)
    assert ('run',) in seen and ('fault',) in seen


def test_ns_is_a_hidden_alias_and_options_work_after_the_kind(capsys):
    parser = build_parser()
    args = parser.parse_args(['fault', '--ns', 'uav1', 'clear', '--all'])
    assert args.namespace == 'uav1'
    args = parser.parse_args(['fault', 'motor', '--index', '1', '--efficiency', '0.5',
                              '--namespace', 'uav2', '--domain-id', '7'])
    assert (args.namespace, args.domain_id, args.run) == ('uav2', '7', None)
    args = parser.parse_args(['fault', '--namespace', 'uav4', 'clear', '--all'])
    assert args.namespace == 'uav4'      # the kind's default does not overwrite it
    with pytest.raises(SystemExit):
        main(['fault', '--help'])
    text = capsys.readouterr().out
    assert '--namespace' in text and '--run DIR' in text and '--json' in text
    assert '--ns ' not in text and '--ns,' not in text


def _ns(**kw):
    base = {'run': None, 'domain_id': None, 'namespace': None}
    base.update(kw)
    return argparse.Namespace(**base)


def test_resolve_target_from_a_run_folder(tmp_path, monkeypatch):
    run = tmp_path / 'r'
    (run / 'bag').mkdir(parents=True)
    (run / 'launch.json').write_text(json.dumps({'domain_id': 23, 'namespace': '/uav2'}))
    monkeypatch.setenv('ROS_DOMAIN_ID', '61')
    assert resolve_target(_ns(run=str(run))) == (23, '/uav2')
    assert resolve_target(_ns(run=str(run / 'bag'))) == (23, '/uav2')   # the bag folder too
    assert resolve_target(_ns()) == (61, '')
    assert resolve_target(_ns(domain_id='9', namespace='uav3/')) == (9, '/uav3')
    monkeypatch.delenv('ROS_DOMAIN_ID')
    assert resolve_target(_ns()) == (0, '')
    assert read_run_info(run)['domain_id'] == 23


@pytest.mark.parametrize('argv, needle', [
    (['--run', '{empty}'], 'holds no launch.json'),
    (['--run', '{missing}'], 'is not a folder'),
    (['--run', '{bad}'], 'is not JSON'),
    (['--run', '{nodomain}'], 'has no domain_id'),
    (['--run', '{range}'], 'not in 0..101'),
    (['--run', '{good}', '--domain-id', '3'], 'not both'),
    (['--run', '{good}', '--namespace', 'x'], 'not both'),
    (['--domain-id', 'abc'], 'not an integer'),
])
def test_bad_targets_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    folders = {k: tmp_path / k for k in ('empty', 'bad', 'nodomain', 'range', 'good')}
    for f in folders.values():
        f.mkdir()
    (folders['bad'] / 'launch.json').write_text('{not json')
    (folders['nodomain'] / 'launch.json').write_text('{"namespace": ""}')
    (folders['range'] / 'launch.json').write_text('{"domain_id": 500}')
    (folders['good'] / 'launch.json').write_text('{"domain_id": 5}')
    folders['missing'] = tmp_path / 'missing'
    argv = [a.format(**{k: str(v) for k, v in folders.items()}) for a in argv]
    code = main(['fault'] + argv + ['clear', '--all'])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err, err


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.timeout(240)
@pytest.mark.realtime
def test_fault_from_a_second_shell_finds_the_run(tmp_path):
    """``aftdo run`` (realtime) prints its domain and namespace first; ``aftdo fault --run
    DIR motor --index 1 --efficiency 0.5`` from a process without ROS_DOMAIN_ID is applied:
    the injector accepts it and the bag shows motor 1 commanded at half speed after it."""
    # 45 s: the fault is sent from 2 s of sim time on; the run must outlast the second
    # process's start and DDS discovery (a 25 s run ended first in a fresh-clone suite:
    # "no fault_injector_node answered on fault/status within 60 s")
    scenario = graph_util.hover_scenario(tmp_path / 'hover.yaml', 'hover', 45.0)
    out = tmp_path / 'run'
    domain = graph_util.fresh_domain()
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    # composed (the five nodes in one process): the same nodes and topics, a fraction of
    # the CPU of five processes, so the realtime run keeps its pace on a loaded machine
    run = subprocess.Popen([AFTDO, 'run', str(scenario), '--controller', 'aftdo', '--mode',
                            'realtime', '--out', str(out), '--domain-id', str(domain),
                            '--namespace', 'uav7', '--json', '--timeout', '150', '--compose'],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        first = run.stderr.readline()
        assert first.startswith(f'aftdo run: ROS_DOMAIN_ID={domain} namespace=/uav7: '), first
        assert f'aftdo fault --run {out}' in first
        deadline = time.monotonic() + 30
        while not (out / 'launch.json').is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert read_run_info(out)['domain_id'] == domain
        # flying: sim_node rewrites its stats about once per second of sim time
        stats = out / 'stats' / 'sim_node.json'
        while time.monotonic() < deadline + 60 and run.poll() is None:
            try:
                if json.loads(stats.read_text()).get('sim_time_s', 0) >= 2.0:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.2)
        second = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
        res = subprocess.run([AFTDO, 'fault', '--run', str(out), '--timeout', '60', 'motor',
                              '--index', '1', '--efficiency', '0.5', '--id', 'half'],
                             capture_output=True, text=True, timeout=120, env=second)
        assert res.returncode == 0, res.stderr
        reply = json.loads(res.stdout)
        assert reply['ok'] is True and reply['id'] == 'half'
        stdout, stderr = run.communicate(timeout=200)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    summary = json.loads(stdout)
    assert summary['domain_id'] == domain and summary['namespace'] == '/uav7'
    assert summary['exit_code'] in (0, 3), stderr      # half a rotor may cost the hover
    _meta, msgs = graph_util.bag_messages(out / 'bag', [
        f'/uav7/{t}' for t in ('fault/active', 'sim/odom', 'control/motor_cmd', 'sim/motor_cmd')])
    active = [json.loads(m.data) for _t, m in msgs['/uav7/fault/active']]
    applied = [a for a in active if any(f.get('id') == 'half' for f in a['faults'])]
    assert applied, active
    t_fault = applied[0]['t']
    spec = next(f for f in applied[0]['faults'] if f.get('id') == 'half')
    assert json.dumps(spec).count('0.5') >= 1

    # realtime stamps are wall-clock based: sim time = stamp - stamp of tick 0
    t0 = min(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
             for _t, m in msgs['/uav7/sim/odom'])

    def by_stamp(topic):
        return {(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec - t0) * 1e-9:
                np.array(m.velocity) for _t, m in msgs[topic]}
    nominal = by_stamp('/uav7/control/motor_cmd')
    applied_cmd = by_stamp('/uav7/sim/motor_cmd')
    assert t_fault >= 1.0, applied[0]      # sent while flying
    # every tick after the fault: motor 1 gets half its nominal command (until the
    # controller gives the motor up: aftdo isolates it and commands it 0)
    after = [applied_cmd[s][0] / nominal[s][0] for s in applied_cmd
             if s in nominal and s > t_fault + 0.001 and nominal[s][0] > 1.0]
    before = [applied_cmd[s][0] / nominal[s][0] for s in applied_cmd
              if s in nominal and s < t_fault - 0.001]
    assert len(after) >= 3 and len(before) > 100, (t_fault, summary['sim_time_s'])
    assert np.allclose(after, 0.5) and np.allclose(before, 1.0)
    others = [applied_cmd[s][1:] / nominal[s][1:] for s in applied_cmd
              if s in nominal and s > t_fault + 0.001 and min(nominal[s][1:]) > 1.0]
    assert np.allclose(others, 1.0)
