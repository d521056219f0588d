"""Controller, observer and node names have one home, ``core/registry.py``."""
import ast
import re

import pytest

from aftdo_ros.core import registry
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.nodes import entry
from test_structure import PKG, ROOT


def _setup_nodes() -> list:
    """The ``NODES`` list of setup.py, read with ast (setup.py is not imported)."""
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', '') == 'NODES'
                                                for t in node.targets):
            return list(ast.literal_eval(node.value))
    raise AssertionError('setup.py has no NODES list')


def test_setup_py_console_scripts_are_the_registry_nodes():
    assert _setup_nodes() == list(registry.GRAPH_NODES) + [registry.RECORDER_NODE]


def test_entry_points_are_the_registry_nodes():
    nodes = list(registry.GRAPH_NODES) + [registry.RECORDER_NODE]
    assert list(entry.NODES) == nodes
    for name in nodes:
        assert callable(getattr(entry, name)), name
        assert (PKG / 'nodes' / f'{name}.py').is_file(), name
    defined = {n for n in dir(entry) if n.endswith('_node')}
    assert defined == set(nodes)


def test_one_door_for_names():
    assert registry.check_controller('smc_robust') == 'smc_robust'
    with pytest.raises(ConfigError, match=r"^controllers\[1\]: unknown controller 'mpc'"):
        registry.check_controller('mpc', 'controllers[1]')
    assert registry.check_observer(None, 'adrc') == 'eso'
    assert registry.check_observer('default', 'pid') == 'none'
    with pytest.raises(ConfigError, match=r"^observer: unknown observer 'kf'"):
        registry.check_observer('kf', 'aftdo')


#: a literal list of the controller names outside the registry
_LITERAL = re.compile(r"'aftdo',\s*'smc',\s*'smc_robust'|aftdo\|smc|\(aftdo\|"
                      r"|'aftdo',\s*'ndo',\s*'eso'|aftdo, smc, smc_robust|aftdo, ndo, eso")


def test_no_copy_of_the_name_lists():
    found = [f'{p.relative_to(ROOT)}:{n}'
             for p in sorted(PKG.rglob('*.py')) + sorted((ROOT / 'launch').glob('*.py'))
             if p.name != 'registry.py'
             for n, line in enumerate(p.read_text().splitlines(), 1) if _LITERAL.search(line)]
    assert not found, f'name lists copied from core/registry.py: {found}'
