"""Receive buffers of this process's UDP sockets (its DDS ports), enlarged in place.

Every topic of the graph goes over UDP loopback (:mod:`aftdo_ros.topics`),
and a reader's port has the system's default receive buffer
(``net.core.rmem_default``, 212 992 bytes here: about a hundred small RTPS
datagrams). When the receiving process is not scheduled for longer than that
takes to fill (a few ticks of a lockstep graph on a loaded machine), the
kernel drops the next datagrams (``RcvbufErrors`` in ``/proc/net/snmp``)
and a reliable reader waits for the writer's repair. rmw_fastrtps' loopback
transports (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) do not take Fast
DDS' socket buffer settings, so :func:`enlarge` sets ``SO_RCVBUF`` on the
sockets themselves: each UDP socket of the process (found in
``/proc/self/fd``) whose buffer is smaller than the request gets
``min(request, net.core.rmem_max)`` (the kernel caps a request at
``rmem_max`` anyway: where that is smaller, the buffer is as large as the
system allows, and nothing fails). Memory is only taken while datagrams wait.

The request: ``$AFTDO_UDP_RCVBUF`` bytes, else :data:`DEFAULT_RCVBUF`; 0
leaves every buffer as it is. Called once the process's DDS participant
exists (its receive ports are opened with it): by
:func:`aftdo_ros.nodes.process.run` and by the composed graph's container.
"""
import os
import socket
from typing import Dict, Optional

from aftdo_ros.utils import DEFAULT_RCVBUF, RCVBUF_ENV, udp_rcvbuf  # noqa: F401

RMEM_MAX_PATH = '/proc/sys/net/core/rmem_max'


def requested(value: Optional[int] = None, environ=None) -> int:
    """Return the requested receive buffer in bytes: ``value``, else ``$AFTDO_UDP_RCVBUF``
    (``environ``, default ``os.environ``), else :data:`DEFAULT_RCVBUF`.

    Raises
    ------
    aftdo_ros.utils.SettingError
        The variable is not a whole number of bytes >= 0.
    """
    if value is not None:
        return max(0, int(value))
    return udp_rcvbuf(environ)


def rmem_max(path: Optional[str] = None) -> Optional[int]:
    """Return ``net.core.rmem_max`` in bytes (``path``: default :data:`RMEM_MAX_PATH`), or
    None where it cannot be read."""
    try:
        with open(path or RMEM_MAX_PATH) as fh:
            return int(fh.read().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def enlarge(size: Optional[int] = None, fd_dir: str = '/proc/self/fd') -> Dict[str, int]:
    """Give every UDP socket of this process a receive buffer of at least ``size`` bytes.

    Parameters
    ----------
    size : int, optional
        Requested bytes (:func:`requested`); capped at ``net.core.rmem_max``.

    Returns
    -------
    dict
        ``sockets`` (UDP sockets found), ``changed`` (buffers enlarged),
        ``bytes`` (the largest receive buffer the kernel reports afterwards,
        which counts its bookkeeping: twice the value set), ``request``.
    """
    want = requested(size)
    cap = rmem_max()
    if cap is not None:
        want = min(want, cap)
    out = {'sockets': 0, 'changed': 0, 'bytes': 0, 'request': want}
    try:
        fds = [int(f) for f in os.listdir(fd_dir)]
    except (OSError, ValueError):
        return out      # not Linux: nothing to do
    for fd in fds:
        try:
            if not os.readlink(f'{fd_dir}/{fd}').startswith('socket:'):
                continue
            sock = socket.fromfd(fd, socket.AF_INET, socket.SOCK_DGRAM)   # a duplicate
        except OSError:
            continue    # closed meanwhile
        try:
            if (sock.getsockopt(socket.SOL_SOCKET, socket.SO_TYPE) != socket.SOCK_DGRAM
                    or sock.getsockopt(socket.SOL_SOCKET, socket.SO_DOMAIN)
                    not in (socket.AF_INET, socket.AF_INET6)):
                continue
            out['sockets'] += 1
            # the kernel reports twice the value set (its bookkeeping overhead)
            if want and sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) < 2 * want:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, want)
                out['changed'] += 1
            out['bytes'] = max(out['bytes'], sock.getsockopt(socket.SOL_SOCKET,
                                                             socket.SO_RCVBUF))
        except OSError:
            continue
        finally:
            sock.close()
    return out
