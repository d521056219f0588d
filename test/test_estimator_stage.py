"""The shared state estimator as a pipeline stage (docs/estimation.md#in-the-pipeline).

With ``estimator: shared`` (the default) the position and attitude controllers of
every family and the observer read the estimate (``StateEstimator.measurement()``
of the measurement and the previous command), with ``none`` the raw measurement;
either as a node decodes it from its odometry message (``stages.odometry_wire``).
"""
import numpy as np
import pytest

from aftdo_ros.core import pipeline, registry
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.estimation import StateEstimator
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

DURATION = 3.0


def _spy(monkeypatch):
    """Record the measurement argument of every observer, position and attitude update."""
    seen = {'observer': [], 'position': [], 'attitude': []}
    for key, cls in (('observer', pipeline.ObserverStage), ('position', pipeline.PositionStage),
                     ('attitude', pipeline.AttitudeStage)):
        orig = cls.update

        def update(self, t, y13, *rest, _orig=orig, _key=key):
            seen[_key].append((float(t), np.array(y13, dtype=float)))
            return _orig(self, t, y13, *rest)
        monkeypatch.setattr(cls, 'update', update)
    return seen


def _wire(y):
    """``y`` (13,) as a node decodes it from its odometry (``stages.odometry_wire``)."""
    from aftdo_ros.core import stages
    out = np.empty(13)
    stages.odometry_wire(np.ascontiguousarray(y[:13], dtype=float), out)
    return out


def _expected_estimates(sc, res):
    """The estimator fed the run's measurements and previous commands, per tick (both ends
    through the odometry wire: sensors/odom in, estimator/odom out)."""
    est = StateEstimator(sc.nominal_params, sc.control_dt, noise=sc.noise)
    prev = np.full(4, float(sc.params.hover_speed))
    out = []
    for k in range(res.n):
        est.step(_wire(res.y[k]), prev, float(res.t[k]))
        out.append(_wire(est.measurement()))
        prev = res.motor_cmd[k]
    return np.array(out)


@pytest.mark.parametrize('controller', registry.CONTROLLERS)
def test_every_family_and_its_observer_read_the_shared_estimate(controller, monkeypatch):
    sc = load_scenario('paper_b', duration=DURATION, estimator='shared')
    observer = 'aftdo' if registry.DEFAULT_OBSERVER[controller] == 'none' else None
    seen = _spy(monkeypatch)
    res = simulate(sc, controller, observer=observer, compiled=False)
    assert res.info['estimator'] == 'shared' and res.metrics()['estimator'] == 'shared'
    expected = _expected_estimates(sc, res)
    by_t = {round(t / sc.control_dt): k for k, t in enumerate(res.t)}
    for key in ('observer', 'position', 'attitude'):
        calls = seen[key]
        assert len(calls) >= res.n // sc.position_every, key
        for t, y in calls:
            k = by_t[round(t / sc.control_dt)]
            assert np.array_equal(y, expected[k]), (key, t)
    # the estimate is not the raw measurement (the test would not notice a raw path)
    k = res.n - 1
    assert np.abs(expected[k, :3] - res.y[k, :3]).max() > 1e-4
    # the compiled loop feeds the same estimate: same flight bit for bit
    monkeypatch.undo()
    fast = simulate(sc, controller, observer=observer, compiled=True)
    assert np.array_equal(fast.state, res.state) and np.array_equal(fast.motor_cmd,
                                                                    res.motor_cmd)


@pytest.mark.parametrize('controller', ['aftdo', 'pid'])
def test_estimator_none_passes_the_raw_measurement(controller, monkeypatch):
    sc = load_scenario('paper_b', duration=1.0, estimator='none')
    seen = _spy(monkeypatch)
    res = simulate(sc, controller, observer='aftdo', compiled=False)
    assert res.info['estimator'] == 'none'
    for key in ('observer', 'position', 'attitude'):
        for t, y in seen[key]:
            k = int(round(t / sc.control_dt))
            assert np.array_equal(y, _wire(res.y[k])), (key, t)


def test_the_default_estimator_is_shared():
    sc = load_scenario('paper_b', duration=1.0)
    assert sc.estimator == registry.DEFAULT_ESTIMATOR == 'shared'
    assert registry.check_estimator(None) == registry.check_estimator('') == 'shared'
    assert simulate(sc, 'pid').info['estimator'] == 'shared'
    assert registry.ESTIMATOR_NODE in registry.graph_nodes()


def test_shared_and_none_fly_differently():
    a = simulate(load_scenario('paper_b', duration=2.0, estimator='none'), 'smc')
    b = simulate(load_scenario('paper_b', duration=2.0, estimator='shared'), 'smc')
    assert not np.array_equal(a.motor_cmd, b.motor_cmd)


def test_estimator_names_are_checked():
    with pytest.raises(ConfigError, match='estimator'):
        load_scenario('paper_b', estimator='ekf')
    with pytest.raises(ConfigError, match='estimator'):
        pipeline.EstimatorStage(load_scenario('paper_b'), 'ekf')


def test_stage_reset_and_repeated_tick():
    sc = load_scenario('paper_b', duration=1.0, estimator='shared')
    stage = pipeline.EstimatorStage(sc)
    x = sc.initial_state()[:13]
    u = np.full(4, float(sc.params.hover_speed))
    a0 = stage.update(0.0, x, u)
    y1 = x.copy()
    y1[2] += 0.01
    a1 = stage.update(sc.control_dt, y1, u)
    assert np.array_equal(stage.update(sc.control_dt, x, u), a1)   # same t: cached
    stage.reset()
    assert np.array_equal(stage.update(0.0, x, u), a0)
    assert np.array_equal(stage.update(sc.control_dt, y1, u), a1)
    pose, twist = stage.odometry_covariance()
    assert pose.shape == twist.shape == (6, 6) and np.all(np.diag(pose) > 0.0)
