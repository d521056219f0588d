"""One display table of the metrics: every table takes its columns from it."""
import re

from aftdo_ros.analysis import columns
from aftdo_ros.analysis.seeds import SUMMARY_KEYS
from aftdo_ros.analysis.report import TABLE_COLUMNS
from test_structure import PKG


def test_tables_take_their_columns_from_the_one_table():
    table = set(columns.METRIC_COLUMNS)
    for name, cols in (('SUMMARY_KEYS', SUMMARY_KEYS), ('TABLE_COLUMNS', TABLE_COLUMNS)):
        assert cols, name
        assert set(cols) <= table, name
        assert len({k for k, _h, _d in cols}) == len(cols), name


def test_one_header_and_decimals_per_metric():
    keys = [k for k, _h, _d in columns.METRIC_COLUMNS]
    assert len(keys) == len(set(keys))
    shared = {k for k, _h, _d in SUMMARY_KEYS} & {k for k, _h, _d in TABLE_COLUMNS}
    assert shared
    for k in shared:
        assert (dict((c[0], c) for c in SUMMARY_KEYS)[k]
                == dict((c[0], c) for c in TABLE_COLUMNS)[k])


def test_no_other_module_writes_a_header_table():
    """No (key, 'header', decimals) literal outside analysis/columns.py."""
    row = re.compile(r"\(\s*'[a-z0-9_]+_(pct|s|m|deg)'\s*,\s*'[^']+'\s*,\s*\d+\s*\)")
    found = [f'{p.relative_to(PKG)}:{n}' for p in sorted(PKG.rglob('*.py'))
             if p.name != 'columns.py'
             for n, line in enumerate(p.read_text().splitlines(), 1) if row.search(line)]
    assert not found, found
