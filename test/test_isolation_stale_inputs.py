"""Loss isolator on realtime-like observer inputs: missed ticks and stale commands.

The isolator fits a rotor deficit to the one-step residual of the observer's
inputs; in realtime a tick can be missed (the "one-step" residual then spans
several periods) or the command the node holds is not the one applied over the
interval. Such ticks must reset the residual pair and not count toward a
decision (``ObserverStage.update``'s ``cmd_t``, ``LossIsolator.update``'s
``paired``); offline (no ``cmd_t``, consecutive ticks) nothing changes.
"""
import numpy as np

from aftdo_ros.core.pipeline import ObserverStage
from aftdo_ros.core.scenario import load_scenario


def _hover(scn):
    return np.asarray(scn.initial_state(), dtype=float)[:13]


def _run(stage, ticks):
    """Feed ``(t, y, cmd, cmd_t)`` ticks; return the isolation decisions."""
    out = []
    for t, y, cmd, cmd_t in ticks:
        stage.update(t, y, cmd, cmd_t)
        if stage.isolation is not None:
            out.append(stage.isolation)
    return out


def _residual_only(stage):
    """The stage with the isolator's measured-acceleration test off (``c[7]``,
    ``measured_fraction`` = 0): a command the measurement does not show has the
    signature of a held gyro, which that test also rejects; these tests check the
    pairing rule on its own."""
    stage._iso.record.c[7] = 0.0
    return stage


def _newer_command_ticks(scn, with_stamps):
    """Hover, measured at rest; from tick 100 on, for 10 ticks, the node holds the
    command of the current tick (not yet applied: the measurement does not show it)
    with motor 1 at 1.6 x hover; the applied commands are hover. (Stage without the
    motor model, so the command reaches the nominal model at once.)"""
    dt = scn.control_dt
    y = _hover(scn)
    hover = np.full(4, float(scn.nominal_params.hover_speed))
    high = hover.copy()
    high[0] *= 1.6
    ticks = []
    for k in range(200):
        t = k * dt
        if 100 <= k < 110:
            ticks.append((t, y, high, t if with_stamps else None))
        else:
            ticks.append((t, y, hover, (k - 1) * dt if with_stamps and k else None))
    return ticks


def test_newer_command_would_isolate_motor_1_without_stamps():
    """The unpaired inputs of the scenario below do trip a (false) isolation when the
    isolator is not told (the check that the scenario is a real one)."""
    scn = load_scenario('paper_b', noise_scale=0.0)
    stage = _residual_only(ObserverStage(scn, 'aftdo', motor_model=False))
    dec = _run(stage, _newer_command_ticks(scn, with_stamps=False))
    assert dec and dec[0]['motor'] == 1


def test_newer_command_does_not_isolate():
    """A command stamped at the current tick (not the one applied over the interval)
    does not count: no isolation at hover."""
    scn = load_scenario('paper_b', noise_scale=0.0)
    stage = _residual_only(ObserverStage(scn, 'aftdo', motor_model=False))
    assert _run(stage, _newer_command_ticks(scn, with_stamps=True)) == []
    full = ObserverStage(scn, 'aftdo', motor_model=False)
    assert _run(full, _newer_command_ticks(scn, with_stamps=False)) == []


def test_missed_ticks_restart_the_pair():
    """Half-rate inputs (every other tick missed, the node holding the previous
    tick's command) of a 2 s flight: every tick after a gap restarts the residual
    pair (fits 1, counts 0) and nothing is isolated."""
    from aftdo_ros.core.simulator import simulate

    scn = load_scenario('paper_b', noise_scale=0.0, duration=2.0)
    res = simulate(scn, 'aftdo')
    dt = scn.control_dt
    ys = np.asarray(res.y)
    cmds = np.asarray(res.motor_cmd)
    stage = ObserverStage(scn, 'aftdo')
    for k in range(2, ys.shape[0], 2):
        stage.update(k * dt, ys[k], cmds[k - 1], (k - 1) * dt)
        assert stage.isolation is None
        np.testing.assert_array_equal(stage._iso.fits, 1.0)
        assert not stage._iso.count.any()
