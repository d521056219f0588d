"""The isolator's replay over a logged run (bench/isolation_replay.py) gives the
closed loop's first decision, so the tuning it serves cannot drift from the isolator."""
import importlib.util
from pathlib import Path

import pytest


def _bench():
    path = Path(__file__).resolve().parents[1] / 'bench' / 'isolation_replay.py'
    spec = importlib.util.spec_from_file_location('isolation_replay', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _closed_loop(ir, case, seed, duration, setting):
    """(motor, t_detect) of the first isolation of the closed-loop run, None without."""
    from aftdo_ros.core.simulator import simulate
    sc = ir.scenario(case, seed, 'shared', duration)
    if setting:
        object.__setattr__(sc, 'isolation', dict(setting))
    ev = simulate(sc, 'aftdo').isolation_events
    return (ev[0]['motor'], ev[0]['t_detect']) if ev else None


# a true loss (motor 1 at 920 rad/s, 12 ms) and a held pitch gyro that isolates a healthy
# motor 3 with the defaults (training seed 32, docs/motor_loss.md "Not solved") and none
# with margin 0; each with the defaults and a setting that changes the decision's path
@pytest.mark.parametrize('case,seed,duration', [('loss920 1', 31, 8.7),
                                                ('dropout q', 32, 9.0)])
def test_replay_is_the_closed_loop(tmp_path, case, seed, duration):
    ir = _bench()
    ir.build_one((case, seed, 'shared', str(tmp_path), duration))
    assert ir.log_path(tmp_path, case, seed).exists()
    settings = [{}, {'onset_margin': 0.0}, {'onset_quiet': 0.0}]
    got = ir.replay_one((case, seed, 'shared', str(tmp_path), settings))
    want = [_closed_loop(ir, case, seed, duration, s) for s in settings]
    assert got['dec'] == want
    if case.startswith('loss920'):
        assert got['t_loss'] == pytest.approx(8.5)
        assert [d[0] for d in want] == [1, 1, 1]
    else:
        assert want[0] is not None and want[0][0] == 3 and want[1] is None


def test_setting_parse_and_refusals():
    ir = _bench()
    assert ir.parse_setting('onset_quiet=0.08,onset_margin=0') == {
        'onset_quiet': 0.08, 'onset_margin': 0.0}
    assert ir.parse_setting('') == {}
    from aftdo_ros.core.errors import ConfigError
    with pytest.raises(ConfigError):
        ir.parse_setting('band_margin=0.01')
    with pytest.raises(ValueError, match='not replayable'):
        ir.first_decision(ir.scenario('noise x4', 31), None, {'tau_filter': 0.01})
