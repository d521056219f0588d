"""The test suite's own set-up: each pytest-xdist worker keeps to its share of the domains."""
import os

import graph_util


def _as_worker(monkeypatch, w: int, n: int) -> None:
    monkeypatch.setenv('PYTEST_XDIST_WORKER', f'gw{w}')
    monkeypatch.setenv('PYTEST_XDIST_WORKER_COUNT', str(n))


def test_worker_shares_are_disjoint_and_cover_5_to_95(monkeypatch):
    for n in (1, 2, 3):
        shares = []
        for w in range(n):
            _as_worker(monkeypatch, w, n)
            shares.append(set(graph_util.worker_domains()))
        assert set().union(*shares) == set(range(5, 96)), n
        assert sum(len(s) for s in shares) == 91, n


def test_fresh_domain_stays_in_the_share_without_repeats(monkeypatch):
    _as_worker(monkeypatch, 1, 2)
    monkeypatch.setenv('ROS_DOMAIN_ID', '34')
    monkeypatch.setattr(graph_util, '_domains', {'runs': 0, 'start': 0})
    mine = graph_util.worker_domains()
    got = [graph_util.fresh_domain() for _ in mine]
    assert sorted(got) == mine and 34 not in got[:-1]
    assert got[0] == 36 and got[-1] == 34
    assert os.environ['ROS_DOMAIN_ID'] == '34'
