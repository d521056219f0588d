"""Run a campaign on Dask distributed: one task per run, one row per run.

Cluster (:func:`open_client`): without a scheduler address, a
``distributed.LocalCluster`` of single-threaded worker processes (one per
core by default) bound to 127.0.0.1; with ``scheduler='tcp://host:8786'`` (or
a scheduler file), an existing cluster (``dask scheduler`` / ``dask worker``,
dask-jobqueue). Every worker warms the numba kernels once through the
:class:`WarmKernels` plugin (a 0.1 s flight of each controller), not per run.

Runs go to the workers in small chunks (:func:`chunk_size`, one task each).

Results in the output folder::

    runs.jsonl        one JSON row per finished run, appended as runs finish
                      (the checkpoint ``--resume`` reads; keyed by the run hash)
    results.parquet   the table, one row per run, sorted by run index
    results.csv       the same table
    campaign.yaml     the campaign file as run
    scenarios/        the scenario file of every reported or kept run (replay)
    bags/             MCAP bags of the selected runs (``bags:`` in the campaign)
    report.md, *.png  the campaign report (``campaign.summary``)

A row holds the run index, sample, replicate, scenario seed, controller,
observer and label, every axis value, the run hash, every metric of
``aftdo sim --json`` (dicts flattened to ``key.sub`` columns, lists as JSON
text), ``wall_time_s`` (run + metrics on the worker) and ``error`` (the
exception text if the run raised, else empty). The table is the same for any
worker count, scheduler or finishing order except the wall-time columns
(``WALL_COLUMNS``).
"""
from contextlib import contextmanager
import json
import math
import os
from pathlib import Path
import shutil
import sys
import time
import traceback
from typing import Callable, Optional

from tqdm import tqdm

from aftdo_ros.campaign.summary import write_summary, write_scenario
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.scenario import load_scenario, scenario_from_dict
from aftdo_ros.core.simulator import run_info, simulate
from aftdo_ros.recording.offline import OfflineBagRecorder

try:    # the `campaign` extra (Dask, and pandas with it): open_client names what is missing
    import dask
    from distributed import as_completed, Client, LocalCluster
    import pandas as pd
    DASK_ERROR = None
except ImportError as exc:
    DASK_ERROR = str(exc)

RESULTS_JSONL = 'runs.jsonl'
WALL_COLUMNS = ('wall_time_s', 'sim_wall_s', 'real_time_factor')
ID_COLUMNS = ('run', 'sample', 'replicate', 'seed', 'controller', 'observer', 'label', 'hash')


# ------------------------------------------------------------- worker side
def _flatten(metrics: dict) -> dict:
    out = {}
    for k, v in metrics.items():
        if isinstance(v, dict):
            for kk, vv in v.items():
                out[f'{k}.{kk}'] = vv
        elif isinstance(v, (list, tuple)):
            out[k] = json.dumps(v)
        else:
            out[k] = v
    return out


def _plain(v):
    if hasattr(v, 'item') and not isinstance(v, (str, bytes)):
        v = v.item()
    return v


def run_metrics(scenario, controller: str, observer: str, sink=None) -> dict:
    """Simulate one scenario and return the metrics of ``aftdo sim --json``."""
    res = simulate(scenario, controller, observer=observer, sink=sink)
    m = res.metrics()
    m['wall_time_s'] = res.wall_time_s
    m['real_time_factor'] = (res.n * scenario.control_dt / res.wall_time_s
                             if res.wall_time_s > 0 else None)
    return m


def run_one(spec: dict) -> dict:
    """Fly one run spec (``campaign.spec.expand``) and return its row (never raises:
    an exception becomes the row's ``error``)."""
    t0 = time.perf_counter()
    row = {k: spec[k] for k in ID_COLUMNS}
    row.update(spec['values'])
    try:
        sc = scenario_from_dict(spec['scenario'], source=spec['scenario']['name'])
        m = run_metrics(sc, spec['controller'], spec['observer'])
        m['sim_wall_s'] = m.pop('wall_time_s')
        for k in ('label', 'controller', 'observer', 'seed'):
            m.pop(k, None)
        row.update({k: _plain(v) for k, v in _flatten(m).items()})
        row['error'] = ''
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, not a dead campaign
        row['error'] = f'{type(exc).__name__}: {exc}'
        row['traceback'] = traceback.format_exc(limit=4)
        row['loss_of_control'] = None
    row['wall_time_s'] = time.perf_counter() - t0
    return row


def run_chunk(specs: list) -> list:
    """Fly a few run specs in order (one Dask task); their rows."""
    return [run_one(spec) for spec in specs]


def chunk_size(n_runs: int, n_workers: int) -> int:
    """Runs per Dask task: up to 8, with at least ~16 tasks per worker, so the
    per-task cost (scheduling, transfer) stays small beside a run (~30-60 ms) and
    a killed campaign loses at most ``workers x chunk`` runs."""
    return int(max(1, min(8, n_runs // max(1, 16 * n_workers))))


def warm_kernels(controllers, estimator=None, compiled=None) -> float:
    """Compile or load (numba disk cache) the kernels of every controller/observer
    pair with a 0.1 s flight of scenario B; return the seconds it took.

    Parameters
    ----------
    controllers : iterable of (str, str or None)
        (controller, observer) pairs.
    estimator : str, optional
        The state estimator (default: the scenario's).
    compiled : bool, optional
        ``simulate``'s loop: None the compiled loop where it exists, False the
        stage loop (the kernels the nodes call one tick at a time).
    """
    t0 = time.perf_counter()
    sc = load_scenario('paper_b', duration=0.1, estimator=estimator)
    for controller, observer in controllers:
        simulate(sc, controller, observer=observer, compiled=compiled)
    return time.perf_counter() - t0


try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:     # dask is an optional extra: the rest of the package works
    _WorkerPlugin = object


class WarmKernels(_WorkerPlugin):
    """Worker plugin: warm the numba kernels of the campaign's controllers once,
    when the worker starts (or when the plugin is registered)."""

    name = 'aftdo-warm-kernels'

    def __init__(self, controllers) -> None:
        self.controllers = [tuple(c) for c in controllers]
        self.seconds = None

    def setup(self, worker) -> None:
        """Called by the worker: fly each controller for 0.1 s."""
        self.seconds = warm_kernels(self.controllers)


# ------------------------------------------------------------- client side
def _require_dask():
    if DASK_ERROR is not None:
        raise ConfigError('aftdo campaign needs Dask distributed (the `campaign` extra: '
                          'pip install "dask[distributed]" pyarrow; scripts/setup.sh '
                          f'installs it): {DASK_ERROR}')


@contextmanager
def open_client(scheduler: Optional[str] = None, workers: Optional[int] = None,
                dashboard: bool = True):
    """A ``distributed.Client``: on ``scheduler`` (an address ``tcp://host:port`` or
    a scheduler JSON file) or on a new LocalCluster of ``workers`` single-threaded
    processes (default: one per core) bound to 127.0.0.1, dashboard on
    127.0.0.1:8787 (or the next free port) or off."""
    _require_dask()
    if scheduler:
        if os.path.isfile(scheduler):
            client = Client(scheduler_file=scheduler, timeout='30s')
        else:
            client = Client(scheduler, timeout='30s')
        try:
            yield client
        finally:
            client.close()
        return
    n = int(workers or os.cpu_count() or 1)
    # worker-saturation inf: every (uniform, independent) run is assigned to a worker
    # at once, so a worker never waits a scheduler round trip between two runs
    with dask.config.set({'distributed.worker.daemon': False,
                          'distributed.scheduler.worker-saturation': float('inf'),
                          'distributed.scheduler.worker-ttl': None,
                          'distributed.admin.system-monitor.gil.enabled': False}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host='127.0.0.1', protocol='tcp',
                               dashboard_address='127.0.0.1:8787' if dashboard else None,
                               memory_limit=0, silence_logs=40)
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()


class Checkpoint:
    """``runs.jsonl``: rows appended (and flushed) as runs finish; read back by
    ``--resume`` (a torn last line from a kill is ignored)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._f = None

    def read(self) -> dict:
        """``{hash: row}`` of the finished runs (rows with an error are not finished)."""
        rows = {}
        if not self.path.is_file():
            return rows
        for line in self.path.read_text().splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue
            if isinstance(row, dict) and 'hash' in row and not row.get('error'):
                rows[row['hash']] = row
        return rows

    def append(self, row: dict) -> None:
        """Append one row and flush it to the OS (a killed process loses nothing
        written; no fsync per row: it would cost the client more than a run)."""
        if self._f is None:
            self._f = self.path.open('a')
        self._f.write(json.dumps(row) + '\n')
        self._f.flush()

    def close(self) -> None:
        """Close the file (fsync first)."""
        if self._f is not None:
            os.fsync(self._f.fileno())
            self._f.close()
            self._f = None


def write_table(rows: list, out: Path, axis_names: list):
    """Write ``results.parquet`` and ``results.csv`` (sorted by run); return the
    ``pandas.DataFrame``."""
    # rows in run order first: the column order (first appearance) is then fixed too
    df = pd.DataFrame(sorted(rows, key=lambda r: r['run']))
    if len(df):
        first = [c for c in list(ID_COLUMNS) + list(axis_names) if c in df.columns]
        df = df[first + [c for c in df.columns if c not in first]]
    df.to_parquet(out / 'results.parquet', engine='pyarrow', index=False)
    df.to_csv(out / 'results.csv', index=False)
    return df


def select_bag_runs(df, bags: dict) -> list:
    """Run indices whose bags a campaign keeps: the ``worst`` k per controller
    label by ``metric`` (loss of control counts as worst) and the rows matching
    ``filter`` (a ``pandas.DataFrame.query`` string)."""
    chosen = []
    if not len(df):
        return chosen
    ok = df[df['error'] == ''] if 'error' in df.columns else df
    k = int(bags.get('worst') or 0)
    metric = bags.get('metric') or 'overshoot_pct'
    if k > 0:
        if metric not in ok.columns:
            raise ConfigError(f'bags.metric: {metric!r} is not a result column')
        for _, g in ok.groupby('label', sort=False):
            g = g.assign(_lost=g['loss_of_control'].fillna(False).astype(bool),
                         _m=g[metric].astype(float).fillna(math.inf))
            g = g.sort_values(['_lost', '_m', 'run'], ascending=[False, False, True])
            chosen += [int(r) for r in g['run'].head(k)]
    flt = bags.get('filter')
    if flt:
        try:
            chosen += [int(r) for r in ok.query(flt)['run']]
        except Exception as exc:  # noqa: BLE001 - pandas raises many kinds
            raise ConfigError(f'bags.filter: {flt!r}: {type(exc).__name__}: {exc}') from None
    return sorted(set(chosen))


def record_bags(runs_by_index: dict, indices: list, out: Path, log: Callable) -> list:
    """Fly the chosen runs again in this process through ``aftdo sim --out``'s bag
    writer (``recording.offline.OfflineBagRecorder``) into ``bags/``; return
    ``[(run, bag folder, metrics equal to the row)]``."""
    done = []
    for i in indices:
        spec = runs_by_index[i]
        folder = out / 'bags' / f"run{i:06d}_{spec['label']}"
        if folder.exists():
            shutil.rmtree(folder)
        folder.parent.mkdir(parents=True, exist_ok=True)
        sc = scenario_from_dict(spec['scenario'], source=spec['scenario']['name'])
        sink = OfflineBagRecorder(str(folder), info=run_info(sc, spec['controller'],
                                                             spec['observer']))
        m = run_metrics(sc, spec['controller'], spec['observer'], sink=sink)
        write_scenario(out, spec)
        done.append((i, folder, m))
        log(f'bag: run {i} ({spec["label"]}) -> {folder}')
    return done


def run_campaign(camp, out, scheduler: Optional[str] = None, workers: Optional[int] = None,
                 resume: bool = False, progress: Optional[bool] = None,
                 dashboard: bool = True, report: bool = True,
                 log: Callable = None, source_text: Optional[str] = None) -> dict:
    """Run every run of ``camp`` that is not finished yet and write the results.

    Parameters
    ----------
    camp : campaign.spec.Campaign
        A validated campaign.
    out : path
        Output folder (created). Refused if it already holds results and
        ``resume`` is false.
    scheduler : str, optional
        Address or scheduler file of an existing Dask cluster.
    workers : int, optional
        LocalCluster worker processes (default one per core).
    resume : bool
        Skip the runs whose hash is already in ``runs.jsonl``.
    progress : bool, optional
        tqdm bar on stderr (default: only when stderr is a terminal).
    dashboard : bool
        Start the LocalCluster dashboard (on 127.0.0.1).
    report : bool
        Write the Markdown/PNG report.
    log : callable
        Messages (default: print to stderr).

    Returns
    -------
    dict
        ``table`` (DataFrame), ``ran``, ``skipped``, ``failed`` (runs that raised),
        ``lost`` (loss of control), ``wall_s`` (whole call), ``run_s`` (first task
        to last result, kernels warm), ``dashboard`` (address or None),
        ``addresses`` (scheduler and workers), ``bags``, ``report`` (path or None).
    """
    log = log or (lambda msg: print(msg, file=sys.stderr))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = Checkpoint(out / RESULTS_JSONL)
    if ckpt.path.exists() and not resume:
        raise ConfigError(f'{out}: holds results of a campaign ({RESULTS_JSONL}); pass '
                          '--resume to continue it or choose another --out')
    if source_text is not None:
        (out / 'campaign.yaml').write_text(source_text)
    runs = camp.runs()
    by_hash = {r['hash']: r for r in runs}
    done = {h: row for h, row in ckpt.read().items() if h in by_hash}
    todo = [r for r in runs if r['hash'] not in done]
    t0 = time.perf_counter()
    failed = 0
    lost = 0
    link = None
    new_rows = []
    addresses = []
    run_s = 0.0
    if todo:
        with open_client(scheduler, workers, dashboard) as client:
            # without a dashboard the scheduler still serves its HTTP endpoints
            # (health, metrics) on 127.0.0.1: not a dashboard to advertise
            link = _dashboard(client) if (dashboard or scheduler) else None
            n_workers = len(client.scheduler_info(n_workers=-1).get('workers', {}))
            log(f'campaign {camp.name}: {len(todo)} runs to do ({len(done)} done) on '
                f'{n_workers} workers; scheduler {client.scheduler.address}'
                + (f'; dashboard {link}' if link else ''))
            addresses = [client.scheduler.address] + sorted(
                client.scheduler_info(n_workers=-1).get('workers', {}))
            pairs = sorted({(r['controller'], r['observer']) for r in todo})
            client.register_plugin(WarmKernels(pairs), name=WarmKernels.name)
            t_run = time.perf_counter()
            size = chunk_size(len(todo), n_workers)
            chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
            futures = client.map(run_chunk, chunks, pure=False,
                                 key=[f"aftdo-runs-{c[0]['run']}-{c[0]['hash']}"
                                      for c in chunks])
            bar = tqdm(total=len(runs), initial=len(done), unit='run', file=sys.stderr,
                       desc=camp.name, mininterval=0.5, smoothing=0.1,
                       disable=(None if progress is None else not progress))
            try:
                for fut, chunk_rows in as_completed(futures, with_results=True):
                    fut.release()
                    for row in chunk_rows:
                        ckpt.append(row)
                        new_rows.append(row)
                        failed += bool(row.get('error'))
                        lost += bool(row.get('loss_of_control'))
                    bar.set_postfix(failed=failed, lost=lost, refresh=False)
                    bar.update(len(chunk_rows))
            finally:
                bar.close()
                ckpt.close()
            run_s = time.perf_counter() - t_run
    wall = time.perf_counter() - t0
    rows = list(done.values()) + new_rows
    df = write_table(rows, out, camp.axis_names)
    runs_by_index = {r['run']: r for r in runs}
    bags = []
    if camp.bags.get('worst') or camp.bags.get('filter'):
        bags = record_bags(runs_by_index, select_bag_runs(df, camp.bags), out, log)
    report_path = None
    if report:
        report_path = write_summary(camp, df, out, runs_by_index)
    return {'table': df, 'ran': len(todo), 'skipped': len(done), 'failed': failed,
            'lost': lost, 'wall_s': wall, 'run_s': run_s, 'dashboard': link,
            'addresses': addresses, 'bags': bags, 'report': report_path}


def _dashboard(client) -> Optional[str]:
    try:
        info = client.scheduler_info()
        if 'dashboard' not in info.get('services', {}):
            return None
        return client.dashboard_link
    except Exception:  # noqa: BLE001 - no dashboard (bokeh absent or disabled)
        return None
