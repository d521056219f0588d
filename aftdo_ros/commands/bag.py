"""``aftdo bag``: inspect bags and recover truncated ones.

``aftdo bag info BAG`` prints topics, types, message counts, time span and
files, and whether each file is complete (has its summary).
``aftdo bag recover BAG [--out OUT]`` rewrites a bag left by a killed writer into
a complete, indexed bag with metadata.yaml (in place unless ``--out``).
``aftdo bag export BAG --format csv|parquet [--out FILE]`` writes the per-tick
run table (:mod:`aftdo_ros.analysis.table`: the columns the analysis uses).
"""
import os

from mcap.reader import make_reader

from aftdo_ros.commands.output import add_force_flag, add_json_flag
from aftdo_ros.core.errors import ConfigError

from aftdo_ros.recording.bag import bag_files
from aftdo_ros.recording.recover import is_complete, recover_bag
from aftdo_ros.utils import CommandError, print_json


def add_parser(subparsers) -> None:
    """Register ``aftdo bag`` with its ``info`` and ``recover`` actions."""
    parser = subparsers.add_parser(
        'bag', help='inspect or recover rosbag2 MCAP bags',
        description='Inspect a rosbag2 MCAP bag or recover one left truncated by a '
                    'killed recorder.')
    sub = parser.add_subparsers(dest='action', metavar='ACTION')
    sub.required = True
    info = sub.add_parser('info', help='topics, counts, time span and files of a bag',
                          description='Print topics, types, message counts, time span and '
                                      'files of a bag, and whether each file is complete.')
    info.add_argument('bag', metavar='BAG', help='bag folder (or one .mcap file)')
    add_json_flag(info, 'the summary (files, topics with type and count, time span)')
    info.set_defaults(func=run_info)
    rec = sub.add_parser('recover', help='rewrite a truncated bag into a complete one',
                         description='Rewrite a bag whose writer was killed (no summary, '
                                     'maybe a partial chunk, maybe no metadata.yaml) into '
                                     'a complete, indexed bag, keeping every flushed message.')
    rec.add_argument('bag', metavar='BAG', help='bag folder (or one .mcap file)')
    rec.add_argument('--out', metavar='OUT', default=None,
                     help='write the recovered bag to this new folder instead of in place '
                          '(in place keeps the originals as *.truncated)')
    rec.add_argument('--no-backup', action='store_true',
                     help='in place: delete the original files instead of keeping them')
    rec.add_argument('--compression', choices=['zstd', 'none', 'lz4'], default='zstd',
                     help='chunk compression of the recovered bag (default zstd)')
    rec.add_argument('--metadata-version', type=int, choices=[9, 8], default=9,
                     help='rosbag2 metadata version of the output: 9 (Jazzy, default) or 8 '
                          '(Humble\'s ros2 bag parses it): `aftdo bag recover BAG --out '
                          'BAG_humble --metadata-version 8` converts a complete bag')
    add_json_flag(rec, 'what was recovered (files, counts per topic, output)')
    rec.set_defaults(func=run_recover)
    exp = sub.add_parser(
        'export', help='write the per-tick run table of a bag as CSV or Parquet',
        description='Load a bag as the analysis does (one row per control tick, every '
                    'signal on the tick grid) and write it as a table: t, true and measured '
                    'position/attitude, reference, true and estimated disturbance, motor '
                    'commands and speeds, wind, active faults.')
    exp.add_argument('bag', metavar='BAG', help='bag folder (or one .mcap file)')
    exp.add_argument('--format', choices=['csv', 'parquet'], default='csv',
                     help='table format (default csv; parquet needs pyarrow)')
    exp.add_argument('--out', metavar='FILE', default=None,
                     help='output file (default: BAG.csv / BAG.parquet beside the bag)')
    exp.add_argument('--namespace', default=None, metavar='NS',
                     help='vehicle namespace of the topics (default: any, one vehicle)')
    add_force_flag(exp, 'an existing output file')
    add_json_flag(exp, 'the file written, rows and columns')
    exp.set_defaults(func=run_export)


def bag_summary(bag: str) -> dict:
    """Return the summary ``aftdo bag info`` prints (files, topics, span, completeness)."""
    files = [str(f) for f in bag_files(bag, use_metadata=False)]
    not_mcap = [f for f in files if not _has_mcap_magic(f)]
    if not_mcap:
        raise CommandError(f'not an MCAP file (no MCAP magic at its start): {not_mcap[0]}')
    folder = bag if os.path.isdir(bag) else os.path.dirname(bag)
    out = {'bag': os.path.abspath(bag),
           'metadata_yaml': os.path.isfile(os.path.join(folder, 'metadata.yaml')),
           'files': [], 'topics': {}, 'start_ns': None, 'duration_s': None, 'messages': 0}
    start = end = None
    for path in files:
        entry = {'file': os.path.basename(path), 'bytes': os.path.getsize(path),
                 'complete': is_complete(path), 'messages': None}
        out['files'].append(entry)
        if not entry['complete']:
            continue
        with open(path, 'rb') as fh:
            summary = make_reader(fh).get_summary()
        stats = summary.statistics
        entry['messages'] = stats.message_count
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            t = out['topics'].setdefault(ch.topic, {'type': schema.name if schema else '?',
                                                    'count': 0})
            t['count'] += stats.channel_message_counts.get(cid, 0)
        if stats.message_count:
            start = stats.message_start_time if start is None else min(
                start, stats.message_start_time)
            end = stats.message_end_time if end is None else max(end, stats.message_end_time)
        out['messages'] += stats.message_count
    if start is not None:
        out['start_ns'], out['duration_s'] = start, (end - start) / 1e9
    out['topics'] = dict(sorted(out['topics'].items()))
    return out


def run_info(args) -> int:
    """Print a summary of a bag; return 0, or 1 if some file is incomplete."""
    info = bag_summary(args.bag)
    incomplete = sum(1 for f in info['files'] if not f['complete'])
    if args.json:
        print_json(info)
        return 1 if incomplete else 0
    print(f'bag:           {info["bag"]}')
    print(f'metadata.yaml: {"present" if info["metadata_yaml"] else "MISSING"}')
    for f in info['files']:
        if not f['complete']:
            print(f'file:          {f["file"]}  {f["bytes"]} B  INCOMPLETE '
                  f'(run: aftdo bag recover {args.bag})')
        else:
            print(f'file:          {f["file"]}  {f["bytes"]} B  {f["messages"]} messages')
    if info['start_ns'] is not None:
        print(f'start:         {info["start_ns"]} ns')
        print(f'duration:      {info["duration_s"]:.3f} s')
    print(f'messages:      {info["messages"]}')
    width = max((len(t) for t in info['topics']), default=0)
    for name, t in info['topics'].items():
        print(f'  {name:<{width}}  {t["type"]}  {t["count"]}')
    return 1 if incomplete else 0


def _has_mcap_magic(path) -> bool:
    with open(path, 'rb') as fh:
        return fh.read(8) == b'\x89MCAP0\r\n'


def run_recover(args) -> int:
    """Recover a bag; print what was kept; return 0 (2: nothing that is MCAP)."""
    not_mcap = [str(f) for f in bag_files(args.bag) if not _has_mcap_magic(f)]
    if not_mcap:
        raise CommandError(f'not an MCAP file (no MCAP magic at its start): {not_mcap[0]}')
    report = recover_bag(args.bag, out=args.out, keep_backup=not args.no_backup,
                         compression=args.compression, metadata_version=args.metadata_version)
    if args.json:
        print_json({'out': report.out, 'messages': report.message_count,
                    'counts': dict(sorted(report.counts.items())),
                    'dropped_bytes': report.dropped_bytes,
                    'inputs': [{'file': os.path.basename(p), 'complete': c}
                               for p, c in zip(report.files, report.complete_inputs)]})
        return 0
    for path, complete in zip(report.files, report.complete_inputs):
        state = 'complete' if complete else 'truncated'
        print(f'read {os.path.basename(path)} ({state})')
    for topic in sorted(report.counts):
        print(f'  {topic}: {report.counts[topic]}')
    print(f'recovered {report.message_count} messages into {report.out} '
          f'({report.dropped_bytes} unusable trailing bytes dropped)')
    return 0


def run_export(args) -> int:
    """Write the run table of a bag; print where; return 0."""
    from aftdo_ros.analysis import rundata, table   # numpy, numba: paid by this verb only
    out = args.out or (os.path.abspath(args.bag).rstrip(os.sep) + '.' + args.format)
    if os.path.exists(out) and not args.force:
        raise ConfigError(f'out: {out} exists (use --force to replace it)')
    run = rundata.load_run(args.bag, namespace=args.namespace)
    names, _cols = table.run_table(run)
    write = table.write_parquet if args.format == 'parquet' else table.write_csv
    rows = write(run, out)
    if args.json:
        print_json({'out': out, 'format': args.format, 'rows': rows, 'columns': names})
    else:
        print(f'wrote {out}: {rows} rows x {len(names)} columns ({args.format})')
    return 0
