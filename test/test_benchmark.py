"""The benchmark conditions of issue 9 (docs/faults.md#sensor-noise): sensor noise, model
mismatch, the fault time, the true lumped disturbance and the transient metrics.

Every test here fails when the corresponding part is removed: no noise in the
shipped scenarios or in the measurements, the controllers given the plant's
parameters, noise setting the fault time, or the motor-lag term back in d_true.
"""
import json

import numpy as np
import pytest
import yaml

from aftdo_ros import cli
from aftdo_ros.analysis.seeds import SUMMARY_KEYS
from aftdo_ros.core.faults.noise import DEFAULT_SIGMA, SensorNoise
from aftdo_ros.core.pipeline import (AttitudeStage, InjectorStage, ObserverStage, PlantStage,
                                     PositionStage)
from aftdo_ros.core.scenario import load_scenario, scenario_from_dict
from aftdo_ros.core.simulator import simulate
from aftdo_ros.core.paths import config_dir

SCENARIOS = sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml'))
PAPER_MODEL = {'mass': 1.10, 'inertia': 0.85, 'k_f': 0.95, 'motor_time_constant': 1.5}


@pytest.mark.parametrize('name', SCENARIOS)
def test_every_shipped_scenario_names_its_noise(name):
    """Noise is part of every shipped scenario, at the issue's 1-sigma levels, named in
    the file; the paper scenarios carry the default model mismatch."""
    data = yaml.safe_load((config_dir() / 'scenarios' / f'{name}.yaml').read_text())
    assert data['noise'] == {'position': 0.005, 'velocity': 0.010, 'attitude': 0.002,
                             'body_rate': 0.003}
    sc = load_scenario(name)
    assert sc.describe_noise()['enabled'] and sc.noise_scale == 1.0
    if name in ('paper_a', 'paper_b'):
        assert data['model'] == PAPER_MODEL
        assert not sc.model_exact


def _noise_samples(scale, n=2000, seed=1):
    sc = load_scenario('paper_b', seed=seed, noise_scale=scale)
    inj = InjectorStage(sc)
    x = sc.initial_state()
    ys = np.array([inj.measure(k * sc.control_dt, x[:13]) for k in range(n)])
    return x, ys


def test_measurement_noise_levels_and_scale():
    """The measured outputs carry white noise of the named sigma per group (checked on
    2000 ticks before the faults), scaled by --noise-scale; scale 0 is exact."""
    from aftdo_ros.core.rotation import quat_multiply
    x, ys = _noise_samples(1.0)
    d = ys - x[:13]
    np.testing.assert_allclose(d[:, 0:3].std(axis=0), DEFAULT_SIGMA['position'], rtol=0.06)
    np.testing.assert_allclose(d[:, 3:6].std(axis=0), DEFAULT_SIGMA['velocity'], rtol=0.06)
    np.testing.assert_allclose(d[:, 10:13].std(axis=0), DEFAULT_SIGMA['body_rate'], rtol=0.06)
    q_inv = np.r_[-x[6:9], x[9]]
    rot = np.array([2.0 * quat_multiply(q_inv, q)[:3] for q in ys[:, 6:10]])
    np.testing.assert_allclose(rot.std(axis=0), DEFAULT_SIGMA['attitude'], rtol=0.06)
    # white: lag-1 autocorrelation ~ 0
    v = d[:, 3]
    assert abs(np.corrcoef(v[:-1], v[1:])[0, 1]) < 0.06
    _x, ys2 = _noise_samples(2.0)
    np.testing.assert_allclose(ys2[:, 0:6] - x[:6], 2.0 * d[:, 0:6], rtol=1e-9, atol=1e-12)
    _x, ys0 = _noise_samples(0.0)
    np.testing.assert_array_equal(ys0, np.tile(x[:13], (ys0.shape[0], 1)))


def test_noise_is_common_random_numbers():
    """Every controller sees the same noise sequence (a function of seed and tick only),
    and another seed gives another sequence."""
    sc = load_scenario('paper_b', duration=3.0, estimator='shared')
    a = simulate(sc, 'aftdo')
    b = simulate(sc, 'pid')
    na = a.y[:, 0:6] - a.state[:, 0:6]
    nb = b.y[:, 0:6] - b.state[:, 0:6]
    assert not np.array_equal(a.state[:, 0:3], b.state[:, 0:3])
    np.testing.assert_allclose(na, nb, rtol=0, atol=1e-12)
    noise = SensorNoise(sc.noise, sc.seed, sc.control_dt)
    # called twice for the same tick (a node may be): the same draw, in any order
    np.testing.assert_array_equal(noise.draw(5000), noise.draw(5000))
    other = SensorNoise(sc.noise, sc.seed + 1, sc.control_dt)
    assert not np.array_equal(noise.draw(7), other.draw(7))


def test_model_mismatch_reaches_controllers_and_observers():
    """The controllers' and observers' nominal model is the scenario's model: section
    (mass +10 %, inertia -15 %, k_f -5 %, tau_m x1.5 of the truth), the plant keeps the
    preset; --model exact gives the plant's own parameters."""
    sc = load_scenario('paper_b')
    p, n = sc.params, sc.nominal_params
    assert n.mass == pytest.approx(1.1 * p.mass)
    np.testing.assert_allclose(n.inertia, 0.85 * np.asarray(p.inertia))
    assert n.k_f == pytest.approx(0.95 * p.k_f)
    assert n.motor_time_constant == pytest.approx(1.5 * p.motor_time_constant)
    assert n.name == p.name
    pos = PositionStage(sc, 'aftdo')
    att = AttitudeStage(sc, 'aftdo')
    assert pos.ctrl.mass == pytest.approx(n.mass)
    np.testing.assert_allclose(att.ctrl.inertia, n.inertia)
    assert att.ctrl.k_f == pytest.approx(n.k_f)
    obs = ObserverStage(sc, 'aftdo')
    assert obs._motor.decay == pytest.approx(np.exp(-sc.control_dt / n.motor_time_constant))
    plant = PlantStage(sc)
    # at the trimmed hover the mismatch is part of d_true: the nominal model expects
    # k_f_nom sum(w^2) / m_nom = 0.95 / 1.1 of g, d_z = g (1 - 0.95 / 1.1)
    assert plant.d_true[2] == pytest.approx(p.gravity * (1.0 - 0.95 / 1.1), rel=1e-9)
    ex = load_scenario('paper_b', model='exact')
    assert ex.model_exact and ex.nominal_params is ex.params
    assert abs(PlantStage(ex).d_true[2]) < 1e-9
    assert sc.info()['model']['factors']['mass'] == pytest.approx(1.1)


def test_true_disturbance_has_no_motor_lag_term():
    """d_true = a_true - a_nom(x, omega_m) with omega_m the nominal motor model driven by
    the commands: with an exact model, commanded speed steps leave d_true at zero (the
    old definition with the raw command gave a large lag term)."""
    sc = load_scenario('paper_b', model='exact', noise_scale=0.0)
    sc.wind = []
    from aftdo_ros.core.plant.lumped import disturbance_kernel
    from aftdo_ros.core.plant.quadrotor import pack_params
    plant = PlantStage(sc)
    P = pack_params(sc.params)
    hover = sc.params.hover_speed
    worst = raw = 0.0
    raw_d = np.zeros(6)
    for k in range(100):
        cmd = np.full(4, hover) + (60.0 if (k // 10) % 2 else -60.0) * np.array(
            [1.0, 0.0, -1.0, 0.0])
        plant.advance(cmd, cmd, np.zeros(3))
        worst = max(worst, float(np.max(np.abs(plant.d_true[3:6]))))
        disturbance_kernel(plant.state, cmd, np.zeros(3), P, raw_d)
        raw = max(raw, float(np.max(np.abs(raw_d[3:6]))))
    # what is left is drag and the rotors' gyroscopic torque (rad/s^2)
    assert worst < 0.1
    assert raw > 20.0 * worst   # the raw-command definition: the motor-lag term


def test_noise_never_sets_the_fault_time(tmp_path, capsys):
    """A sensor_noise fault from t = 0 is noise, not the fault: t_f is the first actuator
    or sensor fault (offline metrics and a bag analysed later); an explicit fault_time
    field wins."""
    data = yaml.safe_load((config_dir() / 'scenarios' / 'paper_b.yaml').read_text())
    data['faults'] = [{'kind': 'sensor_noise', 'channel': 'vz', 'value': 0.01, 'start': 0.0},
                      {'kind': 'loe', 'motor': 2, 'efficiency': 0.9, 'start': 1.5}]
    data['duration'] = 2.0
    path = tmp_path / 'noisy_fault.yaml'
    path.write_text(yaml.safe_dump(data))
    sc = load_scenario(str(path))
    assert sc.fault_time == pytest.approx(1.5) and sc.fault_time_source == 'schedule'
    bag = tmp_path / 'bag'
    assert cli.main(['sim', str(path), '--json', '--no-progress', '--out', str(bag)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['fault_time_s'] == pytest.approx(1.5)
    assert cli.main(['analyze', str(bag), '--json']) == 0
    ana = json.loads(capsys.readouterr().out)
    ana = ana[0] if isinstance(ana, list) else ana
    assert ana['fault_time_s'] == pytest.approx(1.5)
    data['fault_time'] = 1.0
    sc2 = scenario_from_dict(data, source='explicit')
    assert sc2.fault_time == 1.0 and sc2.fault_time_source == 'explicit'
    m = simulate(sc2, 'pid').metrics()
    assert m['fault_time_s'] == pytest.approx(1.0)


def test_sim_json_names_noise_model_and_transient_metrics(capsys):
    """aftdo sim --json: transient estimation metrics, and the noise and model it ran with."""
    assert cli.main(['sim', 'paper_b', '--duration', '11', '--json', '--no-progress',
                     '--noise-scale', '0.5']) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ('estimation_error_transient_pct', 'estimation_peak_pct',
                'estimation_time_90_s'):
        assert key in out
    assert out['estimation_error_transient_pct'] > out['estimation_error_pct'] > 0.0
    assert out['estimation_peak_pct'] > 0.0
    assert out['fault_response_pct'] > 0.0  # constant 5 m reference: pct = m / 5 m
    assert out['fault_response_m'] == pytest.approx(out['fault_response_pct'] / 100.0
                                                    * out['z_ref_m'], rel=1e-9)
    assert out['noise']['scale'] == 0.5 and out['noise']['enabled'] is True
    assert out['noise']['sigma'] == {'position': 0.005, 'velocity': 0.01, 'attitude': 0.002,
                                     'body_rate': 0.003}
    assert out['model']['exact'] is False and out['model']['factors']['k_f'] == 0.95
    assert cli.main(['sim', 'paper_b', '--duration', '1', '--json', '--no-progress',
                     '--noise-scale', '0', '--model', 'exact']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['noise']['enabled'] is False and out['model']['exact'] is True


def test_observer_bandwidths_equal_within_20_percent():
    """The hard comparison's observers have equal measured small-signal bandwidths
    (63 % rise time within 20 % of the AFTDO's on every channel)."""
    from aftdo_ros.analysis.seeds import observer_bandwidths
    bw = observer_bandwidths(load_scenario('paper_b'))
    ref = np.array(bw['aftdo']['t63_s'])
    assert np.all(np.isfinite(ref)) and np.all(ref > 0)
    for name in ('eso', 'ndo'):
        t = np.array(bw[name]['t63_s'])
        np.testing.assert_allclose(t, ref, rtol=0.2)


def test_compare_seeds_summary_agreement_and_report(tmp_path):
    """aftdo compare --offline --seeds N: per controller median and 10-90 % range over N
    seeds, the one-seed run equal to the offline run of its seed, the measured bandwidths
    and the paper caveats in the report."""
    from aftdo_ros.comparison import compare
    res = compare('paper_b', 'aftdo,pid', tmp_path / 'cmp', offline=True, duration=10.0,
                  seeds=3, estimator='shared', stream=open('/dev/null', 'w'))
    b = res.benchmark
    assert b['seeds'] == [1, 2, 3]
    for c in ('aftdo', 'pid'):
        row = b['summary'][c]
        assert row['runs'] == 3 and row['loss_of_control'] == 0
        st = row['overshoot_pct']
        assert st['n'] == 3 and st['p10'] <= st['median'] <= st['p90']
        assert all(v is None or v <= 0.01 for v in b['bag_vs_offline'][c].values())
    assert b['graph_vs_offline'] is None  # no graph ran
    assert b['summary']['aftdo']['estimation_error_transient_pct']['n'] == 3
    assert b['summary']['pid']['estimation_error_pct']['n'] == 0
    # common random numbers: seed 1 of the multi-seed set is the single run
    assert b['per_seed']['aftdo'][0]['overshoot_pct'] == res.metrics[0]['overshoot_pct']
    text = res.report.read_text()
    for needle in ('## Benchmark over 3 seeds', '## Observer bandwidths (measured)',
                   'What the paper comparison does not mean', 'never left the 0.05 m band'):
        assert needle in text
    assert 'Graph run vs the offline run' not in text
    # the observer table on common data: every observer on AFTDO-FTC's flight
    obs = json.loads((tmp_path / 'cmp' / 'observers.json').read_text())
    assert obs['flight']['controller'] == 'aftdo'
    assert {(r['observer'], r['input']) for r in obs['rows']} == {
        (o, i) for o in ('aftdo', 'ndo', 'eso') for i in ('raw', 'estimated')}
    assert '## Observers on common data' in text


def test_graph_agreement_line_only_with_a_graph_run():
    """The report's "Graph run vs the offline run" line is written when graph runs were
    compared (their agreement given), and not for an offline comparison (None)."""
    from aftdo_ros.analysis.seeds import report_sections
    sc = load_scenario('paper_b')
    row = {key: {'median': 1.0, 'p10': 0.5, 'p90': 1.5, 'n': 2} for key, _h, _d in SUMMARY_KEYS}
    row.update(runs=2, loss_of_control=0, seeds=[1, 2])
    kw = dict(seeds=[1, 2], noise=sc.describe_noise(), model=sc.describe_model())
    with_graph = '\n'.join(report_sections('paper_b', {'aftdo': row},
                                           graph_agreement={'aftdo': {'overshoot_pct': 0.02}},
                                           **kw))
    assert 'Graph run vs the offline run' in with_graph and 'aftdo 2 %' in with_graph
    offline = '\n'.join(report_sections('paper_b', {'aftdo': row}, graph_agreement=None, **kw))
    assert 'Graph run' not in offline


def test_hard_paper_b_claims_on_two_seeds():
    """The measured claims of docs/controllers.md#fairness-measured on the hard paper_b
    (default noise and mismatch, equal bandwidths, the shared estimate), seeds 1-2:
    nobody loses control at noise scale 1, no rotor sits at a speed limit for more
    than 0.2 s before the fault, every family's mean command change is below 50 rad/s
    per tick, and AFTDO-FTC survives noise scale 2."""
    from aftdo_ros.analysis.seeds import run_seeds
    fams = ['aftdo', 'smc', 'smc_robust', 'adrc', 'pid']
    by = run_seeds('paper_b', fams, [1, 2], estimator='shared', workers=1)
    for fam in fams:
        for m in by[fam]:
            assert not m['loss_of_control'], fam
            assert m['pre_fault_saturation_s'] <= 0.2, fam
            assert m['command_change_mean'] < 50.0, fam
    hard = run_seeds('paper_b', ['aftdo'], [1, 2], noise_scale=2.0, estimator='shared',
                     workers=1)
    assert not any(m['loss_of_control'] for m in hard['aftdo'])


def test_adrc_eso_estimates_from_the_velocity():
    """ADRC's ESO, corrected on the measured velocity (docs/observers.md#eso), estimates
    the disturbance on paper_b (shared estimate, seeds 1-4) with a steady error of the
    AFTDO's order (both below 5 %); the ESO that differentiated the position had about
    48 % at the same rise time. Same rise time: the observers at their documented
    equal-bandwidth defaults with the built-in gains (no gains file; the tuned files
    give the ESO other bandwidths, docs/observers.md#equal-bandwidths)."""
    err = {c: [] for c in ('aftdo', 'adrc')}
    for seed in (1, 2, 3, 4):
        sc = load_scenario('paper_b', seed=seed, estimator='shared', shipped_gains=False)
        assert sc.gains_files == {}
        for c in err:
            err[c].append(simulate(sc, c).metrics()['estimation_error_pct'])
    assert all(e is not None for v in err.values() for e in v)
    assert float(np.median(err['adrc'])) < 5.0
    assert float(np.median(err['aftdo'])) < 5.0
