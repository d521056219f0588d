"""Realtime state-to-command latency of the composed graph, variants side by side.

    python bench/latency_ab.py [--variants default,recorder-normal] [--rates 250,500]
                               [--rounds 3] [--duration 8] [--no-record]

Each variant is an environment of the graph's processes (:data:`VARIANTS`);
every round runs each rate and each variant once, in turn (so a change of
the machine's load falls on all of them), a realtime composed graph of
paper_b with the recorder (``aftdo_ros.bench._modes.measure``: a probe in
this process takes ``sim/odom`` and ``control/motor_cmd``). Prints one line
per run and, per variant and rate, the medians over the rounds: latency p50
and p99 (ms), real-time factor, CPU of the container and of the recorder (%
of one core, tick 0 to the end) and the container's CPU per tick (us), the
zero-loss check: every topic's published count (the nodes' stats) against
the bag's count (``lost`` sums what is missing over all topics), and the
UDP datagrams the kernel dropped during the run for a full receive buffer
(``RcvbufErrors``, the whole machine's).
``--lockstep``: lockstep runs instead (ticks per wall second and the
container's CPU per tick; no latency).
"""
import argparse
import json
import os
from pathlib import Path
import statistics
import tempfile

from aftdo_ros import affinity, topics
from aftdo_ros.bench import _modes
from aftdo_ros.bench._probe import recorded_counts

#: a variant's value that stands for a Fast DDS profile with Fast DDS' default NACK
#: suppression (0): the graph's profile otherwise (:data:`aftdo_ros.topics.FASTDDS_PROFILE_XML`)
NACK0 = '@nack0'
#: variant -> environment of the graph's processes
VARIANTS = {
    'default': {},
    'recorder-normal': {'AFTDO_RECORDER_POLICY': 'normal', 'AFTDO_RECORDER_NICE': '0'},
    'recorder-nice10': {'AFTDO_RECORDER_POLICY': 'normal', 'AFTDO_RECORDER_NICE': '10'},
    'recorder-batch0': {'AFTDO_RECORDER_POLICY': 'batch', 'AFTDO_RECORDER_NICE': '0'},
    'recorder-batch5': {'AFTDO_RECORDER_POLICY': 'batch', 'AFTDO_RECORDER_NICE': '5'},
    'recorder-batch10': {'AFTDO_RECORDER_POLICY': 'batch', 'AFTDO_RECORDER_NICE': '10'},
    'recorder-idle': {'AFTDO_RECORDER_POLICY': 'idle', 'AFTDO_RECORDER_NICE': '0'},
    'side-now': {'AFTDO_SIM_SIDE': 'now'},
    # Fast DDS sends from its own thread instead of the publishing one
    'async': {'RMW_FASTRTPS_PUBLICATION_MODE': 'ASYNCHRONOUS'},
    'before': {'AFTDO_RECORDER_POLICY': 'normal', 'AFTDO_RECORDER_NICE': '0',
               'AFTDO_SIM_SIDE': 'now'},
    # the scheduler places the container and the recorder (default: pinned apart,
    # aftdo_ros.affinity)
    'pin-off': {affinity.PIN_ENV: 'off'},
    # the writers' NACK suppression at Fast DDS' default, 0 (default: 20 ms, aftdo_ros.topics)
    'nack0': {topics.FASTDDS_PROFILE_ENV: NACK0},
    # neither
    'pin-off-nack0': {affinity.PIN_ENV: 'off', topics.FASTDDS_PROFILE_ENV: NACK0},
    # the recorder takes every message in its own executor callback (default: drained
    # every 10 ms, aftdo_ros.recording.drain)
    'drain-off': {'AFTDO_RECORDER_DRAIN': '0'},
    # the UDP sockets keep the system's default receive buffer (default: enlarged to 4 MB,
    # aftdo_ros.udp_buffers)
    'rcvbuf-default': {'AFTDO_UDP_RCVBUF': '0'},
    'drain-off-rcvbuf-default': {'AFTDO_RECORDER_DRAIN': '0', 'AFTDO_UDP_RCVBUF': '0'},
}


def nack0_profile(folder: Path) -> str:
    """Write the graph's Fast DDS profile with a NACK suppression of 0 into ``folder``."""
    ns = str(topics.NACK_SUPPRESSION_NS % 1_000_000_000)
    text = topics.FASTDDS_PROFILE_XML.replace(f'<nanosec>{ns}</nanosec>', '<nanosec>0</nanosec>')
    assert text != topics.FASTDDS_PROFILE_XML
    path = folder / 'fastdds_nack0.xml'
    path.write_text(text)
    return str(path)


def rcvbuf_errors() -> int:
    """The kernel's count of UDP datagrams dropped for a full receive buffer (whole machine:
    other processes' drops count too), ``RcvbufErrors`` of ``/proc/net/snmp``."""
    with open('/proc/net/snmp') as fh:
        rows = [line.split() for line in fh if line.startswith('Udp:')]
    return int(rows[1][rows[0].index('RcvbufErrors')])


def lost(out: Path) -> int:
    """Messages published (nodes' stats) but not in the bag, summed over the topics."""
    pub = {}
    for f in (out / 'stats').glob('*.json'):
        for name, n in json.loads(f.read_text()).get('published', {}).items():
            if name not in ('/diagnostics', '/tf'):
                pub['/' + name.lstrip('/')] = int(n)
    bag = recorded_counts(out / 'bag')
    return sum(max(0, n - bag.get(name, 0)) for name, n in pub.items()) if bag else -1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--variants', default='before,default')
    ap.add_argument('--rates', default='250,500')
    ap.add_argument('--rounds', type=int, default=3)
    ap.add_argument('--duration', type=float, default=8.0)
    ap.add_argument('--no-record', action='store_true')
    ap.add_argument('--lockstep', action='store_true',
                    help='lockstep runs (no latency; ticks/s and the zero-loss check)')
    ap.add_argument('--domain', type=int, default=None)
    args = ap.parse_args()
    names = [v for v in args.variants.split(',') if v]
    tmp = Path(tempfile.mkdtemp(prefix='latency_ab_'))
    nack0 = nack0_profile(tmp)
    res = {}
    i = 0
    for rnd in range(args.rounds):
        for hz in [float(r) for r in args.rates.split(',')]:
            path = _modes.scenario_at('paper_b', hz, tmp)
            for name in names:
                i += 1
                out = tmp / f'run{i}'
                drops = rcvbuf_errors()
                f = _modes.measure(path, 'aftdo', 'lockstep' if args.lockstep else 'realtime',
                                   True, not args.no_record, args.duration, str(out),
                                   args.domain if args.domain is not None else _modes._domain(i),
                                   latency=not args.lockstep,
                                   env={k: nack0 if v == NACK0 else v
                                        for k, v in VARIANTS[name].items()})
                lat = f['latency_ms'] or {}
                cpu = f['cpu_pct'] or {}
                row = {'variant': name, 'hz': hz, 'round': rnd, 'ok': f['ok'],
                       'ticks_per_s': f['ticks_per_s'],
                       'p50': lat.get('p50'), 'p99': lat.get('p99'), 'rtf': f['rtf'],
                       'cpu_container': cpu.get('graph_container'),
                       'cpu_recorder': cpu.get('recorder_node'),
                       'load': round(os.getloadavg()[0], 2),
                       'lost': None if args.no_record else lost(out),
                       'rcvbuf_errors': rcvbuf_errors() - drops}
                res.setdefault((name, hz), []).append(row)
                print(json.dumps(row), flush=True)
    print('medians over the rounds: variant, rate, ticks/s, p50 / p99 ms, real-time factor, CPU % '
          'container / recorder, container CPU us per tick, messages lost per run')
    for (name, hz), rows in sorted(res.items(), key=lambda kv: (kv[0][1], names.index(kv[0][0]))):
        def med(key):
            vals = [r[key] for r in rows if r[key] is not None]
            return statistics.median(vals) if vals else float('nan')
        rate = med('ticks_per_s') if args.lockstep else hz * (med('rtf') or 1.0)
        per_tick = med('cpu_container') * 1e4 / rate
        print(f'{name:16s} {hz:5.0f} Hz  {med("ticks_per_s"):6.1f} ticks/s  '
              f'{med("p50"):.2f} / {med("p99"):.2f}  '
              f'{med("rtf"):.3f}  {med("cpu_container"):5.1f} / {med("cpu_recorder"):5.1f}  '
              f'{per_tick:6.0f}  lost {[r["lost"] for r in rows]} '
              f'RcvbufErrors {[r["rcvbuf_errors"] for r in rows]} '
              f'{"" if all(r["ok"] for r in rows) else "FAILED"}')


if __name__ == '__main__':
    main()
