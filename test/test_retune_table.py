"""bench/retune_table.py: the simple-retune table is computed from runs (issue 20)."""
import contextlib
import importlib.util
import io
import json
from pathlib import Path

import yaml

from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

ROOT = Path(__file__).resolve().parent.parent


def _table():
    spec = importlib.util.spec_from_file_location('retune_table',
                                                  ROOT / 'bench' / 'retune_table.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _json_of(mod, argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = mod.main(argv + ['--json'])
    return code, json.loads(out.getvalue())


def test_variants_are_the_tuned_parameters_at_0p7_and_1p3_and_the_other_observers():
    mod = _table()
    pid = [v['variant'] for v in mod.variants('pid')]
    assert pid[0] == 'shipped' and len(pid) == 1 + 2 * 6
    assert {'position.ki x0.7', 'position.ki x1.3', 'attitude.kv x1.3'} <= set(pid)
    assert not [v for v in pid if v.startswith('observer')]
    aftdo = mod.variants('aftdo')
    names = [v['variant'] for v in aftdo]
    assert names[-2:] == ['observer ndo', 'observer eso'] and len(names) == 1 + 2 * 8 + 2
    shipped = yaml.safe_load((ROOT / 'config' / 'gains' / 'aftdo.yaml').read_text())
    lmin = shipped['observers']['aftdo']['L_min']
    row = aftdo[names.index('aftdo.L_min.rotation x1.3')]
    assert row['observers']['aftdo']['L_min'][:3] == lmin[:3]
    assert row['observers']['aftdo']['L_min'][3:] == [float(f'{lmin[3] * 1.3:.3e}')] * 3
    assert row['observers']['aftdo']['L0'] == row['observers']['aftdo']['L_min']


def test_one_seed_two_variants_match_direct_runs():
    """The table's figures are those of simulate() with the shipped file and with one of
    its gains x0.7 (built here from the file, not through the bench's code)."""
    mod = _table()
    code, out = _json_of(mod, ['--seeds', '1', '--families', 'pid', '--variants', '2',
                               '--jobs', '1'])
    rows, table = out['rows'], out['summary']
    assert [r['variant'] for r in rows] == ['shipped', 'position.kp x0.7']
    shipped = yaml.safe_load((ROOT / 'config' / 'gains' / 'pid.yaml').read_text())
    base_sc = load_scenario('paper_b', seed=1, estimator='shared')
    assert base_sc.gains_files.get('pid')
    gains = {loop: dict(v) for loop, v in shipped['gains'].items()}
    gains['position']['kp'] = float(f'{gains["position"]["kp"] * 0.7:.3e}')
    var_sc = base_sc.with_overrides(gains={**base_sc.gains, 'pid': gains})
    direct = [simulate(sc, 'pid').metrics() for sc in (base_sc, var_sc)]
    for row, m in zip(rows, direct):
        for key in mod.KEYS:
            assert row[key] == m[key], (row['variant'], key)
        assert row['loss_of_control'] == bool(m['loss_of_control'])
    assert direct[0]['overshoot_pct'] != direct[1]['overshoot_pct']
    s0, s1 = table
    assert s0['overshoot_ratio'] == 1.0
    assert s1['overshoot_ratio'] == direct[1]['overshoot_pct'] / direct[0]['overshoot_pct']
    assert s1['variation_max'] == direct[1]['control_variation_rad_s']
    assert code == (1 if s1['beats'] else 0)


def _row(variant, ovs, var=30.0, sat=0.0, lost=False):
    return {'family': 'pid', 'variant': variant, 'seed': 1, 'overshoot_pct': ovs,
            'fault_response_pct': ovs, 'command_change_mean': var / 4.0,
            'control_variation_rad_s': var, 'pre_fault_saturation_s': sat,
            'loss_of_control': lost}


def test_admissible_is_the_tuners_constraints_and_beats_needs_ten_percent():
    mod = _table()
    rows = [_row('shipped', 1.0), _row('a', 0.85), _row('b', 0.95), _row('c', 0.5, var=40.5),
            _row('d', 0.5, sat=0.25), _row('e', 0.5, lost=True), _row('f', 0.5, var=40.0),
            _row('g', 0.5, var=200.0), _row('h', 0.5, var=199.0)]
    order = [('pid', r['variant']) for r in rows]
    got = {s['variant']: s for s in mod.summary(rows, order)}
    assert [k for k, s in got.items() if s['admissible']] == ['shipped', 'a', 'b', 'f']
    assert [k for k, s in got.items() if s['beats']] == ['a', 'f']
    assert [k for k, s in got.items() if s['beats_fairness_only']] == ['a', 'c', 'f', 'h']
    assert [k for k, s in got.items() if not s['fair']] == ['d', 'e', 'g']
    assert got['e']['lost'] == 1 and got['a']['overshoot_ratio'] == 0.85
