"""A complete motor loss in motion (circling in gusts, during a step) and the margin
campaign (docs/motor_loss.md#in-motion, #margin).

Short in-motion cases (the lost rotor isolated, control kept, the altitude held), the
campaign file's grid and scenarios, a tiny version of it run on a LocalCluster and
the boundary the figure script reads from its rows.
"""
import copy
import importlib.util
import json
from pathlib import Path

import pytest
import yaml

from aftdo_ros.campaign.spec import campaign_from_dict, load_campaign, scenario_for
from aftdo_ros.core.simulator import simulate

ROOT = Path(__file__).resolve().parent.parent


def _bench(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / 'bench' / f'{name}.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize('case, motor, seed, t_end', [
    ('motor_loss_step', 2, 1, 11.0),
    ('motor_loss_circle', 4, 2, 12.5),
])
def test_motor_lost_in_motion_keeps_control(case, motor, seed, t_end):
    table = _bench('motion_loss_table')
    sc = table.scenario(case, seed, motor=motor)
    sc = sc.with_overrides(duration=t_end)
    assert sc.estimator == 'shared' and sc.faults[0].motor == motor
    m = simulate(sc, 'aftdo').metrics()
    assert not m['loss_of_control'], m['loss_of_control_reason']
    assert m['fault_detected_motors'] == [motor]
    assert m['max_altitude_loss_m'] < 0.8
    assert m['horizontal_error_peak_m'] < 3.0


def test_step_with_motor_2_lost_is_held_by_the_d_hat_margin(monkeypatch):
    """motor_loss_step seed 2, motor 2 lost 0.8 s into the move: isolated after 12 ms
    with the isolator's onset band; with the band off (``onset_early`` 0) after 16 ms
    and held with the isolator's d_hat margin after the persistence; 24 ms and lost
    (the 2 s saturation rule) when the decision waits for any lower d_hat estimate
    (``consistent_margin`` 0; docs/motor_loss.md#per-rotor-survival-hover-circle-step)
    unless the mode's tilt limit counts the sink (``tilt_sink``, the default) or its
    opposite-rotor torque weight shrinks the swing (``opp_torque_weight``, the
    default)."""
    from aftdo_ros.core import pipeline
    from aftdo_ros.core.diagnosis.isolation import IsolationParams
    table = _bench('motion_loss_table')
    sc = table.scenario('motor_loss_step', 2, motor=2)
    sc = sc.with_overrides(duration=sc.fault_time + 2.3)
    m = simulate(sc, 'aftdo').metrics()
    assert not m['loss_of_control'], m['loss_of_control_reason']
    assert m['fault_detected_motors'] == [2]
    assert m['fault_detection_delay_s'] == pytest.approx(0.012, abs=1e-9)   # the onset band
    monkeypatch.setattr(pipeline, 'isolation_params',
                        lambda cfg: IsolationParams(onset_early=0.0))
    m = simulate(sc, 'aftdo').metrics()
    assert not m['loss_of_control'], m['loss_of_control_reason']
    assert m['fault_detection_delay_s'] == pytest.approx(0.016, abs=1e-9)
    monkeypatch.setattr(pipeline, 'isolation_params',
                        lambda cfg: IsolationParams(consistent_margin=0.0, onset_early=0.0))
    m = simulate(sc, 'aftdo').metrics()
    assert m['fault_detection_delay_s'] == pytest.approx(0.024, abs=1e-9)
    # the later switch is held by the mode's sink reserve in the tilt limit (tilt_sink,
    # docs/motor_loss.md#margin) or by its opposite-rotor torque weight (the smaller
    # swing, opp_torque_weight, the default), and lost without both
    assert not m['loss_of_control'], m['loss_of_control_reason']
    from aftdo_ros.core.controllers import reduced_attitude
    monkeypatch.setitem(reduced_attitude.DEFAULT_GAINS, 'tilt_sink', False)
    m = simulate(sc, 'aftdo').metrics()
    assert m['fault_detection_delay_s'] == pytest.approx(0.024, abs=1e-9)
    assert not m['loss_of_control'], m['loss_of_control_reason']
    monkeypatch.setitem(reduced_attitude.DEFAULT_GAINS, 'opp_torque_weight', 1.0)
    m = simulate(sc, 'aftdo').metrics()
    assert m['fault_detection_delay_s'] == pytest.approx(0.024, abs=1e-9)
    assert m['loss_of_control']


def test_margin_campaign_sweeps_omega_max_motor_and_wind():
    camp = load_campaign('motor_loss_margin')
    assert camp.seeds == 3 and camp.n_runs == 7 * 4 * 2 * 3
    assert len({x.seed for x in camp_samples(camp)}) == camp.n_runs   # a seed per sample
    runs = camp.runs()
    values = [r['values'] for r in runs]
    assert sorted({v['omega_max'] for v in values}) == [
        900.0, 920.0, 930.0, 940.0, 948.0, 980.0, 1020.0]
    assert sorted({v['motor'] for v in values}) == [1, 2, 3, 4]
    s = [x for x in camp_samples(camp) if x.values['omega_max'] == 920.0
         and x.values['motor'] == 3][0]
    sc = scenario_for(camp, s)
    assert sc.params.omega_max == 920.0 and sc.nominal_params.omega_max == 920.0
    assert sc.estimator == 'shared'
    assert [f.motor for f in sc.faults if f.kind == 'motor_failure'] == [3]
    assert sc.duration == pytest.approx(8.5 + 5.0)


def camp_samples(camp):
    from aftdo_ros.campaign.spec import samples
    return samples(camp)


def test_tiny_margin_campaign_runs_and_gives_a_boundary(tmp_path):
    pytest.importorskip('distributed')
    from aftdo_ros.campaign.engine import run_campaign
    data = yaml.safe_load((ROOT / 'config' / 'campaigns' / 'motor_loss_margin.yaml')
                          .read_text())
    data = copy.deepcopy(data)
    data['axes'] = {'omega_max': [700.0, 1020.0], 'motor': [2], 'wind_speed': [0.0],
                    'fault_time': 2.0, 'post_fault': 3.0}
    data['report'] = {}
    data['seeds'] = 1
    camp = campaign_from_dict(data, source='tiny',
                              folder=ROOT / 'config' / 'campaigns')
    res = run_campaign(camp, tmp_path, workers=1, progress=False, dashboard=False,
                       report=False, log=lambda m: None)
    assert res['ran'] == 2 and res['failed'] == 0
    rows = [json.loads(line) for line in (tmp_path / 'runs.jsonl').read_text().splitlines()
            if line.strip()]
    by = {r['omega_max']: r for r in rows}
    # 700 rad/s: the two rotors orthogonal to the lost arm give 0.6 m g, at their limit
    # from the fault on: lost (the 2 s rule or the ground); 1020 rad/s sinks less
    assert by[700.0]['loss_of_control']
    assert by[1020.0]['max_altitude_loss_m'] < by[700.0]['max_altitude_loss_m']
    fig = _bench('motor_loss_margin_figure')
    b = fig.boundary(rows, 2, 0.0)
    assert b == (None if by[1020.0]['loss_of_control'] else 1020.0)
    assert fig.margin(948.0) == pytest.approx(2.2, abs=0.01)
    out = tmp_path / 'margin.png'
    assert fig.main([str(tmp_path), '--out', str(out)]) == 0
    assert out.stat().st_size > 1000
