"""aftdo compare end to end: offline path (and the node graph path, marked ros + slow)."""
import json
import math

import pytest

from aftdo_ros import cli
from aftdo_ros.comparison import parse_controllers
from aftdo_ros.core.metrics import compute_metrics
from aftdo_ros.analysis.paper import PAPER_TABLE3
from aftdo_ros.analysis.rundata import load_run
from aftdo_ros.core.errors import ConfigError

# Numeric metrics that must agree between two recordings of the same run.
COMPARED = ('fault_time_s', 'overshoot_pct', 'overshoot_m', 'overshoot_3d_m',
            'estimation_error_pct', 'recovery_time_s', 'recovery_time_0p1_s', 'rms_error_m',
            'rms_error_z_m', 'rms_error_post_fault_m', 'max_tilt_deg',
            'control_effort_rad2_s2', 'saturation_time_s', 'loss_of_control_time_s')


def assert_metrics_close(a, b, rel=0.01, abs_=1e-9):
    for key in COMPARED:
        va, vb = a[key], b[key]
        if va is None or vb is None:
            assert va is vb, (key, va, vb)
        else:
            assert math.isclose(va, vb, rel_tol=rel, abs_tol=abs_), (key, va, vb)
    assert a['loss_of_control'] == b['loss_of_control']
    assert a['estimation_channels'] == b['estimation_channels']


def test_parse_controllers():
    assert parse_controllers('aftdo, smc,adrc') == ['aftdo', 'smc', 'adrc']
    with pytest.raises(ConfigError, match='controllers'):
        parse_controllers('aftdo,foo')
    with pytest.raises(ConfigError, match='twice'):
        parse_controllers('smc,smc')
    with pytest.raises(ConfigError, match='empty'):
        parse_controllers(' , ')


def early_fault_scenario(folder, t_f=2.0):
    """paper_b with its faults moved to t_f (file named paper_b.yaml: still a paper scenario)."""
    import yaml

    from aftdo_ros.core import paths
    data = yaml.safe_load(paths.resolve('scenarios', 'paper_b').read_text())
    for fault in data['faults']:
        fault['start'] = t_f
    path = folder / 'paper_b.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_compare_offline_end_to_end(tmp_path, capsys):
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate

    scen = early_fault_scenario(tmp_path, t_f=2.0)
    out = tmp_path / 'cmp'
    rc = cli.main(['compare', str(scen), '--controllers', 'aftdo,smc', '--offline',
                   '--duration', '4.0', '--seed', '3', '--out', str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    # Progress on stderr, table + report path on stdout.
    assert '[1/2] aftdo: sim t =' in captured.err and '[2/2] smc:' in captured.err
    assert f'report: {out / "report.md"}' in captured.out
    assert 'AFTDO-FTC' in captured.out and 'SMC' in captured.out
    assert '1.9 (10.4 abs.)' in captured.out and '3.1 (11.6 abs.)' in captured.out
    md = (out / 'report.md').read_text()
    assert '## Table 3' in md
    saved = json.loads((out / 'metrics.json').read_text())
    for ctrl, m in zip(('aftdo', 'smc'), saved):
        bag = out / ctrl / 'bag'
        assert (bag / 'metadata.yaml').is_file()
        run = load_run(bag)
        assert run.info['controller'] == ctrl and run.info['seed'] == 3
        assert run.t[-1] == pytest.approx(4.0, abs=0.01) or m['loss_of_control']
        assert compute_metrics(run) == m
        assert m['fault_time_s'] == pytest.approx(2.0)
        assert m['scenario'] == 'paper_b'
        # The bag holds the same run as the simulator's own arrays.
        res = simulate(load_scenario(str(scen), seed=3, duration=4.0), ctrl)
        assert_metrics_close(compute_metrics(res), m, rel=1e-6)
    assert saved[1]['estimation_error_pct'] is None  # SMC: no estimator
    assert PAPER_TABLE3['smc']['name'] in md
    # A second run into the same folder needs --force.
    assert cli.main(['compare', 'paper_b', '--controllers', 'smc', '--offline',
                     '--duration', '0.2', '--out', str(out)]) == 2
    assert 'already exists' in capsys.readouterr().err


@pytest.mark.graph
@pytest.mark.ros
@pytest.mark.slow
def test_compare_graph_matches_offline(tmp_path, capsys):
    """The bag of the lockstep node graph and the offline sim give the same metrics (1 %)."""
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate

    scen = early_fault_scenario(tmp_path, t_f=2.0)
    out = tmp_path / 'graph'
    rc = cli.main(['compare', str(scen), '--controllers', 'aftdo', '--duration', '4.0',
                   '--out', str(out), '--timeout', '120'])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert 'AFTDO-FTC' in captured.out and (out / 'report.md').is_file()
    g = json.loads((out / 'metrics.json').read_text())[0]
    res = simulate(load_scenario(str(scen), duration=4.0), 'aftdo')
    o = compute_metrics(res)
    assert g['controller'] == o['controller'] == 'aftdo'
    assert g['fault_time_s'] == pytest.approx(2.0)
    assert g['estimation_error_pct'] is not None
    assert_metrics_close(g, o, rel=0.01, abs_=1e-3)
    # `aftdo analyze` on the graph's bag agrees too (its run/info may be missing).
    a = compute_metrics(load_run(out / 'aftdo' / 'bag'))
    for key in ('overshoot_pct', 'estimation_error_pct', 'recovery_time_s', 'rms_error_m'):
        assert (a[key] is None and o[key] is None) or math.isclose(
            a[key], o[key], rel_tol=0.01, abs_tol=1e-3), (key, a[key], o[key])


def test_compare_preset_override(tmp_path, capsys):
    out = tmp_path / 'cmp'
    assert cli.main(['compare', 'paper_b', '--controllers', 'pid', '--offline', '--preset',
                     'paper', '--duration', '0.5', '--out', str(out)]) == 0
    assert 'report:' in capsys.readouterr().out
    run = load_run(out / 'pid' / 'bag')
    assert run.info['preset'] == 'paper' and run.info['scenario'] == 'paper_b'
    assert (out / 'paper_b.yaml').is_file()
    with pytest.raises(ConfigError, match='preset'):
        from aftdo_ros.comparison import compare
        compare('paper_b', 'pid', tmp_path / 'bad', offline=True, preset='nope')
    with pytest.raises(ConfigError, match='mode'):
        from aftdo_ros.comparison import compare
        compare('paper_b', 'pid', tmp_path / 'bad', mode='fast')


@pytest.mark.graph
@pytest.mark.ros
@pytest.mark.slow
def test_analyze_run_bag_equals_sim_bag(tmp_path, capsys):
    """`aftdo analyze` on the bags of `aftdo run` and of `aftdo sim --out`: same within 1 %.

    The run is composed (``--compose``: the same messages bit for bit as separate
    processes, test_graph_lockstep.py)."""
    scen = early_fault_scenario(tmp_path, t_f=2.0)
    run_dir = tmp_path / 'run'
    rc = cli.main(['run', str(scen), '--controller', 'adrc', '--duration', '4.0',
                   '--out', str(run_dir), '--timeout', '120', '--compose'])
    assert rc == 0, capsys.readouterr().err
    sim_bag = tmp_path / 'simbag'
    assert cli.main(['sim', str(scen), '--controller', 'adrc', '--duration', '4.0',
                     '--out', str(sim_bag), '--no-progress']) == 0
    capsys.readouterr()
    assert cli.main(['analyze', str(run_dir / 'bag'), str(sim_bag), '--json']) == 0
    graph, offline = json.loads(capsys.readouterr().out)
    assert graph['fault_time_s'] == offline['fault_time_s'] == pytest.approx(2.0)
    assert offline['estimation_error_pct'] is not None  # adrc: ESO estimate
    keys = ('overshoot_pct', 'estimation_error_pct', 'recovery_time_s', 'recovery_time_0p1_s',
            'rms_error_m', 'max_tilt_deg', 'control_effort_rad2_s2')
    for key in keys:
        a, b = graph[key], offline[key]
        assert (a is None and b is None) or math.isclose(a, b, rel_tol=0.01, abs_tol=1e-3), \
            (key, a, b)
