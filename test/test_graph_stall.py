"""A stalled fault injector in realtime: the flight survives on the fallback paths.

The fault injector sits twice on the command path (sim/odom -> sensors/odom,
control/motor_cmd -> sim/motor_cmd). A chaos run once saw its output stop for
1.00 s, longer than the plant's hold_s (0.5 s), and the motors were cut. Here
the stall is made on purpose: the injector is SIGSTOPped in a calm realtime
hover while the plant flies 1.5 s of sim time, then SIGCONTed. The readers of sensors/odom
must run on the true state (sim/odom) while it is silent: estimator_node with
the shared estimator (the default; the controllers read its estimate, which
goes on), the controllers with ``--estimator none`` (the second run of the
fallback test), and the plant must apply
the nominal commands (control/motor_cmd) while sim/motor_cmd is silent, both
must be counted and reported, and the vehicle must stay within 0.2 m. With
the fallbacks off (the parameters at 0) the same stall loses the vehicle,
which shows the test measures the fallbacks and not an easy stall.
"""
import signal
import time

import numpy as np
import pytest

from aftdo_ros import launcher
from aftdo_ros.bench.graph import Probe
import graph_util
from graph_util import hover_scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.realtime, pytest.mark.timeout(600)]

STALL_AT_S = 3.0      # sim time of the SIGSTOP (at most)
STALL_S = 1.5         # sim seconds the plant flies while the injector is stopped
FLIGHT_S = 9.0        # the hover's length


def _stalled_flight(tmp_path, name: str, fallback: bool, estimator: str = 'shared'):
    sc = hover_scenario(tmp_path / f'{name}.yaml', 'calm_hover', FLIGHT_S)
    cfg = launcher.GraphConfig(scenario=str(sc), controller='aftdo', mode='realtime',
                               out=str(tmp_path / name), record=False, estimator=estimator,
                               domain_id=graph_util.fresh_domain())
    if not fallback:
        cfg.params = {'sim_node': {'bypass_s': 0.0},
                      'estimator_node': {'truth_fallback_s': 0.0},
                      'position_node': {'truth_fallback_s': 0.0},
                      'attitude_node': {'truth_fallback_s': 0.0}}
    probe = Probe(['sim/odom', 'sensors/odom'])
    cfg.extra_subscribers = probe.names
    graph = launcher.Graph(cfg)
    graph.start()
    try:
        _wait_until_flown(graph, probe, STALL_AT_S)
        _stall_injector(graph, probe, STALL_S)
        graph.wait(timeout=300.0)
    finally:
        graph.stop()
        probe.close()
    recs = sorted(probe.snapshot('sim/odom'), key=lambda r: r[1])
    x = np.array([r[2] for r in recs])
    err = np.linalg.norm(x[:, :3] - [0.0, 0.0, 5.0], axis=1)
    _print_stall(probe, recs[-1][1] * 1e-9)
    return graph.stats(), err


def _wait_until_flown(graph, probe, t_s: float) -> None:
    """Return once the realtime run has flown about ``t_s`` of sim time.

    That is when the probe has a ``sim/odom`` stamped at ``t_s``, or when ``t_s``
    of wall time has passed since tick 0 (``run/info``'s epoch is the ROS clock
    at tick 0): realtime sim time never runs ahead of the wall clock, so a
    probe that falls behind the graph (a loaded machine) cannot push the stall
    towards the end of the flight.
    """
    deadline = time.monotonic() + 300.0
    while time.monotonic() < deadline:
        s = probe.latest_stamp('sim/odom')
        if s is not None and s >= t_s * 1e9:
            return
        if probe.epoch_ns and time.time_ns() - probe.epoch_ns >= t_s * 1e9:
            return
        assert graph.procs['sim_node'].poll() is None, 'the run ended before the stall'
        time.sleep(0.01)
    raise AssertionError(f'the run did not reach {t_s} s of sim time in 300 s')


def _stall_injector(graph, probe, stall_s: float) -> None:
    """SIGSTOP the fault injector until the plant has flown ``stall_s`` of sim time without
    it (the probe's newest ``sim/odom`` stamp moved on by ``stall_s``), or the run ended;
    then SIGCONT it. Counted in sim time, so a loaded machine, on which realtime sim time
    slows, does not shorten the stall the plant sees."""
    t0 = probe.latest_stamp('sim/odom') or 0
    graph.kill('fault_injector_node', signal.SIGSTOP)
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and graph.procs['sim_node'].poll() is None:
            s = probe.latest_stamp('sim/odom')
            if s is not None and s - t0 >= stall_s * 1e9:
                break
            time.sleep(0.01)
    finally:
        graph.kill('fault_injector_node', signal.SIGCONT)


def _print_stall(probe, t_end_s: float) -> None:
    """Print when the probe saw the injector's output (sensors/odom) stop: the longest gap
    between arrivals and the stamp of the last message before it (on SIGCONT the injector
    forwards its backlog, so the stamps themselves have no gap). For the reader of a
    failure; a probe that lags the graph shortens the gap, so it is not asserted."""
    recs = sorted(probe.snapshot('sensors/odom'), key=lambda r: r[0])
    if len(recs) < 2:
        print(f'stall: the probe saw {len(recs)} sensors/odom')
        return
    gaps = np.diff([r[0] * 1e-9 for r in recs])
    i = int(np.argmax(gaps))
    print(f'stall: no sensors/odom for {gaps[i]:.3f} s of wall time after the tick at '
          f'{recs[i][1] * 1e-9:.3f} s (flight end {t_end_s:.3f} s)')


#: the nodes that read sensors/odom, which fall back on sim/odom while it is silent
READERS = {'shared': ('estimator_node',), 'none': ('position_node', 'attitude_node')}


@pytest.mark.parametrize('estimator', ['shared', 'none'])
def test_injector_stall_is_flown_through_on_the_fallbacks(tmp_path, estimator):
    stats, err = _stalled_flight(tmp_path, 'on', fallback=True, estimator=estimator)
    sim = stats['sim_node']
    print(f'fallbacks on ({estimator}): max error {err.max() * 1e3:.1f} mm, sim events '
          f'{sim["events"]}, bypass {sim.get("bypass_s")} s, truth ticks '
          f'{[(n, st.get("truth_ticks")) for n, st in sorted(stats.items())]}')
    assert sim['loss_of_control'] is None, sim['loss_of_control']
    assert err.max() < 0.2, err.max()
    # the plant applied nominal commands for part of the stall, and said so
    assert sim['bypass_s'] > 0.3, sim
    assert sim['events'].get('injector_bypass', 0) >= 1, sim['events']
    assert 'motor_cut' not in sim['events'], sim['events']
    for node in READERS[estimator]:
        st = stats[node]
        assert st['truth_ticks'] > 0, (node, st)
        assert st['events'].get('truth_fallback', 0) >= 1, (node, st['events'])
    # the injector came back: its output was used again after the stall
    assert sim['received']['sim/motor_cmd'] > 0.7 * sim['ticks'], sim['received']
    # at 250 Hz, 1.5 s of stall are ~375 ticks: most of the flight ran on the injector
    last = READERS[estimator][-1]
    assert stats[last]['truth_ticks'] < 0.5 * sim['ticks'], stats[last]


def test_without_the_fallbacks_the_same_stall_cuts_the_motors(tmp_path):
    stats, err = _stalled_flight(tmp_path, 'off', fallback=False)
    sim = stats['sim_node']
    print(f'fallbacks off: max error {err.max() * 1e3:.1f} mm, sim events {sim["events"]}')
    assert sim['events'].get('motor_cut', 0) > 0, sim['events']
    assert err.max() > 0.2, err.max()
