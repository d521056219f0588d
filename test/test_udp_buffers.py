"""aftdo_ros.udp_buffers: the process's UDP receive buffers enlarged, capped by rmem_max."""
import socket

import pytest

from aftdo_ros import udp_buffers
from aftdo_ros.utils import SettingError


def _rcvbuf(sock):
    return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)


def test_udp_sockets_get_the_request_and_tcp_ones_are_untouched(tmp_path, monkeypatch):
    cap = tmp_path / 'rmem_max'
    cap.write_text('1048576\n')
    monkeypatch.setattr(udp_buffers, 'RMEM_MAX_PATH', str(cap))
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tcp = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    udp.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 16384)
    tcp.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 16384)
    before_tcp = _rcvbuf(tcp)
    try:
        done = udp_buffers.enlarge(262144)
        assert done['request'] == 262144 and done['sockets'] >= 1 and done['changed'] >= 1
        assert _rcvbuf(udp) == 2 * 262144     # the kernel reports twice the value set
        assert _rcvbuf(tcp) == before_tcp
        # a socket already as large is left alone; the duplicates are closed
        assert udp_buffers.enlarge(65536)['changed'] == 0
        assert _rcvbuf(udp) == 2 * 262144
    finally:
        udp.close()
        tcp.close()


def test_request_is_capped_at_rmem_max_and_zero_changes_nothing(tmp_path, monkeypatch):
    real_cap = udp_buffers.rmem_max()
    small = 65536 if real_cap is None else min(65536, real_cap)
    cap = tmp_path / 'rmem_max'
    cap.write_text(f'{small}\n')
    monkeypatch.setattr(udp_buffers, 'RMEM_MAX_PATH', str(cap))
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    try:
        small_before = _rcvbuf(udp)
        monkeypatch.setenv(udp_buffers.RCVBUF_ENV, '0')
        assert udp_buffers.enlarge()['changed'] == 0 and _rcvbuf(udp) == small_before
        monkeypatch.setenv(udp_buffers.RCVBUF_ENV, str(8 << 20))
        done = udp_buffers.enlarge()
        assert done['request'] == small            # capped: no error, as large as allowed
        assert _rcvbuf(udp) == 2 * small
    finally:
        udp.close()


def test_requested_reads_the_environment(monkeypatch):
    monkeypatch.delenv(udp_buffers.RCVBUF_ENV, raising=False)
    assert udp_buffers.requested() == udp_buffers.DEFAULT_RCVBUF
    monkeypatch.setenv(udp_buffers.RCVBUF_ENV, '123456')
    assert udp_buffers.requested() == 123456
    for bad in ('lots', '-1', '1.5e6', 'nan'):
        monkeypatch.setenv(udp_buffers.RCVBUF_ENV, bad)
        with pytest.raises(SettingError, match=udp_buffers.RCVBUF_ENV):
            udp_buffers.requested()
    assert udp_buffers.requested(environ={udp_buffers.RCVBUF_ENV: '0'}) == 0
    assert udp_buffers.requested(-5) == 0
    assert udp_buffers.rmem_max('/nonexistent/rmem_max') is None
