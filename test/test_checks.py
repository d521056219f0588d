"""The number checks have one home (``core/checks.py``) and every parser uses it."""
import re

import numpy as np
import pytest

from aftdo_ros.core import checks
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.faults.schedule import validate_spec
from aftdo_ros.core.scenario import scenario_from_dict
from test_structure import PKG

#: an inline copy of the "number, not bool" rule
_INLINE = re.compile(r'isinstance\(\s*[\w.\[\]\'"]+\s*,\s*bool\s*\)\s*(\\\s*)?or\s+not\s+'
                     r'isinstance|and\s+not\s+isinstance\(\s*[\w.]+\s*,\s*bool\s*\)')


@pytest.mark.parametrize('v,real,finite,integer', [
    (1, True, True, True), (1.5, True, True, False), (np.int64(3), True, True, True),
    (np.float32(2.0), True, True, False), (float('inf'), True, False, False),
    (float('nan'), True, False, False), (True, False, False, False),
    (np.bool_(True), False, False, False), ('1', False, False, False), (None, False, False, False),
])
def test_predicates(v, real, finite, integer):
    assert checks.is_real(v) is real
    assert checks.is_finite_real(v) is finite
    assert checks.is_int(v) is integer


def test_raising_helpers_name_the_field():
    assert checks.finite_real(2, 'a.b') == 2.0
    with pytest.raises(ConfigError, match=r"^a\.b: must be a number, got True$"):
        checks.finite_real(True, 'a.b')
    with pytest.raises(ConfigError, match=r'^x: must be > 0, got 0$'):
        checks.finite_real(0, 'x', 0.0, strict=True)
    with pytest.raises(ConfigError, match=r'^x: must be >= 0, got -1$'):
        checks.finite_real(-1, 'x', 0.0)
    assert checks.integer(np.int32(4), 'm', 1, 4) == 4
    with pytest.raises(ConfigError, match=r'^m: must be an integer in 1\.\.4, got 5$'):
        checks.integer(5, 'm', 1, 4)
    with pytest.raises(ConfigError, match=r'^seed: must be an integer >= 0, got False$'):
        checks.integer(False, 'seed')


def test_no_inline_copy_of_the_number_rule():
    found = [f'{p.relative_to(PKG.parent)}:{n}'
             for p in sorted(PKG.rglob('*.py')) if p.name != 'checks.py'
             for n, line in enumerate(p.read_text().splitlines(), 1) if _INLINE.search(line)]
    assert not found, f'inline number checks (use aftdo_ros.core.checks): {found}'


def test_parsers_refuse_bools():
    with pytest.raises(ConfigError, match=r'^seed: must be an integer >= 0, got True$'):
        scenario_from_dict({'duration': 1.0, 'seed': True})
    with pytest.raises(ConfigError, match=r'motor: must be an integer in 1\.\.4, got True$'):
        validate_spec({'kind': 'loe', 'motor': True, 'efficiency': 0.5, 'start': 1.0}, 0)
