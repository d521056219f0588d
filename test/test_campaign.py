"""Campaigns: validation before anything runs, seeding, LocalCluster vs a separate
scheduler + worker, kill and resume, report, kept bags.

Every Dask process binds to 127.0.0.1 (no dashboard in the tests).
"""
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from aftdo_ros.campaign.engine import WALL_COLUMNS, run_campaign
from aftdo_ros.campaign.spec import campaign_from_dict, load_campaign, samples
from aftdo_ros.core.errors import ConfigError

pytest.importorskip('distributed')
pytest.importorskip('pyarrow')

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parent.parent


def _smoke() -> dict:
    return yaml.safe_load((ROOT / 'config' / 'campaigns' / 'smoke.yaml').read_text())


def _table(df):
    """The result table without the wall-time columns (the only ones that vary)."""
    return df.drop(columns=[c for c in WALL_COLUMNS if c in df.columns])


def _assert_same(a, b):
    a, b = _table(a), _table(b)
    assert list(a.columns) == list(b.columns)
    assert a.shape == b.shape
    assert a.equals(b), a.compare(b)


# ------------------------------------------------------------- validation
@pytest.mark.parametrize('change, words', [
    ({'axes': {'los': [0.9]}}, ['axes.los', 'unknown axis']),
    ({'axes': {'loe': []}}, ['axes.loe', 'empty grid']),
    ({'axes': {'fault_time': 'uniform(5, 3)'}}, ['axes.fault_time', 'empty range']),
    ({'axes': {'wind_speed': 'linspace(0, 8, 0)'}}, ['axes.wind_speed', 'empty range']),
    ({'axes': {'wind_speed': 'gauss(0, 1)'}}, ['axes.wind_speed', "unknown distribution 'gauss'"]),
    ({'axes': {'loe': 'uniform(0.5, 1.2)'}}, ['axes.loe', 'outside the axis domain']),
    ({'axes': {'loe': 'normal(0.9, 0.1)'}}, ['axes.loe', 'unbounded']),
    ({'axes': {'fault_time': 'uniform(2)'}}, ['axes.fault_time', 'takes 2 numbers']),
    ({'controllers': ['aftdo', 'mpc']}, ['controllers[1]', "unknown controller 'mpc'"]),
    ({'controllers': [{'controller': 'pid', 'observer': 'kalman'}]},
     ['controllers[0].observer', "'kalman'"]),
    ({'seeds': 0}, ['seeds', '>= 1']),
    ({'axes': {'motor': [1, 5]}}, ['axes.motor[1]', 'outside the axis domain']),
    ({'report': {'heatmap': ['loe', 'motor']}}, ['report.heatmap', "'motor'"]),
    ({'scenario': 'nowhere'}, ['scenario', 'nowhere']),
    ({'axes': {'faults[0].efficiency': [1.5]}}, ['faults[0].efficiency', 'invalid']),
])
def test_bad_campaign_refused_with_named_problem(change, words):
    data = _smoke()
    for k, v in change.items():
        if k == 'axes':
            data['axes'] = dict(data['axes'], **v)
        else:
            data[k] = v
    with pytest.raises(ConfigError) as err:
        campaign_from_dict(data, source='bad')
    for w in words:
        assert w in str(err.value), str(err.value)


def test_bad_campaign_refused_by_the_command_before_anything_runs(tmp_path):
    data = _smoke()
    data['axes']['wind_speed'] = 'uniform(4, 1)'
    spec = tmp_path / 'bad.yaml'
    spec.write_text(yaml.safe_dump(data))
    out = tmp_path / 'out'
    run = subprocess.run([str(BIN / 'aftdo'), 'campaign', str(spec), '--out', str(out)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert 'axes.wind_speed' in run.stderr and 'empty range' in run.stderr, run.stderr
    assert not out.exists()


# ---------------------------------------------------------------- seeding
def test_samples_are_seeded_by_campaign_seed_and_index_only():
    camp = load_campaign('paper_b_mc')
    a = samples(camp)
    b = samples(load_campaign('paper_b_mc'))
    assert [s.values for s in a] == [s.values for s in b]
    assert [s.seed for s in a] == [s.seed for s in b]
    assert len({s.seed for s in a}) == len(a) == 200
    # sample i depends only on (seed, i): a bigger campaign starts with the same samples
    data = yaml.safe_load((ROOT / 'config' / 'campaigns' / 'paper_b_mc.yaml').read_text())
    data['seeds'] = 250
    c = samples(campaign_from_dict(data))
    assert [s.values for s in c[:200]] == [s.values for s in a]
    data['seed'] = 1
    d = samples(campaign_from_dict(data))
    assert d[0].values != a[0].values
    tf = np.array([s.values['fault_time'] for s in a])
    eff = np.array([[s.values['faults[0].efficiency'], s.values['faults[1].efficiency']]
                    for s in a])
    assert tf.min() >= 7.0 and tf.max() <= 10.0 and np.ptp(tf) > 2.5
    assert eff.min() >= 0.85 and eff.max() <= 0.95
    assert not np.allclose(eff[:, 0], eff[:, 1])      # independent draws per motor
    runs = camp.runs()
    sc = runs[3]['scenario']
    assert all(f['start'] == a[3].values['fault_time'] for f in sc['faults'])
    assert sc['duration'] == a[3].values['fault_time'] + 10.0
    assert sc['faults'][0]['efficiency'] == a[3].values['faults[0].efficiency']
    assert abs(np.hypot(*sc['wind'][0]['velocity'][:2]) - a[3].values['wind_speed']) < 1e-12


def test_grid_times_seeds_times_controllers():
    camp = load_campaign('loe_wind')
    assert camp.n_runs == 9 * 5 * 4 * 2 * 4
    runs = camp.runs()
    assert [r['run'] for r in runs] == list(range(camp.n_runs))
    # the 4 controllers of one sample fly the same scenario (common random numbers)
    s0 = [r for r in runs if r['sample'] == 17]
    assert len(s0) == 4 and all(r['scenario'] == s0[0]['scenario'] for r in s0)
    assert len({r['hash'] for r in runs}) == len(runs)
    loe = sorted({r['values']['loe'] for r in runs})
    assert loe[0] == 0.6 and loe[-1] == 1.0 and len(loe) == 9


def test_noise_and_model_axes_edit_their_scenario_sections():
    from aftdo_ros.campaign.spec import apply_axes
    base = {'faults': [{'kind': 'sensor_noise', 'channel': 'z', 'value': 0.01},
                       {'kind': 'loe', 'motor': 1, 'efficiency': 0.9, 'start': 8.0}],
            'noise': {'position': 0.005, 'scale': 1.0}, 'model': {'mass': 1.1}}
    sc = apply_axes(base, {'noise_scale': 2.0, 'model_inertia': 0.8, 'loe': 0.7,
                           'fault_time': 9.0, 'post_fault': 3.0})
    assert sc['faults'][0]['value'] == 0.02 and sc['noise']['scale'] == 2.0
    assert sc['model'] == {'mass': 1.1, 'inertia': 0.8}
    assert sc['faults'][1]['efficiency'] == 0.7 and sc['duration'] == 12.0
    assert base['faults'][0]['value'] == 0.01 and base['model'] == {'mass': 1.1}


# ------------------------------------------------------------ cluster runs
@pytest.fixture(scope='module')
def local_run(tmp_path_factory):
    """The smoke campaign on a LocalCluster of 2 workers (uninterrupted)."""
    out = tmp_path_factory.mktemp('local')
    camp = load_campaign('smoke')
    res = run_campaign(camp, out, workers=2, progress=False, dashboard=False,
                       log=lambda m: None)
    return camp, out, res


def test_local_cluster_table_report_and_bags(local_run):
    camp, out, res = local_run
    df = res['table']
    assert res['ran'] == camp.n_runs == len(df) == 8 and res['failed'] == 0
    assert list(df['run']) == list(range(8))
    for col in ('seed', 'controller', 'observer', 'loe', 'fault_time', 'wind_speed',
                'overshoot_pct', 'estimation_error_pct', 'recovery_time_s', 'max_tilt_deg',
                'loss_of_control', 'loss_of_control_reason', 'wall_time_s', 'error'):
        assert col in df.columns, col
    assert set(df['controller']) == {'aftdo', 'pid'}
    assert all(a.startswith('tcp://127.0.0.1:') for a in res['addresses'])
    assert len(res['addresses']) == 3               # scheduler + 2 workers
    aftdo = df[df['controller'] == 'aftdo']         # (was test_montecarlo's summary)
    assert not aftdo['loss_of_control'].any()
    assert aftdo['estimation_error_pct'].median() < 2.0
    assert (aftdo['recovery_time_s'] <= 1.9).all()
    assert (df['wall_time_s'] > 0).all()
    import pandas as pd
    back = pd.read_parquet(out / 'results.parquet')
    _assert_same(back, df)
    assert len(pd.read_csv(out / 'results.csv')) == 8
    report = (out / 'report.md').read_text()
    assert '| aftdo | aftdo | 4 |' in report and 'aftdo sim scenarios/run' in report
    for png in ('heatmap_survival.png', 'heatmap_overshoot.png', 'cdf.png'):
        assert (out / png).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    # worst run per controller kept as a bag; its replay equals the table row
    assert len(res['bags']) == 2
    for run, folder, metrics in res['bags']:
        row = df[df['run'] == run].iloc[0]
        assert metrics['overshoot_pct'] == row['overshoot_pct']
        assert list(Path(folder).glob('*.mcap'))
        worst = df[df['label'] == row['label']]['overshoot_pct'].max()
        assert row['overshoot_pct'] == worst


def test_replay_command_reproduces_the_row(local_run):
    camp, out, res = local_run
    row = res['table'].iloc[4]
    scen = out / 'scenarios' / f"run{int(row['run']):06d}.yaml"
    assert scen.is_file()
    run = subprocess.run([str(BIN / 'aftdo'), 'sim', str(scen), '--controller',
                          row['controller'], '--observer', row['observer'], '--json',
                          '--no-progress'], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    m = json.loads(run.stdout)
    assert m['overshoot_pct'] == row['overshoot_pct']
    assert m['seed'] == row['seed']


def test_local_cluster_listens_on_loopback_only():
    psutil = pytest.importorskip('psutil')
    from aftdo_ros.campaign.engine import open_client
    with open_client(workers=1, dashboard=True) as client:
        me = psutil.Process()
        procs = [me] + me.children(recursive=True)
        ips = set()
        for p in procs:
            for c in p.net_connections(kind='inet'):
                if c.status == psutil.CONN_LISTEN:
                    ips.add(c.laddr.ip)
        assert client.dashboard_link.startswith('http://127.0.0.1:')
    assert ips == {'127.0.0.1'}, ips


def _start(cmd, log):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def test_separate_scheduler_and_worker_give_the_same_table(local_run, tmp_path):
    camp, _, res = local_run
    sfile = tmp_path / 'scheduler.json'
    log = (tmp_path / 'dask.log').open('w')
    procs = [_start([str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1', '--port', '0',
                     '--no-dashboard', '--scheduler-file', str(sfile)], log)]
    try:
        t0 = time.monotonic()
        while not sfile.is_file() and time.monotonic() - t0 < 60:
            time.sleep(0.2)
        assert sfile.is_file(), (tmp_path / 'dask.log').read_text()
        address = json.loads(sfile.read_text())['address']
        assert address.startswith('tcp://127.0.0.1:')
        procs.append(_start([str(BIN / 'dask'), 'worker', address, '--nworkers', '1',
                             '--nthreads', '1', '--host', '127.0.0.1', '--no-dashboard'],
                            log))
        out = tmp_path / 'dist'
        dist = run_campaign(camp, out, scheduler=address, progress=False, report=False,
                            log=lambda m: None)
        assert dist['ran'] == 8 and dist['failed'] == 0
        _assert_same(dist['table'], res['table'])
    finally:
        for p in procs[::-1]:
            p.send_signal(signal.SIGTERM)
        for p in procs[::-1]:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


def test_killed_campaign_resumes_to_the_same_table(tmp_path):
    # the smoke campaign with 20 seeds (80 runs of ~40 ms on one worker): long
    # enough that the kill lands mid-campaign however the runs are batched (the
    # 8-run smoke campaign finished between two 50 ms polls on a fast machine)
    spec = _smoke()
    spec['seeds'] = 20
    spec['bags'] = {'worst': 0}
    path = tmp_path / 'long.yaml'
    path.write_text(yaml.safe_dump(spec))
    camp = load_campaign(str(path))
    n = camp.n_runs
    assert n == 80
    ref = run_campaign(camp, tmp_path / 'ref', workers=2, progress=False, dashboard=False,
                       report=False, log=lambda m: None)
    assert ref['ran'] == n and ref['failed'] == 0
    out = tmp_path / 'killed'
    env = dict(os.environ, MPLBACKEND='Agg')
    cmd = [str(BIN / 'aftdo'), 'campaign', str(path), '--out', str(out), '--workers', '1',
           '--no-dashboard', '--no-progress']
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=env, start_new_session=True)
    jsonl = out / 'runs.jsonl'
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < 240:
            if jsonl.is_file() and len(jsonl.read_text().splitlines()) >= 3:
                break
            assert proc.poll() is None, 'campaign ended before it could be killed'
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)     # the command, its cluster and workers
        proc.wait(timeout=30)
    done = len(jsonl.read_text().splitlines())
    assert 3 <= done < n, done
    assert not (out / 'results.parquet').exists()
    again = subprocess.run(cmd[:-1] + ['--no-progress'], capture_output=True, text=True,
                           env=env, timeout=300)
    assert again.returncode == 2 and '--resume' in again.stderr   # refuses to overwrite
    resumed = subprocess.run(cmd + ['--resume', '--no-report'], capture_output=True,
                             text=True, env=env, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f'({done} resumed)' in resumed.stdout, resumed.stdout
    import pandas as pd
    _assert_same(pd.read_parquet(out / 'results.parquet'), ref['table'])
    rows = [json.loads(x) for x in jsonl.read_text().splitlines()]
    assert sorted(r['run'] for r in rows) == list(range(n))    # nothing ran twice


def test_warm_kernels_flies_every_pair_in_the_loop_asked_for(monkeypatch):
    """warm_kernels (the campaign workers' and scripts/warm_numba.py's warm-up) flies
    scenario B for 0.1 s per pair, with the estimator and the loop given."""
    from aftdo_ros.campaign import engine
    calls = []

    def fake_simulate(sc, controller, observer=None, compiled=None):
        calls.append((controller, observer, compiled, sc.estimator, sc.duration))
    monkeypatch.setattr(engine, 'simulate', fake_simulate)
    seconds = engine.warm_kernels([('pid', None), ('aftdo', 'aftdo')], estimator='none',
                                  compiled=False)
    assert seconds >= 0.0
    assert calls == [('pid', None, False, 'none', 0.1), ('aftdo', 'aftdo', False, 'none', 0.1)]
    plugin = engine.WarmKernels([['smc', None]])
    plugin.setup(worker=None)
    assert calls[-1][:3] == ('smc', None, None) and plugin.seconds >= 0.0
