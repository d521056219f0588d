"""``aftdo run SCENARIO``: run the ROS 2 node graph (five nodes + recorder) on a scenario.

Starts every node as its own process on loopback DDS with a private
``ROS_DOMAIN_ID`` (see :mod:`aftdo_ros.launcher`), waits until sim time reaches
the duration, stops all nodes cleanly and writes ``DIR/bag``, ``DIR/logs``,
``DIR/stats`` and ``DIR/launch.json``. Its first line (stderr) names the
``ROS_DOMAIN_ID`` and namespace of the run, which ``DIR/launch.json`` holds
from before the first node starts (``aftdo fault --run DIR``). Exit codes
(:mod:`aftdo_ros.commands.status`): 0 every node exited 0 and the vehicle
kept control, 3 sim_node reported a loss of control (``lost control at t =
... s (reason)`` in the summary and JSON), 1 the run failed (a node exited
early or non-zero, a timeout), 2 bad input, 130 interrupted.
"""
from pathlib import Path
import sys
import time

from aftdo_ros import outside
from aftdo_ros.commands.sim import add_benchmark_args
from aftdo_ros.commands.status import CODES, lost_control_text, outcome_code
from aftdo_ros.commands.output import add_force_flag, add_json_flag
from aftdo_ros.core.registry import CONTROLLERS, MODES, OBSERVER_CHOICES
from aftdo_ros.launcher import failure_reasons, Graph, GraphConfig, run_graph
from aftdo_ros.utils import print_json


def add_parser(subparsers) -> None:
    """Register ``aftdo run``."""
    p = subparsers.add_parser(
        'run', help='run the ROS 2 node graph on a scenario and record it',
        description='Start sim_node, fault_injector_node, observer_node, position_node, '
                    'attitude_node and recorder_node as processes (loopback DDS, private '
                    'ROS_DOMAIN_ID), run the scenario to its end, stop them cleanly and '
                    'write the bag to DIR/bag, node logs to DIR/logs and node publish '
                    'counts to DIR/stats.')
    p.add_argument('scenario', help='scenario name (config/scenarios) or YAML path')
    p.add_argument('--controller', required=True,
                   help=f'controller family: {", ".join(CONTROLLERS)} (with --without: the '
                        'family whose defaults the nodes left running use)')
    p.add_argument('--observer', default='default',
                   help=f'observer: {", ".join(OBSERVER_CHOICES)} (default: the family default)')
    p.add_argument('--mode', choices=MODES, default='lockstep',
                   help='lockstep: sim time, plant waits for every command (reproducible); '
                        'realtime: wall clock (default lockstep)')
    p.add_argument('--out', default=None,
                   help='output folder (default runs/<scenario>_<controller>_<UTC time>)')
    p.add_argument('--seed', type=int, default=None, help='override the scenario seed')
    p.add_argument('--duration', type=float, default=None,
                   help='override the scenario duration, s of sim time')
    add_benchmark_args(p)
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID of the run (default: a fresh random one in 5..95)')
    p.add_argument('--namespace', default='', help='vehicle namespace (default: none)')
    p.add_argument('--no-record', action='store_true', help='do not start recorder_node')
    p.add_argument('--timeout', type=float, default=None,
                   help='give up after this many wall seconds (default: none)')
    p.add_argument('--respawn', action='store_true',
                   help='restart a node that dies mid-flight (as respawn=True in ROS launch; '
                        'at most 3 times, not sim_node or the recorder); without it the '
                        'flight goes on without the node')
    p.add_argument('--without', default='', metavar='NODES',
                   help='comma-separated graph nodes not to start (position_node, '
                        'attitude_node, observer_node): your own nodes replace them and the '
                        'run waits for them (docs/contract.md)')
    p.add_argument('--outside-nodes', type=int, default=None, metavar='N',
                   help='with --without: how many outside nodes tick 0 waits for (default 1)')
    p.add_argument('--controller-name', default='', metavar='NAME',
                   help='controller name recorded in run/info (default: the family, or '
                        '"external" when both controller nodes are outside)')
    p.add_argument('--compose', action='store_true',
                   help='run the five graph nodes in one process on one executor '
                        '(graph_container: same nodes, names, parameters and topics; the '
                        'recorder stays a process of its own; no --respawn)')
    p.add_argument('--cpu-pin', choices=('auto', 'off'), default=None,
                   help='CPU placement: auto (default, $AFTDO_CPU_PIN): a composed graph on '
                        'one core, the recorder on the others; off: the scheduler places '
                        'every process (aftdo_ros.affinity)')
    add_json_flag(p, 'the run summary')
    add_force_flag(p, 'an existing output folder DIR (its bag, logs and stats)')
    p.set_defaults(func=run)


def injector_silent_text(summary: dict) -> str:
    """The summary's note of a realtime run that flew on the silent-injector fallbacks
    ('' when none was used): seconds of nominal commands applied without faults
    (``injector_bypass_s``) and ticks run on the true state (``truth_ticks``)."""
    bypass = summary.get('injector_bypass_s') or 0.0
    truth = summary.get('truth_ticks') or {}
    if not bypass and not truth:
        return ''
    ticks = ', '.join(f'{n} {k}' for n, k in sorted(truth.items()))
    return (f'FAULT INJECTOR SILENT: nominal commands applied without faults for '
            f'{bypass:.2f} s, ticks run on the true state: {ticks or "none"}')


def first_line(domain_id: int, namespace: str, scenario: str, controller: str, mode: str,
               estimator: str, out: str) -> str:
    """The first line ``aftdo run`` prints (stderr): where the graph runs, and how to reach it.

    ``ROS_DOMAIN_ID`` and namespace first, so that a second shell can talk to
    the graph (``aftdo fault --run OUT ...`` reads both from ``OUT/launch.json``);
    then what flies: scenario, controller, time mode and the state estimator
    (``shared`` or ``none``, the ablation).
    """
    return (f'aftdo run: ROS_DOMAIN_ID={domain_id} namespace={namespace or "/"}: '
            f'{scenario} / {controller} ({mode}, estimator {estimator}) -> {out} '
            f'(second shell: aftdo fault --run {out} ...)')


def run(args) -> int:
    """Run the graph; return 0 when every node exited cleanly."""
    without = outside.parse_without(args.without)
    label = outside.controller_name(without, args.controller, args.controller_name)
    out = args.out
    if out is None:
        stem = Path(args.scenario).stem
        out = str(Path('runs') / f'{stem}_{label}_'
                  f'{time.strftime("%Y%m%dT%H%M%S")}')
    cfg = GraphConfig(scenario=args.scenario, controller=args.controller,
                      without=list(without), outside_nodes=args.outside_nodes,
                      controller_name=args.controller_name,
                      observer=args.observer, mode=args.mode, out=out, seed=args.seed,
                      duration=args.duration, noise_scale=args.noise_scale,
                      model=args.model, estimator=args.estimator, domain_id=args.domain_id,
                      record=not args.no_record, namespace=args.namespace,
                      respawn=args.respawn, force=args.force, compose=args.compose,
                      cpu_pin=args.cpu_pin)
    graph = Graph(cfg)          # config and scenario checked: errors before any process starts
    if not args.force:
        graph.check_out()       # an existing run is refused (with --force: replaced at start)
    cfg.domain_id = graph.domain_id     # the domain announced here is the one the run uses
    print(first_line(graph.domain_id, graph.namespace, args.scenario, label,
                     args.mode, graph.estimator, out), file=sys.stderr, flush=True)
    if without:
        n = outside.outside_count(without, args.outside_nodes)
        print(f'aftdo run: without {", ".join(without)}: tick 0 waits (at most 120 s) for '
              f'{n} outside node(s) (docs/contract.md)', file=sys.stderr, flush=True)
    res = run_graph(cfg, timeout=args.timeout, progress=True)
    sim = res.stats.get('sim_node', {})
    loss = sim.get('loss_of_control')
    lost = lost_control_text(loss)
    interrupted = 'interrupted' in res.failed
    code = outcome_code(interrupted=interrupted, lost_control=lost is not None,
                        failed=not res.ok)
    summary = {'ok': res.ok and lost is None, 'outcome': CODES[code], 'exit_code': code,
               'estimator': graph.estimator, 'lost_control': lost, 'loss_of_control': loss,
               'out': str(res.out), 'bag': str(res.bag) if res.bag else None,
               'node_errors': failure_reasons(res.out, res.codes),
               'domain_id': res.domain_id, 'namespace': graph.namespace or '/',
               'exit_codes': res.codes, 'failed': res.failed,
               'deaths': res.deaths,
               'wall_s': round(res.wall_s, 3), 'sim_time_s': sim.get('sim_time_s')}
    if args.mode == 'realtime':
        summary['real_time_factor'] = sim.get('real_time_factor')
        summary['degraded'] = sim.get('degraded')
        summary['sim_time_slowed_s'] = sim.get('slowed_s')
        # fallbacks of a silent fault injector: faults not applied for that long
        summary['injector_bypass_s'] = sim.get('bypass_s')
        summary['truth_ticks'] = {n: st['truth_ticks'] for n, st in res.stats.items()
                                  if st.get('truth_ticks')}
        summary['rates_hz'] = {t: round(r, 2) for st in res.stats.values()
                               for t, r in st.get('wall_rates_hz', {}).items()
                               if not t.endswith('diagnostics')}
    if args.json:
        print_json(summary)
    else:
        parts = []
        if lost:
            parts.append(lost)
        for d in res.deaths:
            when = (f' at sim time ~{d["sim_time_s"]:.1f} s'
                    if d.get('sim_time_s') is not None else '')
            parts.append(f'{d["node"]} died (exit {d["exit_code"]}){when}')
        if not res.ok:
            parts.append('FAILED (' + ', '.join(res.failed) + ')')
        if summary.get('real_time_factor') is not None:
            parts.append(f'real-time factor {summary["real_time_factor"]:.3f}'
                         + (f' (DEGRADED: sim time slowed {summary["sim_time_slowed_s"]:.2f} s)'
                            if summary.get('degraded') else ''))
        silent = injector_silent_text(summary)
        if silent:
            parts.append(silent)
        status = '; '.join(parts) or 'ok'
        print(f'aftdo run: {status}; estimator {graph.estimator}; '
              f'sim time {sim.get("sim_time_s")} s in '
              f'{res.wall_s:.1f} s wall; domain {res.domain_id}; '
              f'namespace {graph.namespace or "/"}; output {res.out}')
        if summary.get('rates_hz'):
            print('aftdo run: publish rates (Hz, wall clock): ' + ', '.join(
                f'{t} {r:.1f}' for t, r in sorted(summary['rates_hz'].items())))
    if not res.ok:   # say why, node by node, from the logs (stderr)
        for node, why in failure_reasons(res.out, res.codes).items():
            print(f'aftdo run: {node}: {why}', file=sys.stderr)
    return code
