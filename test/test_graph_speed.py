"""The graph-speed changes keep the bytes: message builders, profiler, side-by-side bench.

The builders of aftdo_ros/messages.py (Python floats once, stamps set in
place) give the same serialized message, byte for byte, as the field-by-field
builders they replaced (kept in aftdo_ros/bench/_baseline.py as the baseline
of ``aftdo bench graph --profile --ablate``), for random values and for the
edge cases (-0.0, NaN, inf, huge and tiny numbers, large stamps).
"""
import math

import numpy as np
import pytest

from aftdo_ros import messages as m
from aftdo_ros.bench import _baseline, _modes, _profile

EDGE = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e-308, 5e-324, 1.0 / 3.0]


def _ser(msg) -> bytes:
    from rclpy.serialization import serialize_message
    return bytes(serialize_message(msg))


def _inputs(rng, n):
    yield rng.standard_normal(n) * 10.0 ** rng.integers(-6, 6)
    for k in range(3):
        yield np.array([EDGE[(i + k) % len(EDGE)] for i in range(n)])


@pytest.mark.parametrize('seed', range(5))
def test_builders_give_the_bytes_of_the_field_by_field_builders(seed):
    rng = np.random.default_rng(seed)
    stamps = [0, 1, 999_999_999, 1_000_000_000, int(rng.integers(0, 2 ** 62))]
    for t_ns in stamps:
        assert _ser(m.clock(t_ns)) == _ser(_baseline.clock(t_ns))
        assert m.to_time(t_ns) == _baseline.to_time(t_ns)
        for x in [rng.standard_normal(17), np.r_[rng.standard_normal(6), 0, 0, 0, 1,
                                                   rng.standard_normal(7)]]:
            assert _ser(m.odometry(x, t_ns)) == _ser(_baseline.odometry(x, t_ns))
        for v in list(_inputs(rng, 6)):
            assert _ser(m.accel(v, t_ns)) == _ser(_baseline.accel(v, t_ns))
        for v in list(_inputs(rng, 4)):
            assert _ser(m.joint_state(v, t_ns)) == _ser(_baseline.joint_state(v, t_ns))
            eff = np.abs(v) if seed % 2 else v
            with np.errstate(invalid='ignore'):
                assert _ser(m.effectiveness_state(eff, t_ns)) == _ser(
                    _baseline.effectiveness_state(eff, t_ns))
            assert _ser(m.quaternion(v, t_ns)) == _ser(_baseline.quaternion(v, t_ns))
        for v in list(_inputs(rng, 3)):
            assert _ser(m.vector3(v, t_ns, 'odom')) == _ser(_baseline.vector3(v, t_ns, 'odom'))
            yaw = float(rng.uniform(-4.0, 4.0))
            assert _ser(m.reference(v, yaw, t_ns)) == _ser(_baseline.reference(v, yaw, t_ns))


def test_profiler_counts_exclusive_time_per_frame():
    prof = _profile.Profiler()

    def inner():
        return prof.call('', 'build', 'odometry', lambda: sum(range(20000)))

    def outer(msg):
        prof.call('', 'publish', 'sim/odom', inner)
        return msg
    assert prof.call('sim_node', 'callback', 'control/motor_cmd', outer, 7) == 7
    rows = {(e['node'], e['kind'], e['key']): e for e in prof.entries()}
    # the innermost frames are counted under the node of the enclosing callback
    assert set(rows) == {('sim_node', 'callback', 'control/motor_cmd'),
                         ('sim_node', 'publish', 'sim/odom'), ('sim_node', 'build', 'odometry')}
    assert all(e['calls'] == 1 for e in rows.values())
    build = rows[('sim_node', 'build', 'odometry')]
    cb = rows[('sim_node', 'callback', 'control/motor_cmd')]
    assert build['wall_s'] > 0 and build['cpu_s'] > 0
    assert cb['wall_s'] < build['wall_s']        # its own time only, not the nested build
    assert prof.window[0] is not None and prof.window[1] is not None


def test_tick_table_per_tick_and_other_threads():
    result = {'run': {'ticks': 100}, 'profiles': {'graph_container': {
        'window_cpu_s': 0.5, 'entries': [
            {'node': 'sim_node', 'kind': 'callback', 'key': 'a', 'calls': 200,
             'wall_s': 0.2, 'cpu_s': 0.1},
            {'node': 'graph_container', 'kind': 'executor', 'key': 'spin_once',
             'calls': 300, 'wall_s': 0.4, 'cpu_s': 0.2}]}}}
    t = _modes.tick_table(result)
    assert t[('sim_node', 'callback', 'a')] == pytest.approx((2.0, 2000.0, 1000.0))
    assert t[('graph_container', 'process', 'all threads')][2] == pytest.approx(5000.0)
    assert t[('graph_container', 'process', 'other threads')][2] == pytest.approx(2000.0)


def test_scenario_at_another_control_rate(tmp_path):
    from aftdo_ros.core.scenario import load_scenario
    path = _modes.scenario_at('paper_b', 500.0, tmp_path)
    sc = load_scenario(path)
    base = load_scenario('paper_b')
    assert sc.control_hz == 500.0 and sc.position_hz == base.position_hz
    assert sc.name == base.name and sc.n_ticks == 2 * base.n_ticks
