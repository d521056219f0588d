"""Overload: four realtime paper_b graphs started together on the shared cores.

Realtime degrades gracefully instead of skipping (docs/nodes.md "realtime"):
when the machine cannot keep up, sim time slows (real-time factor < 1) and
the plant never advances with stale commands, so every flight ends without
loss of control, each reporting the factor it ran at. Each graph runs on its
own private domain (``graph_util.fresh_domain``, no recorder).
"""
import pytest

from aftdo_ros import launcher
import graph_util

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.realtime, pytest.mark.timeout(900)]

N_GRAPHS = 4
DURATION = 10.0   # s of sim time: past paper_b's faults at 8.5 s


def test_four_realtime_graphs_at_once_keep_control(tmp_path):
    graphs = []
    for i in range(N_GRAPHS):
        cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='realtime',
                                   out=str(tmp_path / f'g{i}'), duration=DURATION,
                                   domain_id=graph_util.fresh_domain(), record=False)
        graphs.append(launcher.Graph(cfg))
    try:
        for g in graphs:
            g.start()
        oks = [g.wait(timeout=600.0) for g in graphs]
    finally:
        codes = [g.stop() for g in graphs]
    rows = []
    for i, (g, ok, c) in enumerate(zip(graphs, oks, codes)):
        sim = g.stats()['sim_node']
        rows.append((i, ok, sim['ticks'], sim.get('loss_of_control'),
                     sim.get('real_time_factor'), sim.get('slowed_s'), sim.get('degraded')))
        print(f'graph {i}: ok {ok}, ticks {sim["ticks"]}, loss of control '
              f'{sim.get("loss_of_control")}, real-time factor '
              f'{sim.get("real_time_factor"):.3f}, sim time slowed {sim.get("slowed_s"):.2f} s, '
              f'degraded {sim.get("degraded")}, codes {c}')
    for i, ok, ticks, loss, rtf, _slowed, _deg in rows:
        assert ok, i
        assert loss is None, (i, loss)
        assert ticks == int(DURATION * 250), i
        assert rtf is not None and 0.0 < rtf <= 1.05, (i, rtf)
