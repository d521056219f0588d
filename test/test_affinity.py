"""CPU placement of the graph's processes (aftdo_ros.affinity, the launcher's pinning)."""
import os
import subprocess
import sys

import pytest

from aftdo_ros import affinity, launcher
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.launch_support import CONTAINER

REC = launcher.RECORDER
SEPARATE = ['sim_node', 'fault_injector_node', 'estimator_node', 'observer_node',
            'position_node', 'attitude_node']


def test_auto_pins_the_composed_graph_and_the_recorder_apart():
    got = affinity.placement([REC, CONTAINER], CONTAINER, REC, 'auto', cpus={0, 1})
    assert got == {CONTAINER: {0}, REC: {1}}
    got = affinity.placement([REC, CONTAINER], CONTAINER, REC, 'auto', cpus={2, 5, 7})
    assert got == {CONTAINER: {2}, REC: {5, 7}}


@pytest.mark.parametrize('procs,cpus,pin', [
    ([REC, CONTAINER], {0, 1}, 'off'),          # switched off
    ([CONTAINER], {0, 1}, 'auto'),              # no recorder
    ([REC] + SEPARATE, {0, 1}, 'auto'),         # separate processes
    ([REC, CONTAINER], {3}, 'auto'),            # one usable CPU
])
def test_nothing_is_pinned_otherwise(procs, cpus, pin):
    assert affinity.placement(procs, CONTAINER, REC, pin, cpus=cpus) == {}


def test_policy_from_the_environment(monkeypatch):
    monkeypatch.setenv(affinity.PIN_ENV, 'off')
    assert affinity.policy() == 'off'
    assert affinity.placement([REC, CONTAINER], CONTAINER, REC, cpus={0, 1}) == {}
    assert affinity.policy('auto') == 'auto'     # the explicit value wins
    monkeypatch.delenv(affinity.PIN_ENV)
    assert affinity.policy() == 'auto'
    with pytest.raises(ValueError, match='pinned'):
        affinity.policy('pinned')


def test_a_bad_policy_is_a_config_error():
    with pytest.raises(ConfigError, match='cpu_pin'):
        launcher.Graph(launcher.GraphConfig(scenario='paper_b', cpu_pin='always'))


def test_launcher_placement(tmp_path, monkeypatch):
    monkeypatch.delenv(affinity.PIN_ENV, raising=False)
    cfg = dict(scenario='paper_b', out=str(tmp_path / 'o'), domain_id=42)
    composed = launcher.Graph(launcher.GraphConfig(compose=True, **cfg))
    want = affinity.placement([REC, CONTAINER], CONTAINER, REC, 'auto')
    assert composed.pinning == want
    if len(affinity.usable_cpus()) >= 2:
        assert set(composed.pinning) == {CONTAINER, REC}
        assert not composed.pinning[CONTAINER] & composed.pinning[REC]
    assert launcher.Graph(launcher.GraphConfig(compose=True, cpu_pin='off', **cfg)).pinning == {}
    assert launcher.Graph(launcher.GraphConfig(compose=True, env={affinity.PIN_ENV: 'off'},
                                               **cfg)).pinning == {}
    assert launcher.Graph(launcher.GraphConfig(**cfg)).pinning == {}
    assert launcher.Graph(launcher.GraphConfig(compose=True, record=False, **cfg)).pinning == {}


@pytest.mark.skipif(len(affinity.usable_cpus()) < 2, reason='needs two usable CPUs')
def test_threads_started_after_the_pin_inherit_it():
    # the launcher pins a process right after its start: every thread created later
    # (the DDS threads) runs on the pinned CPUs
    cpu = min(affinity.usable_cpus())
    code = ('import os, sys, threading\n'
            'sys.stdin.readline()\n'
            'out = []\n'
            't = threading.Thread(target=lambda: out.append(os.sched_getaffinity(0)))\n'
            't.start(); t.join()\n'
            'print(sorted(os.sched_getaffinity(0)), sorted(out[0]))\n')
    p = subprocess.Popen([sys.executable, '-c', code], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    assert affinity.pin(p.pid, {cpu})
    out, _ = p.communicate('go\n', timeout=30)
    assert out.split() == [f'[{cpu}]', f'[{cpu}]']
    assert not affinity.pin(p.pid, set())       # nothing to pin: nothing done
    assert os.sched_getaffinity(0) == affinity.usable_cpus()


def test_the_fastdds_profile_suppresses_nacks_for_20_ms():
    # one wake-up of a writer's event thread per suppression period, not per message
    import xml.etree.ElementTree as ET
    from aftdo_ros import topics
    ns = {'d': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    root = ET.fromstring(topics.FASTDDS_PROFILE_XML.encode())
    writers = root.findall('d:profiles/d:data_writer', ns)
    assert [w.get('is_default_profile') for w in writers] == ['true']
    dur = writers[0].find('d:times/d:nackSupressionDuration', ns)
    got = int(dur.find('d:sec', ns).text) * 10**9 + int(dur.find('d:nanosec', ns).text)
    assert got == topics.NACK_SUPPRESSION_NS == 20_000_000
