"""One output convention for the ``aftdo`` subcommands (aftdo_ros/commands/output.py).

``--json`` exists on every command that prints results and prints exactly one
line of JSON on stdout; ``--force`` replaces an existing output where a
command refuses one; progress bars stay quiet when stderr is not a terminal
(a log file gets no ``\\r`` lines).
"""
import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

from aftdo_ros.cli import build_parser

AFTDO = str(Path(sys.executable).parent / 'aftdo')
# every command that prints results
JSON_COMMANDS = [['sim'], ['run'], ['analyze'], ['report'], ['compare'], ['campaign'], ['fault'],
                 ['bag', 'info'], ['bag', 'recover'], ['bag', 'export']]


def _subparser(path):
    parser = build_parser()
    for name in path:
        action = next(a for a in parser._actions if a.__class__.__name__ == '_SubParsersAction')
        parser = action.choices[name]
    return parser


@pytest.mark.parametrize('path', JSON_COMMANDS, ids=' '.join)
def test_json_is_a_flag_everywhere(path):
    opts = {o: a for a in _subparser(path)._actions for o in a.option_strings}
    assert '--json' in opts, path
    assert opts['--json'].nargs == 0 and opts['--json'].default is False, path


@pytest.mark.parametrize('path', [['run'], ['sim'], ['compare'], ['bag', 'export']],
                         ids=' '.join)
def test_force_replaces_an_existing_output(path):
    opts = {o for a in _subparser(path)._actions for o in a.option_strings}
    assert '--force' in opts, path


def test_bench_graph_json_is_a_flag():
    import argparse
    from aftdo_ros.bench import graph
    seen = {}

    class Stop(Exception):
        pass

    orig = argparse.ArgumentParser.parse_args

    def capture(self, args=None, namespace=None):
        seen['ns'] = orig(self, args, namespace)
        raise Stop
    argparse.ArgumentParser.parse_args = capture
    try:
        with pytest.raises(Stop):
            graph.main(['--json', '--duration', '1'])
    finally:
        argparse.ArgumentParser.parse_args = orig
    assert seen['ns'].json is True and seen['ns'].json_out is None


def _run(argv, **kw):
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    return subprocess.run([AFTDO] + argv, capture_output=True, text=True, timeout=300,
                          env=env, **kw)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('cli') / 'bag'
    res = _run(['sim', 'paper_b', '--duration', '2', '--out', str(out), '--json'])
    assert res.returncode == 0, res.stderr
    return out, res


def _one_json_line(stdout: str):
    lines = stdout.splitlines()
    assert len(lines) == 1, stdout[:500]
    return json.loads(lines[0])


def test_sim_json_one_line_and_no_progress_bar_off_a_terminal(bag):
    _out, res = bag
    doc = _one_json_line(res.stdout)
    assert doc['controller'] == 'aftdo'
    assert doc['estimator'] == 'shared'       # the default, named in the output
    assert '\r' not in res.stderr and 'tick/s' not in res.stderr


def test_sim_refuses_an_existing_bag_unless_forced(bag):
    out, _res = bag
    res = _run(['sim', 'paper_b', '--duration', '0.2', '--out', str(out)])
    assert res.returncode == 2 and '--force' in res.stderr
    res = _run(['sim', 'paper_b', '--duration', '2', '--out', str(out), '--force', '--json'])
    assert res.returncode == 0, res.stderr
    assert _one_json_line(res.stdout)['bag'] == str(out)


def test_analyze_report_bag_commands_print_one_json_line(bag, tmp_path):
    out, sim = bag
    doc = _one_json_line(_run(['analyze', str(out), '--json']).stdout)
    assert doc['overshoot_pct'] == _one_json_line(sim.stdout)['overshoot_pct']
    rep = _one_json_line(_run(['report', str(out), '--out', str(tmp_path / 'r'),
                               '--json']).stdout)
    assert Path(rep['report']).is_file() and len(rep['metrics']) == 1
    info = _one_json_line(_run(['bag', 'info', str(out), '--json']).stdout)
    assert info['topics']['/sim/odom']['count'] == 500 and info['files'][0]['complete']
    rec = _one_json_line(_run(['bag', 'recover', str(out), '--out', str(tmp_path / 'rec'),
                               '--json']).stdout)
    assert rec['messages'] == info['messages']
    exp = _one_json_line(_run(['bag', 'export', str(out), '--out', str(tmp_path / 't.csv'),
                               '--json']).stdout)
    assert exp['rows'] == 500


def test_compare_json_one_line_table_on_stderr(tmp_path):
    res = _run(['compare', 'paper_b', '--controllers', 'aftdo', '--offline', '--duration',
                '1', '--out', str(tmp_path / 'cmp'), '--json'])
    assert res.returncode == 0, res.stderr
    doc = _one_json_line(res.stdout)
    assert Path(doc['report']).is_file() and doc['failed'] == []
    assert doc['metrics'][0]['controller'] == 'aftdo'
    assert 'AFTDO' in res.stderr or 'aftdo' in res.stderr


@pytest.mark.parametrize('args, message', [
    (['--peer-steps', '-1'], '--peer-steps must be >= 0'),
    (['--repeats', '0'], '--repeats must be >= 1'),
    (['--duration', '0'], '--duration must be > 0'),
    (['--mc-runs', '-5'], '--mc-runs must be >= 0'),
])
def test_bench_sim_refuses_bad_counts(args, message, capsys):
    from aftdo_ros.bench import sim
    with pytest.raises(SystemExit) as exc:
        sim.main(args)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_bench_sim_without_the_peer_prints_no_ratio():
    """``--peer-steps 0`` skips RotorPy (it divided by zero before): our figures, no ratio."""
    out = subprocess.run([AFTDO, 'bench', 'sim', '--duration', '0.2', '--repeats', '1',
                          '--peer-steps', '0', '--mc-runs', '0', '--json'],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    doc = json.loads(out)
    assert doc['ours']['steps_per_s'] > 0
    assert 'steps_per_s_ratio' not in doc and 'skipped' in doc['rotorpy']['error']
