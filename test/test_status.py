"""commands/status.py: exit codes, their precedence, one-line errors."""
import errno

import pytest

from aftdo_ros import utils
from aftdo_ros.commands import status
from aftdo_ros.core.errors import ConfigError


def test_codes_are_distinct_and_documented():
    codes = [status.EXIT_OK, status.EXIT_FAILED, status.EXIT_ERROR, status.EXIT_LOST_CONTROL,
             status.EXIT_INTERRUPTED, status.EXIT_BROKEN_PIPE]
    assert len(set(codes)) == len(codes)
    assert status.EXIT_INTERRUPTED == 130 and status.EXIT_OK == 0
    assert set(status.CODES) == set(codes)


def test_outcome_precedence():
    assert status.outcome_code() == 0
    assert status.outcome_code(failed=True) == status.EXIT_FAILED
    assert status.outcome_code(failed=True, lost_control=True) == status.EXIT_LOST_CONTROL
    assert status.outcome_code(lost_control=True, error=True) == status.EXIT_ERROR
    assert status.outcome_code(error=True, interrupted=True) == status.EXIT_INTERRUPTED


def test_lost_control_text_from_every_source():
    assert status.lost_control_text(None) is None
    assert status.lost_control_text({'loss_of_control': False}) is None
    want = 'lost control at t = 4.580 s (tilt > 90 deg)'
    assert status.lost_control_text({'time_s': 4.58, 'reason': 'tilt > 90 deg'}) == want
    assert status.lost_control_text({'loss_of_control': True, 'loss_of_control_time_s': 4.58,
                                     'loss_of_control_reason': 'tilt > 90 deg'}) == want


@pytest.mark.parametrize('exc, code, text', [
    (ConfigError('duration: must be > 0'), 2, 'duration: must be > 0'),
    (ValueError('bad\nvalue'), 2, 'bad value'),
    (FileNotFoundError(errno.ENOENT, 'No such file or directory', '/x/y'), 2, '/x/y'),
    (OSError(errno.ENOSPC, 'No space left on device', '/full'), 2, 'no space left on device'),
    (PermissionError(errno.EACCES, 'Permission denied', '/ro'), 2, 'Permission denied: /ro'),
    (RecursionError(), 2, 'nested too deeply'),
    (status.CommandError('--out: exists'), 2, '--out: exists'),
    (KeyboardInterrupt(), 130, 'interrupted'),
])
def test_guard_maps_exceptions_to_one_line(capsys, exc, code, text):
    def boom():
        raise exc
    assert status.guard('x', boom) == code
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1 and 'Traceback' not in err


def test_guard_broken_pipe_is_quiet(capsys):
    def boom():
        raise BrokenPipeError()
    assert status.guard('x', boom) == status.EXIT_BROKEN_PIPE
    assert capsys.readouterr().err == ''


def test_domain_id_checked():
    assert utils.check_domain_id('42') == 42
    for bad in ('142', '-1', 'x', ''):
        with pytest.raises(status.CommandError):
            utils.check_domain_id(bad)


def test_stall_trace_threshold_parsed_or_refused():
    env = utils.STALL_TRACE_ENV
    assert utils.stall_trace_s({}) == 0.0
    assert utils.stall_trace_s({env: ' '}) == 0.0
    assert utils.stall_trace_s({env: '0.05'}) == 0.05
    assert utils.stall_trace_s({env: '0'}) == 0.0
    for bad in ('x', '-0.1', 'nan', 'inf', '50ms'):
        with pytest.raises(status.CommandError, match=env):
            utils.stall_trace_s({env: bad})


def test_numeric_settings_parsed_or_refused_naming_the_variable():
    """Each numeric $AFTDO_* setting of a run: its default when unset, its value when
    well formed, one SettingError naming it (a CommandError and a ValueError) otherwise."""
    assert utils.drain_default({}) == utils.DEFAULT_DRAIN_S
    assert utils.drain_default({utils.DRAIN_ENV: '0'}) == 0.0
    assert utils.drain_default({utils.DRAIN_ENV: '0.02'}) == 0.02
    assert utils.nice_default({utils.NICE_ENV: '5'}) == 5
    assert utils.nice_default({}) == utils.DEFAULT_NICE
    utils.check_settings({})
    cases = [(utils.DRAIN_ENV, ('x', '-0.01', '2', 'inf')),
             (utils.NICE_ENV, ('x', '-1', '20', '2.5')),
             (utils.STALL_TRACE_ENV, ('50ms',)),
             ('AFTDO_UDP_RCVBUF', ('4M', '-1'))]
    for name, bads in cases:
        for bad in bads:
            with pytest.raises(utils.SettingError, match=name):
                utils.check_settings({name: bad})
    assert issubclass(utils.SettingError, status.CommandError)
    assert issubclass(utils.SettingError, ValueError)
