"""Scenario loading and validation."""
import math

import numpy as np
import pytest
import yaml

from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.scenario import load_scenario, scenario_from_dict

SHIPPED = ['paper_a', 'paper_b', 'loe_sweep', 'circle_gusts', 'sensor_bias']


@pytest.mark.parametrize('name', SHIPPED)
def test_shipped_scenarios_load(name):
    sc = load_scenario(name)
    assert sc.name == name
    assert sc.plant_dt == 0.001 and sc.control_hz == 250.0 and sc.position_hz == 50.0
    assert sc.substeps == 4 and sc.position_every == 5
    assert sc.n_ticks == round(sc.duration * 250)
    assert sc.fault_time == 8.5
    assert sc.initial_state().shape == (17,)


def test_paper_scenarios_content():
    a = load_scenario('paper_a')
    b = load_scenario('paper_b')
    assert {f.kind for f in a.faults} == {'motor_failure', 'sensor_bias'}
    loe = [f for f in b.faults if f.kind == 'loe']
    assert sorted(f.motor for f in loe) == [2, 3]
    assert all(f.efficiency == 0.9 and f.start == 8.5 for f in loe)
    assert any(f.kind.startswith('sensor') for f in b.faults)
    for sc in (a, b):
        assert sc.reference['position'][2] == 5.0
        assert sc.wind[0].kind == 'constant'


def test_overrides():
    sc = load_scenario('paper_b', preset='paper', seed=7, duration=3.0)
    assert sc.preset == 'paper' and sc.params.inertia[0] == 1.25
    assert sc.seed == 7 and sc.duration == 3.0 and sc.n_ticks == 750


def test_circle_reference_derivatives():
    """Velocity and acceleration of the circle are the derivatives of its position,
    and the phase ramp starts from rest."""
    sc = load_scenario('circle_gusts')
    p0, v0, _, _ = sc.reference_at(0.0)
    np.testing.assert_allclose(v0, 0.0, atol=1e-12)
    np.testing.assert_allclose(p0, [2.0, 0.0, 5.0])
    h = 1e-5
    for t in (1.0, 2.9, 3.1, 10.0):
        p1, v1, a1, _ = sc.reference_at(t - h)
        p2, v2, a2, _ = sc.reference_at(t + h)
        _, v, a, _ = sc.reference_at(t)
        np.testing.assert_allclose((p2 - p1) / (2 * h), v, atol=1e-6)
        np.testing.assert_allclose((v2 - v1) / (2 * h), a, atol=1e-4)
    p, _, _, _ = sc.reference_at(20.0)
    assert math.hypot(p[0], p[1]) == pytest.approx(2.0)


def test_a_scenario_is_one_flight():
    """Sweeps are campaigns: a scenario has no ``sweep`` block."""
    with pytest.raises(ConfigError, match="unknown key 'sweep'"):
        scenario_from_dict({'duration': 1.0, 'sweep': {'motor': 1, 'efficiency': [0.9]}})
    assert load_scenario('loe_sweep').faults[0].kind == 'loe'


BASE = {'preset': 'realistic', 'duration': 5.0,
        'reference': {'kind': 'hover', 'position': [0.0, 0.0, 5.0]}}


@pytest.mark.parametrize('patch,key', [
    ({'durration': 3.0}, 'durration'),
    ({'duration': -1.0}, 'duration'),
    ({'seed': -2}, 'seed'),
    ({'rates': {'control_hz': 300.0}}, 'plant_dt'),
    ({'rates': {'position_hz': 60.0}}, 'position_hz'),
    ({'rates': {'bogus': 1.0}}, 'rates.bogus'),
    ({'reference': {'kind': 'square'}}, 'reference.kind'),
    ({'reference': {'kind': 'circle', 'radius': 1.0, 'period': -3.0, 'altitude': 5.0}},
     'reference.period'),
    ({'faults': [{'kind': 'loe', 'motor': 7, 'efficiency': 0.5}]}, 'motor'),
    ({'faults': [{'kind': 'loe', 'motor': 1, 'efficiency': 1.5}]}, 'efficiency'),
    ({'wind': [{'kind': 'constant', 'velocity': [1.0]}]}, 'velocity'),
    ({'gains': {'lqr': {}}}, 'gains.lqr'),
    ({'gains': {'aftdo': {'yaw': {}}}}, 'gains.aftdo.yaw'),
    ({'observers': {'kalman': {}}}, 'observers.kalman'),
    ({'observers': {'aftdo': {'mu': -1.0}}}, 'observers.aftdo'),
    ({'observers': {'ndo': {'l': 3.0}}}, 'observers.ndo'),
    ({'gains': {'smc': {'position': {'kk': 1.0}}}}, 'gains.smc.position.kk'),
    ({'gains': {'pid': {'attitude': {'phi': -1.0}}}}, 'gains.pid.attitude.phi'),
    ({'limits': {'tilt_max_deg': 85.0}}, 'tilt_max_deg'),
    ({'preset': 'nonexistent'}, 'preset'),
])
def test_errors_name_the_key(patch, key):
    data = dict(BASE)
    data.update(patch)
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
        scenario_from_dict(data)


def test_load_from_path_and_bad_yaml(tmp_path):
    f = tmp_path / 'mine.yaml'
    f.write_text(yaml.safe_dump(BASE))
    sc = load_scenario(str(f))
    assert sc.name == 'mine' and sc.faults == [] and sc.fault_time is None
    bad = tmp_path / 'bad.yaml'
    bad.write_text('duration: [1, 2\n')
    with pytest.raises(ConfigError, match='YAML'):
        load_scenario(str(bad))
    with pytest.raises(ConfigError, match='not found'):
        load_scenario('no_such_scenario')
