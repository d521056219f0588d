"""``aftdo bench graph``: a real-time run of the whole node graph, measured from outside.

Starts the five nodes and the recorder (``aftdo_ros.launcher``) in realtime
mode for ``--duration`` s (default 20) on a private ROS domain, with a probe
node in this process that subscribes to every stream topic. Prints:

* achieved publish rate per topic (the publishing node's counter over the
  wall-clock span of its publishes) vs the nominal rate, with the deviation
  in % (target within 2 %), and the number of messages the recorder wrote;
* state-to-motor-command latency: receive time at the probe of
  ``control/motor_cmd`` stamped t_k minus that of ``sim/odom`` stamped t_k,
  p50 / p99 (ms);
* CPU per node: (utime + stime) from ``/proc/<pid>/stat`` over the run,
  divided by the wall time, in % of one core.

``--modes separate,composed`` runs the separate and the composed graph side
by side instead (lockstep ticks/s, real-time factor at the scenario's rate
and at 500 Hz, latency, CPU per process, with and without the recorder), and
``--profile`` prints where a lockstep tick goes, per node and per callback,
in each mode (:mod:`aftdo_ros.bench._modes`).

:class:`Probe` (:mod:`aftdo_ros.bench._probe`, imported here) is reused by the
whole-graph tests.
"""
import argparse
import json
import os
from pathlib import Path
import sys
import tempfile
import time

import numpy as np

from aftdo_ros import launcher, topics
from aftdo_ros.bench import summary
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.bench._probe import (latency_ms, Probe, PROBE_DEPTH, proc_cpu_s,  # noqa: F401
                                    publisher_rates, rate_table, recorded_counts)
from aftdo_ros.utils import clean, env_domain_id, fresh_domain_id, print_json


def main(argv=None) -> int:
    """Run the benchmark; print (and optionally save) the figures."""
    ap = argparse.ArgumentParser(prog='aftdo bench graph', description=summary(__doc__))
    ap.add_argument('--scenario', default='paper_b',
                    help='scenario name or YAML path (default paper_b)')
    ap.add_argument('--controller', default='aftdo', help='controller family (default aftdo)')
    ap.add_argument('--duration', type=float, default=None,
                    help='run length, s (sim time = wall time in realtime mode; '
                         'default 20, with --modes or --profile 10)')
    ap.add_argument('--no-record', action='store_true', help='do not start recorder_node')
    ap.add_argument('--out', default=None, help='run folder (default: a temporary one)')
    ap.add_argument('--json', action='store_true',
                    help='print the figures as one line of JSON on stdout (the readable '
                         'lines go to stderr)')
    ap.add_argument('--json-out', default=None, metavar='PATH',
                    help='also write the figures to this JSON file')
    ap.add_argument('--probe-all', action='store_true',
                    help='the probe subscribes to every stream (costs CPU), not just two')
    ap.add_argument('--modes', default=None, metavar='LIST',
                    help='comma-separated: separate, composed: run each mode side by side '
                         '(lockstep, realtime at the scenario\'s rate and at 500 Hz, with '
                         'and without the recorder) and print the table')
    ap.add_argument('--profile', action='store_true',
                    help='profile a lockstep run of each mode of --modes (default both): '
                         'wall and CPU time per tick per node and callback')
    ap.add_argument('--ablate', action='store_true',
                    help='with --profile: one more composed run per optimisation, switched off')
    ap.add_argument('--top', type=int, default=0,
                    help='with --profile: print only the N costliest rows (0: all)')
    ap.add_argument('--repeat', type=int, default=1,
                    help='with --profile: rounds of every variant in turn; the table shows '
                         'medians (default 1)')
    args = ap.parse_args(argv)
    if args.modes is not None or args.profile:
        return _modes_main(args)
    if args.duration is None:
        args.duration = 20.0

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    sc = load_scenario(args.scenario, duration=args.duration)
    domain = env_domain_id()      # checked before rclpy (an invalid id aborts it in C++)
    if domain is None:
        domain = fresh_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    tmp = None
    out = args.out
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix='aftdo_bench_graph_')
        out = str(Path(tmp.name) / 'run')
    cfg = launcher.GraphConfig(scenario=args.scenario, controller=args.controller,
                               mode='realtime', out=out, duration=args.duration,
                               domain_id=domain, record=not args.no_record)
    streams = [t.name for t in topics.TOPICS
               if t.rate in (topics.RATE_CONTROL, topics.RATE_POSITION)
               and t.name != topics.CLOCK.name]
    # The probe only takes what the latency needs (its own CPU competes with the graph);
    # rates come from the publishers' counters and the recorder's bag.
    probe = Probe(streams if args.probe_all
                  else [topics.SIM_ODOM.name, topics.CONTROL_MOTOR_CMD.name])
    cfg.extra_subscribers = probe.names
    graph = launcher.Graph(cfg)
    graph.start()
    cpu0 = {}
    t_first = None
    try:
        # CPU is measured from the first tick (after start-up and JIT warm-up).
        deadline = time.monotonic() + 120.0
        while probe.count(topics.SIM_ODOM.name) == 0 and time.monotonic() < deadline:
            if graph.early_exits():
                break
            time.sleep(0.02)
        t_first = time.monotonic()
        cpu0 = {n: proc_cpu_s(p.pid) for n, p in graph.procs.items()}
        cpu1 = dict(cpu0)
        t_end = {n: t_first for n in graph.procs}
        limit = time.monotonic() + args.duration * 3 + 120.0
        ok = False
        while time.monotonic() < limit:
            for n, p in graph.procs.items():
                c = proc_cpu_s(p.pid) if p.poll() is None else None
                if c is not None:
                    cpu1[n], t_end[n] = c, time.monotonic()
            if graph.sim_done():
                ok = graph.procs['sim_node'].returncode == 0
                break
            if graph.early_exits():
                break
            time.sleep(0.2)
    finally:
        codes = graph.stop()
        probe.close()
    rows = publisher_rates(graph.stats(), streams, sc.control_hz, sc.position_hz,
                           recorded_counts(graph.out / 'bag') if cfg.record else {})
    lat = latency_ms(probe)
    cpu = {n: (100.0 * (cpu1[n] - cpu0[n]) / (t_end[n] - t_first)
               if cpu0.get(n) is not None and t_end[n] > t_first else None)
           for n in graph.procs}
    # --json: stdout holds only the JSON document, the readable lines go to stderr
    write = (lambda *a, **k: print(*a, file=sys.stderr, **k)) if args.json else print
    write(f'aftdo bench graph: {args.scenario}/{args.controller}, realtime, '
          f'{args.duration:g} s, domain {domain}, exit codes {codes}')
    write('achieved publish rate per topic (publisher counters, wall clock) vs nominal;')
    write('"recorded" = messages in the bag (recorder_node):')
    write(f'{"topic":28s} {"nominal":>8s} {"published":>9s} {"Hz":>8s} {"dev %":>7s} '
          f'{"recorded":>8s}')
    for r in rows:
        write(f'{r["topic"]:28s} {r["nominal_hz"] or 0:8.1f} {r["count"]:9d} '
              f'{r.get("rate_hz", 0.0):8.2f} {r.get("deviation_pct", float("nan")):7.2f} '
              f'{r.get("recorded", -1):8d}')
    if lat.size:
        write(f'state -> motor command latency: p50 {np.percentile(lat, 50):.2f} ms, '
              f'p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms (n={lat.size})')
    sim_stats = graph.stats().get('sim_node', {})
    loc = sim_stats.get('loss_of_control')
    odom = probe.snapshot(topics.SIM_ODOM.name)
    err = [float(np.linalg.norm(v[:3] - sc.reference_at(st * 1e-9)[0])) for _r, st, v in odom]
    write(f'flight: {sim_stats.get("ticks")} ticks, loss of control: '
          f'{"none" if not loc else loc}, max position error '
          f'{max(err) if err else float("nan"):.3f} m; real-time factor '
          f'{sim_stats.get("real_time_factor", float("nan")):.3f} (sim time slowed '
          f'{sim_stats.get("slowed_s", 0.0):.2f} s, '
          f'{"degraded" if sim_stats.get("degraded") else "not degraded"})')
    write('CPU per node (% of one core, over the run):')
    for n, c in cpu.items():
        write(f'  {n:22s} {c if c is not None else float("nan"):6.1f}')
    write(f'  {"total":22s} {sum(c for c in cpu.values() if c is not None):6.1f}')
    figures = {'rates': rows, 'cpu_pct': cpu, 'exit_codes': codes, 'ok': ok,
               'loss_of_control': loc, 'max_position_error_m': max(err) if err else None,
               'latency_ms': {'p50': float(np.percentile(lat, 50)) if lat.size else None,
                              'p99': float(np.percentile(lat, 99)) if lat.size else None,
                              'n': int(lat.size)}}
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(clean(figures), indent=1))
    if args.json:
        print_json(figures)
    if tmp is not None:
        tmp.cleanup()
    return 0 if ok and all(c == 0 for c in codes.values()) else 1


def _modes_main(args) -> int:
    """``--modes`` / ``--profile`` (:mod:`aftdo_ros.bench._modes`)."""
    from aftdo_ros.bench import _modes
    modes = [m.strip() for m in (args.modes or ','.join(_modes.MODES)).split(',') if m.strip()]
    bad = [m for m in modes if m not in _modes.MODES]
    if bad or not modes:
        print(f'error: --modes: {", ".join(bad) or "empty"} (choose from '
              f'{", ".join(_modes.MODES)})', file=sys.stderr)
        return 2
    duration = 10.0 if args.duration is None else args.duration
    write = _modes.main_write(args.json)
    write(f'aftdo bench graph: {args.scenario}/{args.controller}, {duration:g} s per run, '
          f'modes {", ".join(modes)}')
    if args.profile:
        figures = _modes.run_profiles(args.scenario, args.controller, modes, duration,
                                      not args.no_record, args.ablate, write, args.top,
                                      args.repeat)
        ok = all(r['run']['ok'] for runs in figures.values() for r in runs)
    else:
        records = (False,) if args.no_record else (True, False)
        figures = _modes.run_matrix(args.scenario, args.controller, modes, duration,
                                    records=records, write=write)
        ok = all(r['ok'] for by_mode in figures.values() for r in by_mode.values())
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(clean(figures), indent=1))
    if args.json:
        print_json(figures)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
