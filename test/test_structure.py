"""The package's shape: module sizes, imports into the CLI layer, import cycles.

The import graph is read from the source (``ast``), every ``import`` and
``from ... import`` of a module counted, the ones inside functions too (a
function-level import is an arrow like any other, only paid later).
"""
import ast
import re
from pathlib import Path

from aftdo_ros import cli
from aftdo_ros.commands import bench

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / 'aftdo_ros'
MAX_LINES = 600


def _modules() -> dict:
    """Return ``{dotted module name: path}`` of every module of the package."""
    out = {}
    for path in sorted(PKG.rglob('*.py')):
        parts = list(path.relative_to(ROOT).with_suffix('').parts)
        if parts[-1] == '__init__':
            parts = parts[:-1]
        out['.'.join(parts)] = path
    return out


def _package_of(name: str, modules: dict) -> str:
    return name if (modules[name].name == '__init__.py') else name.rpartition('.')[0]


def _imports(name: str, path: Path, modules: dict) -> set:
    """Return the package modules ``name`` imports (anywhere in its body)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                pkg = _package_of(name, modules).split('.')
                pkg = pkg[:len(pkg) - node.level + 1]
                base = '.'.join(pkg + ([base] if base else []))
            targets = [f'{base}.{a.name}' if f'{base}.{a.name}' in modules else base
                       for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules:    # `import aftdo_ros.x.y` of a function: its module
                t = t.rpartition('.')[0]
            if t and t != name:
                out.add(t)
    return out


def import_graph() -> dict:
    """Return ``{module: set of package modules it imports}``."""
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def _cycles(graph: dict) -> list:
    """Return the strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_import_graph_is_read():
    """The reader sees module-level, function-level and ``from pkg import module`` arrows."""
    graph = import_graph()
    assert 'aftdo_ros.commands.status' in graph['aftdo_ros.cli']          # inside main()
    assert 'aftdo_ros.topics' in graph['aftdo_ros.utils']                # from pkg import mod
    assert 'aftdo_ros.core.scenario' in graph['aftdo_ros.bench.graph']
    assert _cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]


def test_no_arrow_into_the_cli_from_below():
    """Only the CLI (``cli.py``, ``commands/``) imports ``aftdo_ros.commands``."""
    bad = [f'{src} -> {dst}' for src, dsts in sorted(import_graph().items())
           for dst in sorted(dsts)
           if dst.startswith('aftdo_ros.commands')
           and not (src == 'aftdo_ros.cli' or src.startswith('aftdo_ros.commands'))]
    assert not bad, 'imports of the CLI layer from below it:\n' + '\n'.join(bad)


def test_no_import_cycle():
    """No two modules of the package import each other, directly or around a circle."""
    cycles = _cycles(import_graph())
    assert not cycles, 'import cycles:\n' + '\n'.join(' <-> '.join(c) for c in cycles)


def test_no_module_over_600_lines():
    """Every module of the package is at most 600 lines."""
    long = [f'{p.relative_to(ROOT)}: {n} lines' for p in sorted(PKG.rglob('*.py'))
            for n in [len(p.read_text().splitlines())] if n > MAX_LINES]
    assert not long, f'modules over {MAX_LINES} lines:\n' + '\n'.join(long)


def _cli_named_modules() -> set:
    """Modules whose file name *is* a CLI word: the CLI imports them by that name.

    ``aftdo VERB`` runs ``commands/VERB.py`` (``cli.COMMANDS``) and ``aftdo bench NAME``
    runs ``bench/NAME.py`` (``commands.bench.available()``), so their names mirror the
    command line instead of what they hold; they are the one exception to one name
    per module.
    """
    return ({PKG / 'commands' / f'{v}.py' for v in cli.COMMANDS}
            | {PKG / 'bench' / f'{n}.py' for n in bench.available()})


def test_no_two_modules_of_one_name():
    """No module or package name of the package is used twice (a reader knows which)."""
    exempt = _cli_named_modules()
    names = {}
    for path in sorted(PKG.rglob('*.py')):
        if path.name != '__init__.py' and path not in exempt:
            names.setdefault(path.stem, []).append(path.relative_to(ROOT))
    for path in sorted(PKG.rglob('__init__.py')):
        if path.parent != PKG:
            names.setdefault(path.parent.name, []).append(path.parent.relative_to(ROOT))
    twice = {n: [str(p) for p in ps] for n, ps in names.items() if len(ps) > 1}
    assert not twice, f'names used by several modules or packages: {twice}'


def test_the_cli_named_modules_exist():
    assert all(p.is_file() for p in _cli_named_modules())
    assert PKG / 'commands' / 'report.py' in _cli_named_modules()


#: a module named in a map description (not part of a path or a pattern such as <name>.py)
_MODULE_TOKEN = re.compile(r'(?<![\w./<>-])(\w+\.py)\b')


def layout_map() -> dict:
    """Return ``{path under the repository: description}`` of docs/internals.md's map.

    The map is the indented block under ``## Layout``: a name at depth d (2 d
    spaces) is a module (``x.py``) or a package (``x/``) of the entry above it at
    depth d - 1; the description runs from column 31 over the continuation lines.
    """
    text = (ROOT / 'docs' / 'internals.md').read_text()
    block = text.split('\n## Layout\n', 1)[1].split('\n## ', 1)[0]
    entries, stack, last = {}, [], None
    for line in block.splitlines():
        if not line.startswith('    ') or not line.strip():
            continue
        body = line[4:]
        indent = len(body) - len(body.lstrip())
        if indent <= 8:
            name, _, desc = body.strip().partition(' ')
            stack = stack[:indent // 2] + [name]
            last = ''.join(stack)
            entries[last] = desc.strip()
        elif last is not None:
            entries[last] += ' ' + body.strip()
    return {path: desc for path, desc in entries.items() if path.startswith('aftdo_ros/')}


def test_the_layout_map_is_read():
    entries = layout_map()
    assert 'aftdo_ros/core/registry.py' in entries
    assert 'aftdo_ros/nodes/inputs/' in entries
    assert 'plant.py' in entries['aftdo_ros/bench/']
    assert _MODULE_TOKEN.findall('see commands/<name>.py and launch/aftdo.launch.py, x.py') \
        == ['x.py']


def test_the_layout_map_is_the_tree_on_disk():
    """docs/internals.md's map names every package and nothing that does not exist."""
    entries = layout_map()
    missing = []
    for path, desc in entries.items():
        target = ROOT / path
        ok = (target / '__init__.py').is_file() if path.endswith('/') else target.is_file()
        if not ok:
            missing.append(path)
        folder = target if path.endswith('/') else target.parent
        missing += [f'{path}: {tok}' for tok in _MODULE_TOKEN.findall(desc)
                    if not (folder / tok).is_file()]
    assert not missing, f'named in the layout map but not on disk: {missing}'
    packages = {str(p.parent.relative_to(ROOT)) + '/' for p in PKG.rglob('__init__.py')}
    unnamed = sorted(packages - set(entries))
    assert not unnamed, f'packages the layout map does not name: {unnamed}'


#: function-level imports the package may hold (each where it breaks a real cost or cycle)
MAX_FUNCTION_IMPORTS = 40


def function_imports() -> list:
    """Return ``[(path, line, has a reason comment)]`` of every import inside a function.

    The reason is a ``#`` comment on the import's first line or on the line above
    it (a comment line, or an import of the same function that has one: a group).
    """
    out = []
    for path in sorted(PKG.rglob('*.py')):
        src = path.read_text()
        lines = src.splitlines()
        tree = ast.parse(src, str(path))
        seen = set()
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)) and node not in seen:
                    seen.add(node)
                    n = node.lineno
                    above = lines[n - 2].strip() if n >= 2 else ''
                    ok = ('#' in lines[n - 1] or above.startswith('#')
                          or (above.startswith(('import ', 'from ')) and '#' in above))
                    out.append((path.relative_to(ROOT), n, ok))
    return out


def test_function_level_imports_are_few_and_give_a_reason():
    found = function_imports()
    assert len(found) <= MAX_FUNCTION_IMPORTS, (
        f'{len(found)} function-level imports (at most {MAX_FUNCTION_IMPORTS}; move the '
        'others to the top of their module):\n' + '\n'.join(f'{p}:{n}' for p, n, _ in found))
    bare = [f'{p}:{n}' for p, n, ok in found if not ok]
    assert not bare, 'function-level imports without a one-line reason:\n' + '\n'.join(bare)


def test_function_imports_are_read():
    found = {(str(p), n) for p, n, _ in function_imports()}
    assert any(p.endswith('analysis/plots.py') for p, _ in found)
