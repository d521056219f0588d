"""aftdo report: report.md tables equal compute_metrics of the bags; figures are real PNGs."""
import json
import struct

import numpy as np
import pytest

from aftdo_ros import cli
from aftdo_ros.recording.offline import write_bag
from aftdo_ros.core.metrics import compute_metrics
from aftdo_ros.analysis.paper import PAPER_TABLE3
from aftdo_ros.analysis.report import fmt, TABLE_COLUMNS
from aftdo_ros.analysis.rundata import load_run
from aftdo_ros.core.run import RunData

DT = 0.004
T_F = 2.0
FIGURES = ('disturbance', 'position', 'altitude', 'attitude', 'errors', 'motors')


def hover_run(controller, scenario, a, tau, with_dhat, seed):
    """Hover at 5 m; after T_F an exponential altitude error a exp(-(t-T_F)/tau)."""
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(0.0, 6.0 + DT / 2, DT), 9)
    n = t.size
    err = np.where(t >= T_F, a * np.exp(-(t - T_F) / tau), 0.0)
    pos = np.zeros((n, 3))
    pos[:, 2] = 5.0 + err
    ref = np.zeros((n, 3))
    ref[:, 2] = 5.0
    d_true = np.zeros((n, 6))
    d_true[t >= T_F, 2] = -0.9
    d_true[t >= T_F, 3] = 0.4
    eul = 0.01 * rng.normal(size=(n, 3))
    return RunData(
        t=t, pos_true=pos, vel_true=np.zeros((n, 3)), euler_true=eul, pos_meas=pos,
        euler_meas=eul, pos_ref=ref, d_true=d_true,
        d_hat=d_true + 0.01 * rng.normal(size=(n, 6)) if with_dhat else None,
        motor_cmd=np.full((n, 4), 450.0) + rng.normal(size=(n, 4)),
        rotor_speed=np.full((n, 4), 450.0),
        fault_events=[{'t': T_F, 'faults': [{'kind': 'loe', 'motor': 2, 'efficiency': 0.9,
                                             'start': T_F}]}],
        info={'controller': controller, 'observer': 'aftdo' if with_dhat else 'none',
              'scenario': scenario, 'preset': 'realistic', 'seed': 1,
              'limits': {'omega_min': 0.0, 'omega_max': 900.0}},
        euler_des=np.zeros((n, 3)), thrust_sp=np.full(n, 19.6))


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n', f'{path.name} is not a PNG'
    assert data[12:16] == b'IHDR'
    width, height = struct.unpack('>II', data[16:24])
    return width, height, len(data)


def table_rows(md, header_start):
    """Cells of the markdown table whose header row starts with header_start."""
    lines = md.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(header_start))
    rows = []
    for ln in lines[i + 2:]:
        if not ln.startswith('|'):
            break
        rows.append([c.strip() for c in ln.strip('|').split('|')])
    return rows


@pytest.fixture(scope='module')
def paper_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    return [write_bag(root / 'aftdo', hover_run('aftdo', 'paper_b', 0.2, 0.4, True, 1)),
            write_bag(root / 'smc', hover_run('smc', 'paper_b', 0.5, 1.5, False, 2))]


@pytest.fixture(scope='module')
def paper_report(paper_bags, tmp_path_factory):
    out = tmp_path_factory.mktemp('rep')
    assert cli.main(['report', *map(str, paper_bags), '--out', str(out)]) == 0
    return out


def test_report_tables_equal_compute_metrics(paper_bags, paper_report):
    out = paper_report
    md = (out / 'report.md').read_text()
    expected = [compute_metrics(load_run(b)) for b in paper_bags]
    rows = table_rows(md, '| run | controller | observer | overshoot %')
    assert len(rows) == 2
    for row, m in zip(rows, expected):
        assert row[0] == m['controller']
        for cell, (key, _, dec) in zip(row[3:], TABLE_COLUMNS):
            none = 'not recovered' if key.startswith('recovery') else (
                'no' if key == 'loss_of_control_time_s' else 'n/a')
            assert cell == fmt(m[key], dec, none), key
    # The hand-computed values behind those cells (a exp(-s/tau) on a 5 m hover).
    assert expected[0]['overshoot_pct'] == pytest.approx(0.2 / 5 * 100)
    assert expected[0]['recovery_time_s'] == pytest.approx(0.4 * np.log(0.2 / 0.05), abs=DT)
    assert expected[1]['recovery_time_s'] == pytest.approx(1.5 * np.log(0.5 / 0.05), abs=DT)
    assert expected[1]['estimation_error_pct'] is None
    # metrics.json holds exactly those dicts.
    assert json.loads((out / 'metrics.json').read_text()) == expected
    # the runs table names each run's estimator
    runs = table_rows(md, '| run | source | scenario')
    assert [r[6] for r in runs] == [m['estimator'] for m in expected]


def test_report_table3_beside_paper(paper_bags, paper_report):
    md = (paper_report / 'report.md').read_text()
    assert '## Table 3' in md
    rows = table_rows(md, '| run | controller | overshoot % (ours)')
    ours = [compute_metrics(load_run(b)) for b in paper_bags]
    for row, m, key in zip(rows, ours, ('aftdo', 'smc')):
        paper = PAPER_TABLE3[key]
        assert row[1] == paper['name']
        assert row[2] == fmt(m['overshoot_pct'], 2)
        assert row[3] == fmt(paper['overshoot_pct'], 0)
        assert row[4] == fmt(m['estimation_error_pct'], 2)
        assert row[5] == fmt(paper['estimation_error_pct'], 0)
        assert row[6] == fmt(m['recovery_time_s'], 2)
        assert row[7].startswith(f'{paper["recovery_time_abs_s"] - 8.5:.1f}')
    assert rows[0][7] == '1.9 (10.4 abs.)' and rows[1][7] == '3.1 (11.6 abs.)'
    assert rows[1][4] == 'n/a'  # SMC has no estimator


def test_report_figures_are_pngs(paper_report):
    out = paper_report
    md = (out / 'report.md').read_text()
    for name in FIGURES:
        path = out / f'{name}.png'
        width, height, size = png_size(path)
        assert 600 <= width <= 2000 and 300 <= height <= 1500, (name, width, height)
        assert size > 15_000, (name, size)  # has content, not a blank canvas
        assert f'![{name}]({name}.png)' in md


def test_report_without_paper_scenario(tmp_path):
    run = hover_run('pid', 'sensor_bias', 0.1, 0.3, False, 3)
    run.pos_meas = run.pos_true.copy()
    run.pos_meas[run.t >= T_F, 2] += 0.2   # altitude sensor bias: measured 0.2 m high
    bag = write_bag(tmp_path / 'b', run)
    out = tmp_path / 'rep'
    assert cli.main(['report', str(bag), '--out', str(out), '--title', 'PID']) == 0
    md = (out / 'report.md').read_text()
    assert md.startswith('# PID')
    assert 'Table 3' not in md
    assert 'measured and true altitude disagree' in md
    assert 'sees z - z_ref = +0.200 m, the true error is +0.000 m' in md
    assert (out / 'disturbance.png').is_file()


def test_report_missing_bag_is_an_error(tmp_path, capsys):
    assert cli.main(['report', str(tmp_path / 'nope'), '--out', str(tmp_path / 'r')]) == 2
    assert 'not found' in capsys.readouterr().err


def test_disturbance_figure_has_a_panel_per_controller():
    """One column per run (controller) and one row per faulted channel: each panel holds
    only its own run's estimate (in the run's colour) and truth (black, drawn on top), so
    a noisy estimate of one controller cannot cover another's curves."""
    from aftdo_ros.analysis.plots import disturbance_figure, pyplot
    runs = [hover_run('aftdo', 'paper_b', 0.2, 0.4, True, 1),
            hover_run('adrc', 'paper_b', 0.3, 0.4, True, 2),
            hover_run('smc', 'paper_b', 0.5, 1.5, False, 3)]
    runs[1].d_hat = runs[1].d_true + 2.0 * np.random.default_rng(5).normal(size=(runs[1].n, 6))
    metrics = [compute_metrics(r) for r in runs]
    fig, axes, tf = disturbance_figure(runs, metrics)
    try:
        assert tf == pytest.approx(T_F)
        chans = sorted({c for m in metrics for c in m['estimation_channels']})
        assert axes.shape == (len(chans), 3) and len(chans) >= 1
        for col, name in enumerate(('aftdo', 'adrc', 'smc')):
            assert axes[0, col].get_title() == name
            for row in range(axes.shape[0]):
                lines = axes[row, col].get_lines()
                labels = [ln.get_label() for ln in lines]
                assert labels.count('truth') == 1
                assert labels.count('estimate') == (0 if name == 'smc' else 1)
                truth = lines[labels.index('truth')]
                if name != 'smc':
                    est = lines[labels.index('estimate')]
                    assert truth.get_zorder() > est.get_zorder() and est.get_alpha() < 1.0
        # the noisy ADRC estimate widens only its own panels
        lo_a, hi_a = axes[0, 0].get_ylim()
        lo_b, hi_b = axes[0, 1].get_ylim()
        assert hi_b - lo_b > 5 * (hi_a - lo_a)
    finally:
        pyplot().close(fig)
