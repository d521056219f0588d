"""``aftdo tune`` and the gains files (docs/tuning.md): the files are the gains that fly,
the procedure is seeded and counted, ``--check`` finds a better neighbour.

The tuning runs here are tiny (one or two training flights of a few seconds, a
budget of a few evaluations) so that the file stays fast; the real tuning of
the shipped files is ``aftdo tune FAMILY --out config/gains/FAMILY.yaml``.
"""
from pathlib import Path

import numpy as np
import pytest
import yaml

from aftdo_ros import cli
from aftdo_ros.core import gainfiles
from aftdo_ros.core.controllers.laws import G, gain_array
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.pipeline import ObserverStage, PositionStage, AttitudeStage
from aftdo_ros.core.registry import CONTROLLERS, DEFAULT_OBSERVER
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate
from aftdo_ros.tuning import objective, optimiser, procedure
from aftdo_ros.tuning.space import BOUND_FACTOR, Space

SHIPPED = gainfiles.gains_dir()
#: one short training flight: the fault (3.3 s) inside the 4.5 s
QUICK = {'scenarios': ('train_loe_one',), 'seeds': (101,), 'duration': 4.5}


def _file(folder: Path, family='aftdo', preset='realistic', gains=None, observers=None,
          observer=None):
    if gains is None:
        gains = {'position': {'k': 7.0}, 'attitude': {'delta': 6.0}}
    content = {'family': family, 'preset': preset,
               'observer': observer or DEFAULT_OBSERVER[family], 'gains': gains,
               'observers': observers or {}, 'provenance': {'note': 'test'}}
    return gainfiles.write(folder / f'{family}.yaml', content)


# ------------------------------------------------------------------ the files fly
@pytest.mark.parametrize('family', CONTROLLERS)
def test_every_shipped_file_is_the_gain_array_a_run_uses(family):
    """A shipped gains file's values are the gain array of the stages of a loaded
    scenario of its preset (paper_b), and its observer parameters the observer's."""
    path = SHIPPED / f'{family}.yaml'
    assert path.is_file(), f'every family ships its tuned gains: {path}'
    data = gainfiles.read(path)
    assert data['family'] == family and data['provenance']['budget'] >= 100
    assert data['provenance']['cost_tuned'] <= data['provenance']['cost_default']
    sc = load_scenario('paper_b', estimator=data['provenance']['training']['estimator'])
    assert sc.params.name == data['preset']
    assert sc.gains_files[family] == str(path)
    assert sc.info()['gains_files'][family] == str(path)
    stages = {'position': PositionStage(sc, family), 'attitude': AttitudeStage(sc, family)}
    for loop, values in data['gains'].items():
        arr = stages[loop].ctrl.gains
        for key, v in values.items():
            col = G['eta'] if key == 'eta_robust' else G[key]
            np.testing.assert_array_equal(arr[:, col], np.broadcast_to(v, 3), err_msg=key)
    own = data['observer']
    if own != 'none' and own in data['observers']:
        obs = ObserverStage(sc, own).observer
        for key, v in data['observers'][own].items():
            np.testing.assert_array_equal(getattr(obs, key), np.broadcast_to(v, 6))


def test_every_family_was_tuned_with_the_same_budget_seed_and_cases():
    prov = [gainfiles.read(SHIPPED / f'{f}.yaml')['provenance'] for f in CONTROLLERS]
    for key in ('budget', 'training', 'cost', 'bound_factor', 'digits'):
        assert all(p[key] == prov[0][key] for p in prov), key
    assert len({p['optimiser']['seed'] for p in prov}) == 1
    assert prov[0]['training']['duration_s'] is None           # the full training flights
    assert prov[0]['training']['scenarios'] == list(objective.TRAINING_SCENARIOS)
    assert prov[0]['cost']['weights'] == objective.WEIGHTS


def test_a_shipped_file_flies_only_with_the_estimator_it_was_tuned_with():
    """The files are tuned on the shared estimate; with the raw measurement
    (``--estimator none``) every family flies its built-in defaults."""
    assert set(load_scenario('paper_b', estimator='shared').gains_files) == set(CONTROLLERS)
    raw = load_scenario('paper_b', estimator='none')
    assert raw.gains_files == {}
    ref = load_scenario('paper_b', estimator='none', shipped_gains=False)
    np.testing.assert_array_equal(PositionStage(raw, 'pid').ctrl.gains,
                                  PositionStage(ref, 'pid').ctrl.gains)


def test_a_file_replaces_the_defaults_and_a_scenario_gain_replaces_the_file(tmp_path):
    _file(tmp_path, observers={'aftdo': {'L_min': [3.0] * 3 + [40.0] * 3,
                                         'L0': [3.0] * 3 + [40.0] * 3}})
    sc = load_scenario('paper_b', gains_dir=tmp_path)
    assert sc.gains_files == {'aftdo': str(tmp_path / 'aftdo.yaml')}
    pos = PositionStage(sc, 'aftdo').ctrl.gains
    att = AttitudeStage(sc, 'aftdo').ctrl.gains
    assert np.all(pos[:, G['k']] == 7.0) and np.all(att[:, G['delta']] == 6.0)
    default = gain_array('position', 'aftdo', {}, preset='realistic')
    assert np.all(pos[:, G['delta']] == default[:, G['delta']])    # not in the file
    np.testing.assert_array_equal(ObserverStage(sc, 'aftdo').observer.L_min,
                                  [3.0] * 3 + [40.0] * 3)
    # the file of aftdo does not reach another family
    assert np.all(PositionStage(sc, 'smc').ctrl.gains[:, G['k']] == default[:, G['k']])
    # a scenario's gains: still override, key by key
    path = tmp_path / 'scen.yaml'
    data = yaml.safe_load((Path(__file__).parents[1] / 'config' / 'scenarios'
                           / 'paper_b.yaml').read_text())
    data['gains'] = {'aftdo': {'position': {'k': 9.0}}}
    path.write_text(yaml.safe_dump(data))
    sc2 = load_scenario(str(path), gains_dir=tmp_path)
    pos2 = PositionStage(sc2, 'aftdo').ctrl.gains
    assert np.all(pos2[:, G['k']] == 9.0)
    assert np.all(AttitudeStage(sc2, 'aftdo').ctrl.gains[:, G['delta']] == 6.0)


def test_no_file_or_another_preset_is_the_built_in_defaults(tmp_path):
    ref = PositionStage(load_scenario('paper_b', shipped_gains=False), 'aftdo').ctrl.gains
    empty = load_scenario('paper_b', gains_dir=tmp_path)
    assert empty.gains_files == {}
    np.testing.assert_array_equal(PositionStage(empty, 'aftdo').ctrl.gains, ref)
    _file(tmp_path, preset='paper')
    other = load_scenario('paper_b', gains_dir=tmp_path)     # realistic: not applied
    assert other.gains_files == {}
    np.testing.assert_array_equal(PositionStage(other, 'aftdo').ctrl.gains, ref)
    paper = load_scenario('paper_b', preset='paper', gains_dir=tmp_path)
    assert np.all(PositionStage(paper, 'aftdo').ctrl.gains[:, G['k']] == 7.0)


def test_a_changed_file_changes_the_run(tmp_path):
    a, b = tmp_path / 'a', tmp_path / 'b'
    a.mkdir()
    b.mkdir()
    _file(a, family='pid', gains={'position': {'kp': 2.0, 'kv': 9.0, 'ki': 4.0}})
    _file(b, family='pid', gains={'position': {'kp': 3.0, 'kv': 9.0, 'ki': 4.0}})
    runs = [simulate(load_scenario('train_loe_one', duration=1.0, gains_dir=d), 'pid')
            for d in (a, a, b)]
    np.testing.assert_array_equal(runs[0].state, runs[1].state)
    assert not np.array_equal(runs[0].state, runs[2].state)


@pytest.mark.parametrize('content, match', [
    ({'family': 'nope', 'preset': 'realistic'}, 'unknown controller'),
    ({'family': 'pid', 'preset': 'realistic', 'extra': 1}, "unknown key 'extra'"),
    ({'family': 'pid'}, 'preset: required'),
    ({'family': 'pid', 'preset': 'realistic', 'gains': {'yaw': {}}}, 'unknown loop'),
    ({'family': 'pid', 'preset': 'realistic', 'gains': {'position': {'kq': 1.0}}},
     'unknown gain'),
    ({'family': 'pid', 'preset': 'realistic', 'gains': {'position': {'kp': -1.0}}},
     '>= 0'),
    ({'family': 'aftdo', 'preset': 'realistic', 'observers': {'eso': {'w_o': 0.0}}},
     'w_o'),
])
def test_a_bad_gains_file_is_one_clear_error(tmp_path, content, match):
    path = tmp_path / f'{content["family"]}.yaml'
    path.write_text(yaml.safe_dump(content))
    with pytest.raises(ConfigError, match=match):
        gainfiles.read(path)


def test_a_shipped_file_of_another_family_is_refused(tmp_path):
    (tmp_path / 'smc.yaml').write_text(yaml.safe_dump({'family': 'pid',
                                                       'preset': 'realistic'}))
    with pytest.raises(ConfigError, match="family: 'pid' in the file of 'smc'"):
        load_scenario('paper_b', gains_dir=tmp_path)


# ------------------------------------------------------------------ the procedure
def test_the_space_is_log_bounds_around_the_built_in_defaults():
    sc = objective.training_cases(**QUICK)[0]
    for family in CONTROLLERS:
        sp = Space(family, DEFAULT_OBSERVER[family], sc)
        assert 4 <= len(sp.params) <= 8
        for p, (lo, hi) in zip(sp.params, sp.bounds):
            assert lo == pytest.approx(-np.log(BOUND_FACTOR))
            assert hi == pytest.approx(np.log(BOUND_FACTOR))
        vals = sp.values(np.zeros(len(sp.params)))
        g, o = sp.sections(vals)
        np.testing.assert_allclose(sp.from_sections(g, o), vals)
    sp = Space('pid', 'none', sc)
    default = gain_array('position', 'pid', {}, preset='realistic')
    ki = sp.params[sp.names.index('position.ki')].default
    assert ki == pytest.approx(default[0, G['ki']])
    assert Space('adrc', 'eso', sc).names[-2:] == ['eso.w_o.translation', 'eso.w_o.rotation']


def test_training_cases_are_disjoint_from_the_benchmark():
    cases = objective.training_cases()
    assert {c.seed for c in cases} == set(objective.TRAINING_SEEDS)
    assert not {c.seed for c in cases} & set(objective.BENCHMARK_SEEDS)
    assert {c.name for c in cases} == set(objective.TRAINING_SCENARIOS)
    assert all(c.name.startswith('train_') and c.estimator == 'shared' for c in cases)
    assert all(c.gains == {} and c.gains_files == {} for c in cases)
    assert sum(c.fault_time is None for c in cases) == len(objective.TRAINING_SEEDS)
    with pytest.raises(ConfigError, match='disjoint'):
        objective.training_cases(seeds=(5, 101))


def test_the_cost_penalises_a_lost_flight_and_command_noise():
    base = {'rms_m': 0.01, 'response_m': 0.02, 'var_rad_s': 10.0, 'sat_s': 0.0,
            'lost': False, 't_lost_s': None}
    j = objective.flight_cost(base, 10.0)
    assert j == pytest.approx(0.01 / 0.02 + 0.02 / 0.01 + 10.0 / 100.0)
    assert objective.flight_cost(dict(base, var_rad_s=80.0), 10.0) > j + 4.0
    assert objective.flight_cost(dict(base, sat_s=0.2), 10.0) == pytest.approx(j + 5.0)
    early = objective.flight_cost(dict(base, lost=True, t_lost_s=1.0), 10.0)
    late = objective.flight_cost(dict(base, lost=True, t_lost_s=9.0), 10.0)
    assert early > late >= 100.0


def test_the_budget_splits_into_evolution_and_pattern_search():
    assert optimiser._plan(1, 6) == (0, 0, 0)
    assert optimiser._plan(10, 6) == (0, 0, 9)
    pop, gens, pattern = optimiser._plan(200, 8)
    assert pop == 16 and 1 + pop * (gens + 1) + pattern == 200 and pattern >= 80


def test_tuning_is_seeded_counted_and_lowers_the_cost():
    """Differential evolution on pid (6 parameters, population 12, 1 generation) plus
    the pattern search: the same seed gives the same file, any number of workers the
    same result, the budget is never exceeded, the result is not worse."""
    budget = 1 + 12 * 2 + 16
    a = procedure.tune_family('pid', budget=budget, seed=3, **QUICK)
    b = procedure.tune_family('pid', budget=budget, seed=3, workers=2, **QUICK)
    pa, pb = a['provenance'], b['provenance']
    assert pa['optimiser']['population'] == 12 and pa['optimiser']['generations'] == 1
    assert a['gains'] == b['gains'] and a['observers'] == b['observers']
    assert pa['cost_tuned'] == pb['cost_tuned'] <= pa['cost_default']
    assert pa['evaluations'] <= budget and pa['budget'] == budget
    assert a['observers'] == {} and set(a['gains']) == {'position', 'attitude'}
    assert pa['training']['seeds'] == [101] and pa['package_version']
    for key in ('date', 'git_commit', 'optimiser', 'parameters', 'wall_time_s'):
        assert key in pa


def test_tune_writes_a_file_that_check_reproduces(tmp_path, capsys):
    out = tmp_path / 'pid.yaml'
    code = cli.main(['tune', 'pid', '--budget', '13', '--duration', '4.5', '--out', str(out)])
    assert code == 0 and out.is_file()
    data = gainfiles.read(out)
    assert data['family'] == 'pid' and data['provenance']['budget'] == 13
    assert set(data['gains']) == {'position', 'attitude'}
    assert 'wrote' in capsys.readouterr().out
    # a run with the file as the shipped one flies its values
    folder = tmp_path / 'ship'
    folder.mkdir()
    (folder / 'pid.yaml').write_text(out.read_text())
    sc = load_scenario('paper_b', gains_dir=folder, estimator='shared')
    assert PositionStage(sc, 'pid').ctrl.gains[0, G['kp']] == data['gains']['position']['kp']
    res = procedure.check(out, 'pid')
    assert res['reproduced'] is True
    assert len(res['rows']) == 2 * 6        # +-30 % of each of the 6 gains, no observer
    assert res['ok'] == (not any(r['beats'] for r in res['rows']))


def test_check_finds_a_detuned_file_and_exits_1(tmp_path, capsys):
    """A file with the position loop's kp at a quarter of its default loses to kp x1.3."""
    sc = objective.training_cases(**QUICK)[0]
    sp = Space('pid', 'none', sc)
    vals = sp.values(np.zeros(len(sp.params)))
    vals[sp.names.index('position.kp')] *= 0.25
    g, _ = sp.sections(vals)
    path = tmp_path / 'pid.yaml'
    gainfiles.write(path, {'family': 'pid', 'preset': 'realistic', 'observer': 'none',
                           'gains': g, 'observers': {},
                           'provenance': {'training': {'scenarios': list(QUICK['scenarios']),
                                                       'seeds': list(QUICK['seeds']),
                                                       'duration_s': QUICK['duration']}}})
    code = cli.main(['tune', 'pid', '--check', '--gains', str(path)])
    text = capsys.readouterr().out
    assert code == 1
    assert 'position.kp x1.3' in text and 'BEATS THE FILE' in text and 'FAILED' in text
    row = next(r for r in procedure.check(path)['rows'] if r['variant'] == 'position.kp x1.3')
    assert row['beats'] and row['cost_change_pct'] < -1.0


# ------------------------------------------------------------------ the command line
@pytest.mark.parametrize('argv, match', [
    (['tune', 'nope', '--out', 'x.yaml'], "unknown controller 'nope'"),
    (['tune', 'pid', '--budget', '0', '--out', '{tmp}/p.yaml'], '--budget: must be'),
    (['tune', 'pid', '--out', '{tmp}/no/such/p.yaml'], 'does not exist'),
    (['tune', 'pid', '--out', '{tmp}/p.txt'], 'must be a .yaml file'),
    (['tune', 'pid'], '--out FILE is required'),
    (['tune', 'pid', '--observer', 'aftdo', '--out', '{tmp}/p.yaml'], 'uses no disturbance'),
    (['tune', 'aftdo', '--observer', 'kalman', '--out', '{tmp}/p.yaml'], 'unknown observer'),
    (['tune', 'pid', '--check', '--gains', '{tmp}/none.yaml'], 'no gains file'),
    (['tune', 'pid', '--check', '--out', '{tmp}/p.yaml'], 'do not go together'),
    (['tune', 'pid', '--out', '{tmp}/exists.yaml'], 'exists'),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, match):
    (tmp_path / 'exists.yaml').write_text('x: 1\n')
    argv = [a.replace('{tmp}', str(tmp_path)) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and 'Traceback' not in err and len(err.strip().splitlines()) == 1


def test_help_names_the_options(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(['tune', '--help'])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for opt in ('--observer', '--budget', '--seed', '--out', '--check', '--gains', '--json'):
        assert opt in text
