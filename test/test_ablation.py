"""The ablation (docs/ablation.md): cells flown from runs, sentences that follow the numbers,
``aftdo compare --offline --ablation`` end to end, bad input and --help."""
import json

import pytest

from aftdo_ros import cli
from aftdo_ros.analysis import ablation as ab
from aftdo_ros.analysis import seeds as bm
from aftdo_ros.comparison import compare
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.registry import CONTROLLERS, DEFAULT_OBSERVER

from test_compare import early_fault_scenario


def test_configurations_cover_every_law_observer_estimator_noise():
    cells = ab.configurations()
    pairs = sorted({(c[0], c[1]) for c in cells})
    assert {c[0] for c in cells} == set(CONTROLLERS)
    for law in CONTROLLERS:
        obs = {o for (lw, o) in pairs if lw == law}
        assert obs == {DEFAULT_OBSERVER[law], 'aftdo', 'none'}
    # 5 laws: aftdo {aftdo, none}, adrc {eso, aftdo, none}, the others {none, aftdo}
    assert len(pairs) == 2 * len(CONTROLLERS) + 1
    assert len(cells) == len(pairs) * len(ab.ESTIMATORS) * len(ab.NOISE_SCALES)
    assert len(set(cells)) == len(cells)
    with pytest.raises(ConfigError, match='ablation'):
        ab.configurations(['nope'])
    with pytest.raises(ConfigError, match='ablation'):
        ab.configurations(['pid'], observers=('own', 'kalman'))


def _fake_runner(value_of):
    """A stand-in for ``seeds.run_configs``: metrics made from the configuration."""
    calls = []

    def run(scenario, configs, seeds, **kw):
        calls.append((scenario, list(configs), list(seeds)))
        return {c: [{'seed': s, 'overshoot_pct': value_of(c, s), 'fault_response_pct':
                     2 * value_of(c, s), 'final_error_z_m': -0.01 * s,
                     'estimation_error_pct': None if c[1] == 'none' else 3.0,
                     'loss_of_control': c[0] == 'pid' and s == 2} for s in seeds]
                for c in configs}
    return run, calls


def test_table_is_computed_from_the_runs(monkeypatch):
    """Replace the run function: the cells follow what it returns, seed by seed."""
    run, calls = _fake_runner(lambda c, s: (1.0 if c[0] == 'aftdo' else 2.0) * s * c[3])
    monkeypatch.setattr(bm, 'run_configs', run)
    res = ab.run_ablation('paper_b', [1, 2, 3], laws=('aftdo', 'pid'))
    assert calls == [('paper_b', ab.configurations(('aftdo', 'pid')), [1, 2, 3])]
    cells = res['cells']
    assert res['n_runs'] == len(cells) * 3 == 4 * 2 * 2 * 3
    assert cells[('aftdo', 'aftdo', 'shared', 1.0)]['overshoot_pct']['median'] == 2.0
    assert cells[('pid', 'none', 'none', 2.0)]['overshoot_pct']['median'] == 8.0
    assert cells[('pid', 'none', 'none', 2.0)]['fault_response_pct']['median'] == 16.0
    assert cells[('pid', 'none', 'shared', 1.0)]['steady_error_m']['median'] == \
        pytest.approx(0.02)
    assert cells[('pid', 'none', 'shared', 1.0)]['estimation_error_pct']['n'] == 0
    assert cells[('pid', 'aftdo', 'shared', 1.0)]['loss_of_control'] == 1
    assert cells[('aftdo', 'aftdo', 'shared', 1.0)]['loss_of_control'] == 0
    # other runs, other table
    run2, _ = _fake_runner(lambda c, s: 5.0)
    monkeypatch.setattr(bm, 'run_configs', run2)
    res2 = ab.run_ablation('paper_b', [1, 2, 3], laws=('aftdo', 'pid'))
    assert res2['cells'][('pid', 'none', 'none', 2.0)]['overshoot_pct']['median'] == 5.0
    with pytest.raises(ConfigError, match='seeds'):
        ab.run_ablation('paper_b', [], laws=('aftdo',))


def _cells(values: dict, laws=('aftdo', 'adrc'), k=1.0, lost=None):
    """Synthetic cells: ``values[(law, observer, estimator)]`` = (overshoot, fault response)."""
    out = {}
    for (law, obs, est), (ov, fr) in values.items():
        out[(law, obs, est, k)] = {
            'overshoot_pct': {'median': ov}, 'fault_response_pct': {'median': fr},
            'estimation_error_pct': {'median': None if obs == 'none' else 2.0},
            'runs': 10, 'loss_of_control': (lost or {}).get((law, obs, est), 0)}
    return out


BASE = {('aftdo', 'aftdo', 'shared'): (1.0, 1.0), ('aftdo', 'aftdo', 'none'): (1.0, 1.0),
        ('adrc', 'eso', 'none'): (1.0, 1.0), ('adrc', 'eso', 'shared'): (1.0, 1.0),
        ('adrc', 'aftdo', 'shared'): (1.0, 1.0)}


def _text(cells, laws=('aftdo', 'adrc')):
    return ' '.join(ab.sentences(cells, laws, [1.0])['x1'])


def test_sentences_equal_medians_read_within():
    text = _text(_cells(BASE))
    assert 'no component carries a difference' in text
    assert 'carries it' not in text
    assert "AFTDO-FTC's law in place of ADRC's leaves the overshoot within 0.0 %" in text
    assert 'Loss of control: none in the 50 runs at noise x1.' in text


@pytest.mark.parametrize('carrier', ['law', 'observer', 'estimator'])
def test_sentences_name_the_component_that_carries_the_result(carrier):
    """Each component in turn made to carry the whole gap (ADRC 2.0 -> AFTDO-FTC 1.0)."""
    v = dict(BASE)
    # the path: (adrc, eso, none) -> est -> (adrc, eso, shared) -> obs -> (adrc, aftdo,
    # shared) -> law -> (aftdo, aftdo, shared) = 1.0
    steps = {'estimator': (2.0, 1.0, 1.0), 'observer': (2.0, 2.0, 1.0),
             'law': (2.0, 2.0, 2.0)}[carrier]
    v[('adrc', 'eso', 'none')] = (steps[0], steps[0])
    v[('adrc', 'eso', 'shared')] = (steps[1], steps[1])
    v[('adrc', 'aftdo', 'shared')] = (steps[2], steps[2])
    text = _text(_cells(v))
    assert f'the {carrier} carries it' in text
    assert 'the scheme lowers the overshoot by 50 % (2 -> 1)' in text
    assert f'the {carrier} 100 %' in text
    for other in {'law', 'observer', 'estimator'} - {carrier}:
        assert f'the {other} carries it' not in text
        assert f'the {other} 0 %' in text
    fair = [s for s in ab.sentences(_cells(v), ('aftdo', 'adrc'), [1.0])['x1']
            if s.startswith('Result (same estimate): ') and 'the overshoot' in s]
    assert len(fair) == 1 and 'both with the shared estimator' in fair[0]
    if carrier == 'estimator':     # with the same estimate there is no gap left
        assert 'no component carries a difference' in fair[0]
    else:
        assert f'the {carrier} carries it' in fair[0] and 'estimator' not in \
            fair[0].split(';')[1]


def test_sentences_follow_the_numbers_when_the_scheme_is_worse():
    v = dict(BASE)
    v[('aftdo', 'aftdo', 'shared')] = (1.5, 1.0)    # the AFTDO law 50 % worse on overshoot
    text = _text(_cells(v))
    assert 'the scheme raises the overshoot by 50 % (1 -> 1.5)' in text
    assert 'the law carries it' in text
    assert "AFTDO-FTC's law in place of ADRC's raises the overshoot by 50 %" in text
    assert 'the fault response is within 0.0 %' in text
    # a small change stays "within"
    v[('aftdo', 'aftdo', 'shared')] = (1.05, 1.0)
    assert 'leaves the overshoot within 5.0 %' in _text(_cells(v))


def test_sentences_observer_estimator_and_losses():
    v = dict(BASE)
    v[('adrc', 'eso', 'shared')] = (4.0, 4.0)       # ESO -> AFTDO: 4 -> 1
    v[('adrc', 'eso', 'none')] = (2.0, 2.0)         # the estimator raises 2 -> 4
    text = _text(_cells(v, lost={('adrc', 'eso', 'none'): 3}))
    assert ("with ADRC's law and the shared estimator, the AFTDO observer in place of the "
            'ESO observer lowers the overshoot by 75 % (4 -> 1)') in text
    assert ('the shared estimator in place of the raw measurement raises the overshoot by '
            '100 % (2 -> 4)') in text
    assert 'ADRC with the ESO observer and estimator none 3 of 10' in text
    assert '(3 of 50 runs)' in text


def test_change_rule():
    assert ab.change(2.0, 1.0)['verdict'] == 'lowers'
    assert ab.change(2.0, 1.0)['rel_pct'] == -50.0
    assert ab.change(1.0, 1.1)['verdict'] == 'within'
    assert ab.change(1.0, 1.11)['verdict'] == 'raises'
    assert ab.change(1.0, 1.5, equal_pct=60.0)['verdict'] == 'within'
    assert ab.change(None, 1.0) is None
    assert ab.change(0.0, 0.0)['verdict'] == 'within'
    assert ab.change(0.0, 1.0)['verdict'] == 'raises'


@pytest.mark.slow
def test_compare_ablation_end_to_end(tmp_path, capsys):
    """Real runs: ablation.json, the report section, observers.json referenced, and a cell's
    per-seed metrics equal to ``aftdo sim --json`` of that configuration."""
    scen = early_fault_scenario(tmp_path, t_f=1.5)
    out = tmp_path / 'cmp'
    res = compare(str(scen), 'aftdo', out, offline=True, duration=3.0, seeds=2,
                  ablation=True, ablation_laws=['aftdo', 'adrc'])
    assert res.ablation == out / 'ablation.json'
    data = json.loads(res.ablation.read_text())
    assert (out / 'observers.json').exists()
    assert data['observer_table']['file'] == 'observers.json'
    assert data['seeds'] == [1, 2] and data['laws'] == ['aftdo', 'adrc']
    assert data['n_runs'] == len(data['cells']) * 2 == (2 + 3) * 2 * 2 * 2
    ids = {c['id'] for c in data['cells']}
    assert 'adrc/aftdo/shared/x2' in ids and 'aftdo/none/none/x1' in ids
    report = (out / 'report.md').read_text()
    assert '## Ablation: law x observer x estimator' in report
    assert 'observers.json' in report and 'docs/ablation.md' in report
    for line in data['sentences']['x1'] + data['sentences']['x2']:
        assert line in report
    assert any('On common data (observers.json' in s for s in data['sentences']['common'])

    capsys.readouterr()
    rc = cli.main(['sim', str(scen), '--controller', 'adrc', '--observer', 'aftdo',
                   '--estimator', 'shared', '--noise-scale', '2', '--seed', '2',
                   '--duration', '3', '--json', '--no-progress'])
    assert rc in (0, 3)
    direct = json.loads(capsys.readouterr().out)
    cell = data['per_seed']['adrc/aftdo/shared/x2'][1]
    assert cell['seed'] == direct['seed'] == 2
    assert direct['observer'] == cell['observer'] == 'aftdo'
    assert direct['estimator'] == cell['estimator']
    for key in ('overshoot_pct', 'fault_response_pct', 'final_error_z_m',
                'estimation_error_pct', 'control_variation_rad_s', 'loss_of_control'):
        assert cell[key] == direct[key], key
    row = next(c for c in data['cells'] if c['id'] == 'adrc/aftdo/shared/x2')
    vals = sorted(m['overshoot_pct'] for m in data['per_seed']['adrc/aftdo/shared/x2'])
    assert row['metrics']['overshoot_pct']['median'] == pytest.approx(sum(vals) / 2)


def test_ablation_needs_offline_and_seeds(tmp_path, capsys):
    out = tmp_path / 'x'
    assert cli.main(['compare', 'paper_b', '--ablation', '--out', str(out)]) == 2
    err = capsys.readouterr().err
    assert 'ablation' in err and '--offline' in err and 'Traceback' not in err
    assert not out.exists()
    assert cli.main(['compare', 'paper_b', '--offline', '--ablation', '--seeds', '0',
                     '--out', str(out)]) == 2
    assert '--seeds N with N >= 1' in capsys.readouterr().err
    assert not out.exists()
    with pytest.raises(ConfigError, match='ablation'):
        compare('paper_b', 'aftdo', out, offline=True, seeds=2, ablation=True,
                ablation_laws=['nope'])


def test_compare_help_lists_ablation(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(['compare', '--help'])
    assert exc.value.code == 0
    text = ' '.join(capsys.readouterr().out.split())
    assert '--ablation' in text and 'with --offline' in text and 'ablation.json' in text


def test_sentences_say_when_the_law_ignores_the_estimate_and_when_the_baseline_was_lost():
    v = {('aftdo', 'aftdo', 'shared'): (1.0, 1.0), ('pid', 'none', 'none'): (3.0, 3.0),
         ('pid', 'none', 'shared'): (2.0, 2.0), ('pid', 'aftdo', 'shared'): (2.0, 2.0)}
    cells = _cells(v, lost={('pid', 'none', 'none'): 4})
    text = _text(cells, laws=('aftdo', 'pid'))
    assert ("the AFTDO observer in place of no observer leaves the overshoot within 0.0 % "
            "(2 -> 2) and leaves the fault response within 0.0 % (2 -> 2): the same medians "
            "of every metric of the flight, PID's law does not act on the estimate") in text
    assert 'PID with no observer and estimator none lost control in 4 of 10 runs' in text
    cells[('pid', 'aftdo', 'shared', 1.0)]['overshoot_pct']['median'] = 1.5
    assert 'does not act on the estimate' not in _text(cells, laws=('aftdo', 'pid'))
