"""Which running graph a command talks to: ``--run DIR``, or ``--domain-id`` and ``--namespace``.

``aftdo run`` picks a private ``ROS_DOMAIN_ID`` and writes it, with the
vehicle namespace, into the run folder (``DIR/launch.json``, keys
``domain_id`` and ``namespace``) before any node starts; ``ros2 launch
aftdo_ros aftdo.launch.py out:=DIR`` writes the same keys. A command given
``--run DIR`` reads them from there, so a second shell needs no environment.
Without ``--run``: ``--domain-id`` (default ``$ROS_DOMAIN_ID``, else 0) and
``--namespace`` (default: none; ``--ns``, not shown in ``--help``, is the same).
"""
import argparse
import json
from pathlib import Path
from typing import Optional, Tuple

from aftdo_ros.utils import CommandError, check_domain_id, env_domain_id

#: file of the run folder that holds the run's domain id and namespace
RUN_INFO = 'launch.json'


def add_target_args(parser, repeat: bool = False) -> None:
    """Add ``--run``, ``--domain-id`` and ``--namespace`` (hidden alias ``--ns``) to ``parser``.

    ``repeat``: ``parser`` is a sub-parser of one that has them already (so
    they work before and after the sub-command); its defaults do not overwrite
    the parent's values.
    """
    default = argparse.SUPPRESS if repeat else None
    parser.add_argument('--run', metavar='DIR', default=default,
                        help='run folder of `aftdo run --out DIR` (or `ros2 launch ... out:=DIR`)'
                             ': take the domain id and namespace from DIR/launch.json')
    parser.add_argument('--domain-id', default=default,
                        help='ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID, else 0)')
    parser.add_argument('--namespace', dest='namespace', default=default,
                        help='vehicle namespace (default: none)')
    parser.add_argument('--ns', dest='namespace', default=default,
                        help=argparse.SUPPRESS)  # older spelling of --namespace


def read_run_info(run_dir) -> dict:
    """Return the run info of a run folder (``DIR/launch.json``; DIR/bag also accepted).

    Raises
    ------
    CommandError
        When the folder holds no run info or it has no ``domain_id``.
    """
    path = Path(run_dir)
    candidates = [path / RUN_INFO, path.parent / RUN_INFO] if path.name == 'bag' else [
        path / RUN_INFO]
    for f in candidates:
        if f.is_file():
            try:
                info = json.loads(f.read_text())
            except ValueError:
                raise CommandError(f'--run: {f} is not JSON') from None
            if not isinstance(info, dict) or 'domain_id' not in info:
                raise CommandError(f'--run: {f} has no domain_id')
            return info
    if not path.is_dir():
        raise CommandError(f'--run: {path} is not a folder')
    raise CommandError(f'--run: {path} holds no {RUN_INFO} (not a run folder of `aftdo run` '
                       'or `ros2 launch aftdo_ros aftdo.launch.py out:=DIR`)')


def normalise_namespace(ns: Optional[str]) -> str:
    """Return ``ns`` as a node namespace ('' for the root, else ``/name``)."""
    ns = (ns or '').strip().strip('/')
    return f'/{ns}' if ns else ''


def resolve_target(args) -> Tuple[int, str]:
    """Return ``(domain_id, namespace)`` of the graph the arguments name.

    ``--run`` excludes ``--domain-id`` and ``--namespace`` (the run folder
    says both). Without any: ``$ROS_DOMAIN_ID`` (else 0) and the root namespace.
    """
    if args.run is not None:
        if args.domain_id is not None or args.namespace is not None:
            raise CommandError('--run takes the domain id and namespace from the run folder: '
                               'give --run or --domain-id/--namespace, not both')
        info = read_run_info(args.run)
        domain = check_domain_id(info['domain_id'], f'--run: domain_id of {args.run}')
        return domain, normalise_namespace(info.get('namespace'))
    if args.domain_id is not None:
        domain = check_domain_id(args.domain_id, '--domain-id')
    else:
        env = env_domain_id()
        domain = 0 if env is None else env
    return domain, normalise_namespace(args.namespace)
