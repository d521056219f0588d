"""The observer table on common data (analysis.observer_table) and the estimator replay
(analysis.nees) on recorded offline flights."""
import json

import numpy as np
import pytest

from aftdo_ros.analysis.observer_table import (observer_table, replay_observer, table_lines,
                                               write_observers_json)
from aftdo_ros.core.metrics import estimation_error
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate


@pytest.fixture(scope='module')
def flight():
    sc = load_scenario('paper_b', duration=12.0)
    return sc, simulate(sc, 'aftdo')


def test_replay_reproduces_the_recorded_estimate(flight):
    """The flight's own observer replayed on its recorded streams gives its recorded
    d_hat bit for bit: the table scores observers on exactly the data that was flown."""
    sc, run = flight
    d = replay_observer(sc, 'aftdo', run.t, run.y, run.motor_cmd)
    np.testing.assert_array_equal(d, run.d_hat)


def test_observer_table_rows_from_replays(flight, tmp_path):
    """Each row is the docs/metrics.md estimation error of its replay; the ESO,
    corrected on the measured velocity (docs/observers.md#eso), is no noisier than the
    AFTDO from the benchmark noise alone (an ESO that differentiated the angle was
    more than 10 times noisier); observers.json round-trips."""
    sc, run = flight
    table = observer_table(sc, run, observers=('aftdo', 'eso'), inputs=('raw', 'estimated'))
    rows = {(r['observer'], r['input']): r for r in table['rows']}
    assert set(rows) == {('aftdo', 'raw'), ('aftdo', 'estimated'), ('eso', 'raw'),
                         ('eso', 'estimated')}
    from dataclasses import replace
    d_eso = replay_observer(sc, 'eso', run.t, run.y, run.motor_cmd)
    ref = estimation_error(replace(run, d_hat=d_eso), 8.5)
    assert rows[('eso', 'raw')]['steady_pct'] == pytest.approx(ref['pct'])
    assert rows[('aftdo', 'raw')]['steady_pct'] == pytest.approx(
        estimation_error(run, 8.5)['pct'])
    a, e = rows[('aftdo', 'raw')]['noise_std'], rows[('eso', 'raw')]['noise_std']
    assert 0.0 < e['roll'] < 2.0 * a['roll']
    assert 0.0 < e['z'] < 2.0 * a['z']
    assert all(len(r['t63_s']) == 6 for r in rows.values())
    path = write_observers_json(table, tmp_path)
    assert json.loads(path.read_text())['rows'][0]['observer'] == 'aftdo'
    text = '\n'.join(table_lines(table))
    assert '## Observers on common data' in text and '| eso | raw |' in text


def test_noise_std_is_zero_without_noise():
    """With the sensor noise off the recorded and the noise-free measurement are the same
    before the fault, so the noise std of every estimate is 0."""
    sc = load_scenario('paper_b', duration=10.0, noise_scale=0.0)
    run = simulate(sc, 'aftdo')
    table = observer_table(sc, run, observers=('aftdo', 'ndo'))
    for r in table['rows']:
        assert max(r['noise_std'].values()) < 1e-9


def test_estimation_replay_nees_matches_an_independent_replay():
    """analysis.nees.replay gives the NEES of test_estimation's own replay."""
    from aftdo_ros.analysis.nees import nees_summary, no_fault_scenario, replay
    from test_estimation import replay_nees
    sc = no_fault_scenario(seed=2, duration=6.0)
    run = simulate(sc, 'smc')
    rep = replay(sc, run)
    nt, na = replay_nees(sc, run, t0=2.0)
    sel = rep['t'] >= 2.0
    np.testing.assert_allclose(rep['nees_pv'][sel], nt, rtol=1e-9)
    np.testing.assert_allclose(rep['nees_att'][sel], na, rtol=1e-9)
    s = nees_summary(rep)
    assert s['pv']['dof'] == 6 and 0.0 < s['pv']['inside'] <= 1.0
    # the estimate is better than the raw measurement it was given
    assert (np.std(rep['err'][sel, :6], axis=0) < np.std(rep['raw_err'][sel, :6], axis=0)).all()


def test_early_fault_noise_window():
    """A fault at 1.5 s: the noise window starts at t_f / 2 (not after the fault)."""
    import yaml
    from aftdo_ros.core.paths import config_dir
    from aftdo_ros.core.scenario import scenario_from_dict
    data = yaml.safe_load((config_dir() / 'scenarios' / 'paper_b.yaml').read_text())
    for f in data['faults']:
        f['start'] = 1.5
    sc = scenario_from_dict(data, name='paper_b', duration=4.0)
    run = simulate(sc, 'aftdo')
    assert run.fault_time == pytest.approx(1.5)
    table = observer_table(sc, run, observers=('aftdo',))
    assert table['noise_window_s'] == [0.75, 1.5]
    assert table['rows'][0]['noise_std']['z'] > 0.0
    assert '[0.75 s, t_f)' in '\n'.join(table_lines(table))
