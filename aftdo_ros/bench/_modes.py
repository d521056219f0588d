"""``aftdo bench graph --modes separate,composed`` and ``--profile``: the graph side by side.

:func:`run_matrix` runs, for each mode (``separate``: one process per node;
``composed``: the five graph nodes in one process, ``aftdo run --compose``),
with and without the recorder, one after the other in the same invocation:

* a lockstep run: ticks per wall second (``sim_node``'s ``wall_tick_rate_hz``);
* a realtime run at the scenario's control rate (250 Hz for paper_b) and one
  at 500 Hz (the scenario with ``rates.control_hz: 500``): real-time factor
  (``sim_node``'s ``real_time_factor``: sim time over the wall-clock span of
  the ticks) and state-to-command latency p50/p99 (a probe in this process:
  receive time of ``control/motor_cmd`` stamped t_k minus that of
  ``sim/odom`` stamped t_k);
* CPU per process ((utime + stime) from ``/proc/<pid>/stat`` from tick 0 to
  the end, in % of one core): per node with separate processes, for the
  container (the five nodes) when composed; the recorder always on its own.

:func:`run_profiles` runs one lockstep graph per mode with the profiler of
:mod:`aftdo_ros.bench._profile` in every graph process and prints, per node
and per callback, the wall and CPU microseconds per tick; ``--ablate`` adds
one composed run per optimisation with that optimisation switched off
(:data:`ABLATIONS`), so each one is shown before/after in the same run.
"""
import os
from pathlib import Path
import sys
import tempfile
import time
from typing import Dict, List, Optional

import numpy as np
import yaml

from aftdo_ros import launcher, topics
from aftdo_ros.bench import _profile
from aftdo_ros.bench._probe import latency_ms, Probe, proc_cpu_s
from aftdo_ros.core import paths
from aftdo_ros.core.scenario import load_scenario

MODES = ('separate', 'composed')

#: optimisation -> environment that switches it off (``--ablate``: before/after)
ABLATIONS = {
    'run_step throttled': {'AFTDO_CONTAINER_LOOP': 'every'},
    'raw readers': {_profile.BASELINE_ENV: 'readers'},
    'odometry view': {_profile.BASELINE_ENV: 'odometry_message'},
    'joint state, accel and vector3 views': {_profile.BASELINE_ENV: 'odometry_view_only'},
    '/tf templates': {_profile.BASELINE_ENV: 'tf_message'},
    'one /clock subscription': {'AFTDO_CONTAINER_CLOCK': 'own'},
    'serialized builders': {_profile.BASELINE_ENV: 'cdr'},
    'serialized and fast message builders': {_profile.BASELINE_ENV: 'messages'},
}


def scenario_at(scenario: str, control_hz: float, folder: Path) -> str:
    """Return the path of ``scenario`` with ``rates.control_hz`` set to ``control_hz``.

    The file is written to ``folder`` (same scenario name); the position
    rate and the plant step are kept (``control_hz`` must be a whole multiple
    of the position rate and ``1 / control_hz`` of the plant step).
    """
    src = Path(paths.resolve('scenarios', scenario))
    doc = yaml.safe_load(src.read_text())
    doc.setdefault('rates', {})['control_hz'] = float(control_hz)
    dst = Path(folder) / f'{int(control_hz)}hz' / src.name
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(dst)


def _domain(i: int) -> int:
    """The ROS domain of run ``i``: ``$ROS_DOMAIN_ID`` for every run when set, else fresh."""
    env = os.environ.get('ROS_DOMAIN_ID', '')
    return int(env) if env.isdigit() else launcher.fresh_domain_id()


def measure(scenario: str, controller: str, mode: str, compose: bool, record: bool,
            duration: float, out: str, domain: int, latency: bool = True,
            env: Optional[Dict[str, str]] = None, timeout: float = 600.0) -> dict:
    """Run one graph and return its figures (see the module docstring).

    Returns
    -------
    dict
        ``ok``, ``ticks``, ``ticks_per_s``, ``rtf``, ``degraded``,
        ``latency_ms`` (``p50``, ``p99``, ``n``; None in lockstep), ``cpu_pct``
        (process -> % of one core), ``wall_s`` (the whole run, start-up included).
    """
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    cfg = launcher.GraphConfig(scenario=scenario, controller=controller, mode=mode, out=out,
                               duration=duration, domain_id=domain, record=record,
                               compose=compose, env=dict(env or {}))
    probe = Probe([topics.SIM_ODOM.name, topics.CONTROL_MOTOR_CMD.name]) if latency else None
    if probe is not None:
        cfg.extra_subscribers = probe.names
    graph = launcher.Graph(cfg)
    t0 = time.monotonic()
    graph.start()
    cpu0: Dict[str, Optional[float]] = {}
    ok = False
    try:
        while not graph.flying() and time.monotonic() - t0 < timeout:
            if graph.early_exits() or graph.sim_done():
                break
            time.sleep(0.02)
        t_first = time.monotonic()
        cpu0 = {n: proc_cpu_s(p.pid) for n, p in graph.procs.items()}
        cpu1, t_end = dict(cpu0), {n: t_first for n in graph.procs}
        while time.monotonic() - t0 < timeout:
            for n, p in graph.procs.items():
                c = proc_cpu_s(p.pid) if p.poll() is None else None
                if c is not None:
                    cpu1[n], t_end[n] = c, time.monotonic()
            if graph.sim_done():
                ok = graph.procs[graph.lead].returncode == 0
                break
            if graph.early_exits():
                break
            time.sleep(0.1)
    finally:
        codes = graph.stop()
        if probe is not None:
            probe.close()
    sim = graph.stats().get('sim_node', {})
    cpu = {n: (100.0 * (cpu1[n] - cpu0[n]) / (t_end[n] - t_first)
               if cpu0.get(n) is not None and t_end[n] > t_first else None)
           for n in graph.procs}
    lat = latency_ms(probe) if probe is not None else np.array([])
    hung = set(graph.teardown_hung)     # all output written, then a slow DDS teardown
    return {'ok': ok and all(c == 0 or n in hung for n, c in codes.items()), 'codes': codes,
            'teardown_hung': sorted(hung),
            'ticks': sim.get('ticks'), 'ticks_per_s': sim.get('wall_tick_rate_hz'),
            'rtf': sim.get('real_time_factor'), 'degraded': sim.get('degraded'),
            'latency_ms': ({'p50': float(np.percentile(lat, 50)),
                            'p99': float(np.percentile(lat, 99)), 'n': int(lat.size)}
                           if lat.size else None),
            'cpu_pct': cpu, 'wall_s': time.monotonic() - t0, 'out': out}


def run_matrix(scenario: str, controller: str, modes: List[str], duration: float,
               records=(True, False), rates=(None, 500.0), write=print) -> dict:
    """Run every (mode, recorder, lockstep / realtime rate) graph; print and return figures.

    ``rates``: the realtime control rates (None: the scenario's own).
    """
    tmp = tempfile.TemporaryDirectory(prefix='aftdo_bench_modes_')
    base_hz = float(load_scenario(scenario).control_hz)
    runs = []
    for rate in rates:
        hz = base_hz if rate is None else float(rate)
        path = scenario if rate is None else scenario_at(scenario, hz, Path(tmp.name))
        runs += [('realtime', hz, path)]
    runs = [('lockstep', base_hz, scenario)] + runs
    figures = {}
    i = 0
    try:
        for kind, hz, path in runs:
            for record in records:
                for mode in modes:
                    i += 1
                    key = f'{kind} {hz:g} Hz, {"recorder" if record else "no recorder"}'
                    out = str(Path(tmp.name) / f'run{i}')
                    write(f'... {mode}: {key}', flush=True)
                    figures.setdefault(key, {})[mode] = measure(
                        path, controller, kind, mode == 'composed', record, duration, out,
                        _domain(i), latency=kind == 'realtime')
    finally:
        tmp.cleanup()
    print_matrix(figures, modes, write)
    return figures


def _fmt(v, spec: str) -> str:
    return format(v, spec) if isinstance(v, (int, float)) and v is not None else 'n/a'


def print_matrix(figures: dict, modes: List[str], write=print) -> None:
    """Print the side-by-side table of :func:`run_matrix` (ratio = last mode / first)."""
    head = ''.join(f'{m:>12s}' for m in modes)
    ratio = len(modes) > 1
    write(f'{"figure":52s}{head}' + (f'{"ratio":>8s}' if ratio else ''))

    def row(label, vals, spec):
        line = f'{label:52s}' + ''.join(f'{_fmt(v, spec):>12s}' for v in vals)
        if ratio and all(isinstance(v, (int, float)) and v for v in (vals[0], vals[-1])):
            line += f'{vals[-1] / vals[0]:8.2f}'
        write(line)
    for key, by_mode in figures.items():
        runs = [by_mode.get(m, {}) for m in modes]
        if key.startswith('lockstep'):
            row(f'{key}: ticks/s', [r.get('ticks_per_s') for r in runs], '.1f')
        else:
            row(f'{key}: real-time factor', [r.get('rtf') for r in runs], '.3f')
            for q in ('p50', 'p99'):
                row(f'{key}: latency {q}, ms', [(r.get('latency_ms') or {}).get(q)
                                                for r in runs], '.2f')
        row(f'{key}: CPU total, % of a core',
            [sum(c for c in (r.get('cpu_pct') or {}).values() if c is not None) or None
             for r in runs], '.1f')
        bad = [f'{m}: {r.get("codes")}' for m, r in zip(modes, runs) if not r.get('ok')]
        if bad:
            write(f'    FAILED: {"; ".join(bad)}')
    write('CPU per process (% of one core), realtime at the scenario\'s rate with the '
          'recorder, and lockstep with the recorder:')
    for key, by_mode in figures.items():
        if 'no recorder' in key or ('realtime' in key and key.split()[1] == '500'):
            continue
        for m in modes:
            cpu = (by_mode.get(m) or {}).get('cpu_pct') or {}
            write(f'  {key} [{m}]: ' + ', '.join(
                f'{n} {_fmt(c, ".1f")}' for n, c in cpu.items()))


# ------------------------------------------------------------------ profile

def profile_run(scenario: str, controller: str, compose: bool, record: bool,
                duration: float, folder: Path, domain: int,
                env: Optional[Dict[str, str]] = None) -> dict:
    """One lockstep run with the profiler on; return ``{'run': figures, 'profiles': ...}``."""
    prof = Path(folder) / 'profile'
    run_env = dict(env or {})
    run_env[_profile.ENV] = str(prof)
    fig = measure(scenario, controller, 'lockstep', compose, record, duration,
                  str(Path(folder) / 'run'), domain, latency=False, env=run_env)
    return {'run': fig, 'profiles': _profile.load(prof)}


def tick_table(result: dict) -> Dict[tuple, tuple]:
    """``{(node, kind, key): (calls, wall us, cpu us) per tick}`` of a profiled run.

    Rows ``(process, 'process', 'all threads')`` give each process's CPU per
    tick over its callback window (DDS threads included), and
    ``(process, 'process', 'other threads')`` what of it no profiled frame of
    the main thread accounts for (the DDS threads: receiving, sending).
    """
    ticks = result['run'].get('ticks') or 0
    out = {}
    if not ticks:
        return out
    for proc, doc in result['profiles'].items():
        main_cpu = 0.0
        for e in doc['entries']:
            out[(e['node'], e['kind'], e['key'])] = (e['calls'] / ticks, 1e6 * e['wall_s'] / ticks,
                                                     1e6 * e['cpu_s'] / ticks)
            main_cpu += e['cpu_s']
        if doc.get('window_cpu_s') is not None:
            total = doc['window_cpu_s']
            out[(proc, 'process', 'all threads')] = (None, None, 1e6 * total / ticks)
            out[(proc, 'process', 'other threads')] = (None, None,
                                                       1e6 * (total - main_cpu) / ticks)
    return out


def median_table(runs: List[dict]) -> Dict[tuple, tuple]:
    """The element-wise median of the :func:`tick_table` of several runs of one variant."""
    tables = [tick_table(r) for r in runs]
    out = {}
    for key in {k for t in tables for k in t}:
        cells = [t[key] for t in tables if key in t]
        out[key] = tuple(None if any(c[i] is None for c in cells)
                         else float(np.median([c[i] for c in cells])) for i in range(3))
    return out


def print_profiles(results: Dict[str, List[dict]], write=print, top: int = 0) -> None:
    """Print the per-tick table of each profiled variant side by side (wall / CPU us per
    tick; medians over the variant's runs)."""
    labels = list(results)
    tables = {k: median_table(runs) for k, runs in results.items()}
    keys = sorted({k for t in tables.values() for k in t},
                  key=lambda k: -max(t.get(k, (0, 0, 0))[2] or 0 for t in tables.values()))

    def tps(runs):
        vals = [r['run'].get('ticks_per_s') for r in runs if r['run'].get('ticks_per_s')]
        return float(np.median(vals)) if vals else None
    write('lockstep ticks/s (median of the runs): ' + ', '.join(
        f'{k} {_fmt(tps(runs), ".1f")}' for k, runs in results.items()))
    write('per tick: calls, wall us, CPU us (main thread, exclusive: a callback without its '
          'publishes and message builds; executor = spin_once outside the callbacks: '
          'wait, take, dispatch)')
    write(f'{"node":20s} {"kind":9s} {"key":28s}' + ''.join(
        f' | {lab[:26]:>26s}' for lab in labels))
    for k in keys[:top or None]:
        cells = []
        for lab in labels:
            c = tables[lab].get(k)
            if c is None:
                cells.append(f' | {"-":>26s}')
            else:
                calls = '' if c[0] is None else f'{c[0]:6.2f}'
                wall = '' if c[1] is None else f'{c[1]:8.1f}'
                cells.append(f' | {calls:>6s} {wall:>8s} {c[2]:9.1f}')
        write(f'{k[0][:20]:20s} {k[1]:9s} {k[2][:28]:28s}' + ''.join(cells))
    for lab in labels:
        sums: Dict[str, float] = {}
        for (node, kind, _key), c in tables[lab].items():
            if kind != 'process':
                sums[kind] = sums.get(kind, 0.0) + (c[2] or 0.0)
        total = sum(c[2] or 0.0 for (_n, kind, key), c in tables[lab].items()
                    if kind == 'process' and key == 'all threads')
        body = sums.get('callback', 0.0)
        # the callbacks' own code (the stages) is the same in every variant: the cost
        # of everything else per unit of it does not depend on how loaded the machine is
        norm = f'{(total - body) / body:.2f}' if body > 0 else 'n/a'
        write(f'{lab}: CPU us per tick by kind: ' + ', '.join(
            f'{k} {v:.0f}' for k, v in sorted(sums.items(), key=lambda kv: -kv[1]))
            + f'; all threads {total:.0f}; (all threads - callback) / callback {norm}')


def run_profiles(scenario: str, controller: str, modes: List[str], duration: float,
                 record: bool, ablate: bool, write=print, top: int = 0,
                 repeat: int = 1) -> dict:
    """Profile each mode (and, with ``ablate``, each optimisation switched off).

    ``repeat``: rounds; each round runs every variant once, in turn (so a
    change of the machine's load falls on all of them), and the table shows
    the medians. Returns ``{variant: [result of each round]}``.
    """
    tmp = tempfile.TemporaryDirectory(prefix='aftdo_bench_profile_')
    variants = [(m, m == 'composed', {}) for m in modes]
    if ablate:
        variants += [(f'composed without {name}', True, env)
                     for name, env in ABLATIONS.items()]
    results: Dict[str, List[dict]] = {label: [] for label, _c, _e in variants}
    i = 0
    try:
        for rnd in range(max(1, int(repeat))):
            for label, compose, env in variants:
                i += 1
                write(f'... profiling {label} (round {rnd + 1})', flush=True)
                results[label].append(profile_run(scenario, controller, compose, record,
                                                  duration, Path(tmp.name) / f'p{i}',
                                                  _domain(i), env))
    finally:
        tmp.cleanup()
    print_profiles(results, write, top)
    return results


def main_write(as_json: bool):
    """The line writer of the readable output (stderr when stdout carries the JSON)."""
    if as_json:
        return lambda *a, **k: print(*a, file=sys.stderr, **k)
    return print
