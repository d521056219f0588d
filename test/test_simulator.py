"""Offline closed loop: tick order, determinism, loss of control, scenario A/B numbers."""
import dataclasses
import json
import re

import numpy as np
import pytest

from aftdo_ros import cli
from aftdo_ros.core.pipeline import (AttitudeStage, EstimatorStage, InjectorStage,
                                     ObserverStage, PlantStage, PositionStage, odometry_wire)
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate


class ListSink:
    def __init__(self):
        self.records = []
        self.closed = False

    def tick(self, rec):
        self.records.append(rec)

    def close(self):
        self.closed = True


def test_tick_order_matches_internals_loop():
    """simulate() equals a hand-written loop in the docs/internals.md order."""
    sc = load_scenario('paper_b', duration=9.0)   # crosses the 8.5 s fault
    res = simulate(sc, 'aftdo')
    assert sc.estimator == 'shared'               # the default: the estimator stage runs
    plant, inj, est = PlantStage(sc), InjectorStage(sc), EstimatorStage(sc)
    obs, pos, att = ObserverStage(sc, 'aftdo'), PositionStage(sc, 'aftdo'), AttitudeStage(
        sc, 'aftdo')
    cmd_prev = np.full(4, sc.params.hover_speed)
    for k in range(sc.n_ticks):
        t = k / 250.0
        y = inj.measure(t, odometry_wire(plant.state[:13]))
        y_hat = est.update(t, odometry_wire(y), cmd_prev)
        d_hat = obs.update(t, y_hat, cmd_prev)
        if k % 5 == 0:
            q_d, f = pos.update(t, y_hat, d_hat)
        cmd = att.update(t, y_hat, d_hat, q_d, f)
        app = inj.actuate(t, cmd)
        w = inj.wind(t)
        if k in (0, 1000, 2125, 2200, sc.n_ticks - 1):
            np.testing.assert_array_equal(res.state[k], plant.state)
            np.testing.assert_array_equal(res.motor_cmd[k], cmd)
            np.testing.assert_array_equal(res.d_hat[k], d_hat)
            np.testing.assert_array_equal(res.motor_applied[k], app)
        plant.advance(app, cmd, w)
        cmd_prev = cmd
    assert res.n == sc.n_ticks


def test_deterministic_and_sink():
    """Same seed -> identical run (Dryden turbulence is random); records reach the sink."""
    sc = load_scenario('circle_gusts', duration=2.0)
    sink = ListSink()
    r1 = simulate(sc, 'aftdo', sink=sink)
    r2 = simulate(sc, 'aftdo')
    np.testing.assert_array_equal(r1.state, r2.state)
    np.testing.assert_array_equal(r1.wind, r2.wind)
    r3 = simulate(load_scenario('circle_gusts', duration=2.0, seed=99), 'aftdo')
    assert not np.array_equal(r1.wind, r3.wind)
    assert sink.closed and len(sink.records) == r1.n == 500
    assert [r.position_tick for r in sink.records[:6]] == [True] + [False] * 4 + [True]
    assert sink.records[0].fault_active is not None
    np.testing.assert_array_equal(sink.records[123].state, r1.state[123])
    assert np.linalg.norm(r1.wind[-1]) > 0.0


@pytest.mark.parametrize('controller,observer', [('smc', None), ('pid', None), ('adrc', None),
                                                 ('aftdo', 'ndo'), ('smc_robust', None)])
def test_families_hover_through_scenario_b(controller, observer):
    """Every family keeps idealized scenario B (realistic preset, no noise, exact model)
    within 0.1 m."""
    sc = load_scenario('paper_b', duration=12.0, noise_scale=0.0, model='exact')
    r = simulate(sc, controller, observer=observer)
    assert not r.loss_of_control['lost']
    err = np.abs(r.state[:, 2] - 5.0)
    assert err.max() < 0.1
    assert (r.d_hat is None) == (controller in ('smc', 'smc_robust', 'pid')
                                 and observer is None)


def test_scenario_b_aftdo_meets_targets():
    """Idealized scenario B (no noise, exact model), realistic preset, AFTDO-FTC:
    overshoot < 8 %, estimation error < 2 %, recovery (0.05 m band) within 1.9 s of the
    fault (docs/metrics.md metrics)."""
    sc = load_scenario('paper_b', duration=15.0, noise_scale=0.0, model='exact')
    m = simulate(sc, 'aftdo').metrics()
    assert m['fault_time_s'] == pytest.approx(8.5)
    assert m['overshoot_pct'] < 8.0
    assert m['estimation_error_pct'] is not None and m['estimation_error_pct'] < 2.0
    assert set(m['estimation_channels']) >= {'z', 'roll', 'pitch'}
    assert m['recovery_time_s'] is not None and m['recovery_time_s'] <= 1.9
    assert m['loss_of_control'] is False


@pytest.mark.parametrize('controller', ['smc', 'adrc', 'pid'])
def test_scenario_a_reports_loss_of_control(controller):
    """Scenario A (motor 1 fails) without the reduced-attitude mode (the baselines):
    loss of control is reported, after the fault, with a reason; the run stops there."""
    sc = load_scenario('paper_a')
    r = simulate(sc, controller)
    loc = r.loss_of_control
    assert loc['lost'] is True
    assert 8.5 < loc['time_s'] < 12.0
    assert loc['reason'] in ('tilt > 90 deg', 'altitude below ground (z < 0 m)') or \
        loc['reason'].startswith('rotor saturation')
    assert r.stopped_early and r.t[-1] == pytest.approx(loc['time_s'])
    assert r.mode_events == []
    m = r.metrics()
    assert m['loss_of_control'] is True and m['loss_of_control_time_s'] == loc['time_s']
    assert m['recovery_time_s'] is None


def test_scenario_a_aftdo_switches_to_the_reduced_attitude_mode():
    """AFTDO-FTC isolates motor 1 and flies on: no tilt or ground event, the run
    does not stop; the switch is reported with the isolation."""
    # idealized (no sensor noise, exact model): the figures below are its own
    sc = load_scenario('paper_a', noise_scale=0.0, model='exact')
    r = simulate(sc, 'aftdo')
    assert not r.stopped_early and r.n == sc.n_ticks
    reasons = [reason for _t, reason in r.loss_of_control['events']]
    assert 'tilt > 90 deg' not in reasons and not any('ground' in x for x in reasons)
    assert [ev['motor'] for ev in r.isolation_events] == [1]
    assert 8.5 < r.isolation_events[0]['t_detect'] < 8.6
    assert r.mode_events[0]['mode'] == 'reduced_attitude' and r.mode_events[0]['motors'] == [1]
    assert r.mode_events[0]['t'] > r.isolation_events[0]['t_detect']


def test_sensor_bias_is_shown_honestly():
    """An altitude-measurement bias of +0.2 m: the true altitude settles 0.2 m low
    (the observer cannot see an output bias)."""
    sc = load_scenario('sensor_bias', duration=12.0)
    r = simulate(sc, 'aftdo')
    assert r.state[-1, 2] == pytest.approx(4.8, abs=0.01)
    assert r.y[-1, 2] == pytest.approx(5.0, abs=0.01)


def test_cli_sim_json(capsys):
    rc = cli.main(['sim', 'paper_b', '--duration', '10', '--json', '--no-progress'])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ('overshoot_pct', 'estimation_error_pct', 'recovery_time_s', 'loss_of_control',
                'loss_of_control_time_s'):
        assert key in out
    assert out['controller'] == 'aftdo' and out['loss_of_control'] is False
    rc = cli.main(['sim', 'paper_b', '--duration', '2', '--controller', 'smc', '--json',
                   '--no-progress'])
    out = json.loads(capsys.readouterr().out)
    assert out['estimation_error_pct'] is None and out['observer'] == 'none'


def test_cli_sim_summary_and_errors(capsys):
    # paper_a with SMC (no reduced-attitude mode) loses control: exit code 3 (issue 11:
    # outcomes never hidden; AFTDO-FTC survives it since issue 10, test_motor_loss.py)
    from aftdo_ros.commands.status import EXIT_LOST_CONTROL
    rc = cli.main(['sim', 'paper_a', '--controller', 'smc', '--no-progress'])
    assert rc == EXIT_LOST_CONTROL
    text = capsys.readouterr().out
    assert 'LOSS OF CONTROL' in text
    assert re.search(r'lost control at t = \d+\.\d{3} s \(.+\)', text)
    assert cli.main(['sim', 'nope', '--no-progress']) == 2
    assert 'not found' in capsys.readouterr().err


def test_cli_sim_out_bag_matches_json(tmp_path, capsys):
    """--out writes a bag whose analysis gives the same metrics as --json
    (scenario B with the faults moved to 1 s, 3 s long, to keep the test short)."""
    import yaml

    from aftdo_ros.core.metrics import compute_metrics
    from aftdo_ros.analysis.rundata import load_run
    from aftdo_ros.core.paths import resolve
    data = yaml.safe_load(resolve('scenarios', 'paper_b').read_text())
    for f in data['faults']:
        f['start'] = 1.0
    data['duration'] = 3.0
    scen = tmp_path / 'short_b.yaml'
    scen.write_text(yaml.safe_dump(data))
    bag = tmp_path / 'run_b'
    rc = cli.main(['sim', str(scen), '--json', '--no-progress', '--out', str(bag)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out['fault_time_s'] == pytest.approx(1.0)
    m = compute_metrics(load_run(bag))
    for key in ('overshoot_pct', 'estimation_error_pct', 'recovery_time_s', 'n_ticks',
                'fault_time_s'):
        assert m[key] == pytest.approx(out[key], rel=1e-6, abs=1e-9)


def test_run_data_from_arrays_equals_from_records():
    """A SimResult (built from the arrays) equals RunData.from_records (the records path)."""
    from aftdo_ros.core.metrics import compute_metrics
    from aftdo_ros.core.run import RunData
    r = simulate(load_scenario('paper_b', duration=9.5), 'aftdo')
    a = r
    b = RunData.from_records(r.records(), info=r.info, source='offline')
    for name in ('t', 'pos_true', 'euler_true', 'euler_meas', 'pos_ref', 'd_true', 'd_hat',
                 'motor_cmd', 'rotor_speed', 'euler_des', 'thrust_sp', 'motor_applied', 'wind'):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.fault_events == b.fault_events
    assert compute_metrics(a) == compute_metrics(b)


def test_loe_sweep_threshold():
    """Single-motor LOE: recoverable with full attitude control above the headroom
    limit lambda_min = 1 / r in thrust (speed efficiency sqrt(1 / r) ~ 0.67 for the
    realistic preset), loss of control below it without the reduced-attitude mode
    (ADRC); AFTDO-FTC isolates such a rotor as lost (thrust effectiveness < 0.5) and
    flies the mode (docs/faults.md#actuator-faults)."""
    base = load_scenario('loe_sweep', duration=12.0)
    eff_min = (1.0 / base.params.thrust_headroom) ** 0.5
    loe = base.faults[0]
    runs = {eff: base.with_overrides(faults=[dataclasses.replace(loe, efficiency=eff)])
            for eff in (0.8, 0.75, 0.6)}
    for eff, sc in runs.items():
        if eff in (0.8, 0.75, 0.6):
            r = simulate(sc, 'aftdo')
            if eff > eff_min + 0.03:
                assert not r.loss_of_control['lost'], eff
                assert not r.mode_events, eff
                assert np.max(np.abs(r.state[:, 2] - 5.0)) < 0.05
            else:
                assert r.mode_events and r.mode_events[0]['motors'] == [1], eff
                assert not r.loss_of_control['lost'], eff
                assert np.max(np.abs(r.state[:, 2] - 5.0)) < 0.4
                assert simulate(sc, 'adrc').loss_of_control['lost'], eff
