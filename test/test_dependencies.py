"""Every third-party import of the package is declared for both install routes.

The imports are read from the source (an ``ast`` walk of ``aftdo_ros/`` and
``launch/``, imports inside functions included), not from a running
interpreter, so a new ``import foo`` anywhere fails here until ``foo`` is
declared:

* system route (rosdep): an ``<exec_depend>`` of package.xml, or, for a
  library without a rosdep key, a mention in package.xml's comment on keys
  that do not exist and an extra of setup.py (it must stay optional);
* venv route (pip): a requirement of setup.py's ``install_requires`` or an
  extra, found through the installed distributions' requirement graph
  (``importlib.metadata``), and requirements.txt listing what setup.py lists.
"""
import ast
from importlib import metadata
from pathlib import Path
import re
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: rosdep key of each imported non-ROS library (rosdistro rosdep/python.yaml).
#: ROS packages (rclpy, *_msgs, launch, ...) are their own keys.
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'numba': 'python3-numba',
    'tqdm': 'python3-tqdm',
    'matplotlib': 'python3-matplotlib',
    'mcap': 'mcap-ros2-support',        # the pip rule installs mcap with it
    'mcap_ros2': 'mcap-ros2-support',
    'pandas': 'python3-pandas',
}
#: imported libraries that have no rosdep key: optional, declared as a setup.py extra
NO_ROSDEP_KEY = {'pyarrow', 'dask', 'distributed', 'rotorpy'}
#: ROS 2 packages the package imports (rosdep key = package name)
ROS_PACKAGES = {'rclpy', 'builtin_interfaces', 'std_msgs', 'geometry_msgs', 'sensor_msgs',
                'nav_msgs', 'rosgraph_msgs', 'diagnostic_msgs', 'rcl_interfaces', 'tf2_msgs',
                'visualization_msgs', 'trajectory_msgs', 'launch', 'launch_ros',
                'ament_index_python'}
#: ROS packages that a pip venv gets from neither the ROS wheels nor setup.py: they
#: exist only on a ROS 2 install, where only the launch file (ros2 launch) imports them
ROS_INSTALL_ONLY = {'launch', 'launch_ros'}
#: ROS interface packages without a wheel: scripts/setup.sh builds each into the venv
#: (a rosdep key on a ROS 2 install, like any ROS package)
VENV_BUILT = {'tf2_msgs': 'scripts/build_tf2_msgs.sh'}


def imported_modules():
    """Return {top-level module: [files]} of the imports in aftdo_ros/ and launch/."""
    found = {}
    files = sorted((ROOT / 'aftdo_ros').rglob('*.py')) + sorted((ROOT / 'launch').glob('*.py'))
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                found.setdefault(top, []).append(str(path.relative_to(ROOT)))
    return found


def third_party():
    """Imported modules that are neither the standard library nor the package itself."""
    return {m: f for m, f in imported_modules().items()
            if m not in sys.stdlib_module_names and m != 'aftdo_ros'}


def _setup_constants():
    """INSTALL_REQUIRES and EXTRAS_REQUIRE of setup.py (literals, read without running it)."""
    out = {}
    for node in ast.parse((ROOT / 'setup.py').read_text()).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            name = getattr(node.targets[0], 'id', None)
            if name in ('INSTALL_REQUIRES', 'EXTRAS_REQUIRE'):
                out[name] = ast.literal_eval(node.value)
    return out['INSTALL_REQUIRES'], out['EXTRAS_REQUIRE']


def _package_xml():
    """(exec_depend keys, text of the XML comments) of package.xml."""
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    root = ET.fromstring((ROOT / 'package.xml').read_text(), parser=parser)
    deps = {e.text.strip() for e in root.iter('exec_depend')}
    comments = ' '.join(e.text for e in root.iter() if e.tag is ET.Comment)
    return deps, comments


def _req_name(req: str) -> str:
    """Normalised distribution name of a requirement string (``a_b[x]>=1`` -> ``a-b``)."""
    name = re.match(r'[A-Za-z0-9._\-]+', req.strip()).group(0)
    return re.sub(r'[-_.]+', '-', name).lower()


def _closure(reqs):
    """Names of the distributions ``reqs`` pull in (themselves included), extras followed."""
    seen, todo = set(), [(r, set(re.findall(r'\[([^\]]*)\]', r)[0].split(','))
                          if '[' in r else set()) for r in reqs]
    while todo:
        req, extras = todo.pop()
        name = _req_name(req)
        key = (name, tuple(sorted(extras)))
        if key in seen:
            continue
        seen.add(key)
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue
        for sub in dist.requires or []:
            spec, _, marker = sub.partition(';')
            wanted = re.findall(r'extra\s*==\s*[\'"]([^\'"]+)[\'"]', marker)
            if wanted and not set(wanted) & extras:
                continue
            sub_extras = (set(re.findall(r'\[([^\]]*)\]', spec)[0].split(','))
                          if '[' in spec else set())
            todo.append((spec, {e.strip() for e in sub_extras}))
    return {name for name, _ in seen}


def test_every_import_has_a_rosdep_declaration():
    deps, comments = _package_xml()
    bad = []
    for module, files in sorted(third_party().items()):
        if module in ROS_PACKAGES:
            key = module
        elif module in ROSDEP_KEYS:
            key = ROSDEP_KEYS[module]
        elif module in NO_ROSDEP_KEY:
            if module not in comments:
                bad.append(f'{module} ({files[0]}): no rosdep key, and package.xml\'s '
                           'comment does not say so')
            continue
        else:
            bad.append(f'{module} ({files[0]}): unknown import; add its rosdep key to '
                       'package.xml and to ROSDEP_KEYS here (or NO_ROSDEP_KEY + an extra)')
            continue
        if key not in deps:
            bad.append(f'{module} ({files[0]}): <exec_depend>{key}</exec_depend> missing')
    assert not bad, '\n'.join(bad)


def test_libraries_without_rosdep_key_are_optional_extras():
    install, extras = _setup_constants()
    in_extras = {_req_name(r) for reqs in extras.values() for r in reqs}
    for module in NO_ROSDEP_KEY:
        assert module not in {_req_name(r) for r in install}, module
        assert module in in_extras, f'{module}: not in any extra of setup.py'


def test_every_import_is_reached_from_setup_py():
    """Each imported module's installed distribution is required by setup.py."""
    install, extras = _setup_constants()
    reached = _closure(install + [r for reqs in extras.values() for r in reqs])
    owners = metadata.packages_distributions()
    bad = []
    for module, files in sorted(third_party().items()):
        if module in ROS_INSTALL_ONLY or module in VENV_BUILT:
            continue
        dists = {_req_name(d) for d in owners.get(module, [])}
        if not dists:
            pytest.fail(f'{module} ({files[0]}) is not installed in this venv')
        if not dists & reached:
            bad.append(f'{module} ({files[0]}): its distribution {sorted(dists)} is not '
                       'required by setup.py (install_requires or an extra)')
    assert not bad, '\n'.join(bad)


def test_runtime_imports_are_not_optional():
    """A module imported at the top of a file is a hard requirement of that file: the
    libraries of install_requires cover every top-level import outside the optional
    parts (ROS, campaign, bench)."""
    install, _ = _setup_constants()
    reached = _closure(install)
    owners = metadata.packages_distributions()
    for module in ('numpy', 'scipy', 'yaml', 'numba', 'tqdm', 'matplotlib', 'mcap',
                   'mcap_ros2'):
        dists = {_req_name(d) for d in owners.get(module, [])}
        assert dists & reached, f'{module}: not reached from install_requires'


def test_requirements_txt_lists_setup_py():
    """requirements.txt (venv runtime) = install_requires + every extra; dev tools apart."""
    install, extras = _setup_constants()
    declared = {_req_name(r) for r in install + [r for v in extras.values() for r in v]}

    def names(path):
        return {_req_name(line.split('#')[0]) for line in path.read_text().splitlines()
                if line.split('#')[0].strip()}
    runtime, dev = names(ROOT / 'requirements.txt'), names(ROOT / 'requirements-dev.txt')
    assert runtime == declared
    assert {'pytest', 'flake8', 'hypothesis', 'rosbags'} <= dev
    assert not runtime & dev
    setup_sh = (ROOT / 'scripts' / 'setup.sh').read_text()
    assert '-r requirements.txt -r requirements-dev.txt -c constraints.txt' in setup_sh


def test_the_walk_sees_nested_imports(tmp_path, monkeypatch):
    """A new import inside a function (the package imports lazily) is found and fails."""
    pkg = tmp_path / 'aftdo_ros'
    pkg.mkdir()
    (pkg / 'x.py').write_text('def f():\n    import not_declared_lib.sub\n')
    (tmp_path / 'launch').mkdir()
    monkeypatch.setattr(sys.modules[__name__], 'ROOT', tmp_path)
    assert set(third_party()) == {'not_declared_lib'}
    (tmp_path / 'package.xml').write_text((Path(__file__).resolve().parents[1]
                                           / 'package.xml').read_text())
    with pytest.raises(AssertionError, match='not_declared_lib'):
        test_every_import_has_a_rosdep_declaration()


def test_interfaces_without_a_wheel_are_built_by_setup():
    """Each of :data:`VENV_BUILT` is built by a script setup.sh runs, and is imported."""
    setup = (ROOT / 'scripts' / 'setup.sh').read_text()
    for module, script in VENV_BUILT.items():
        assert (ROOT / script).is_file(), script
        assert f'bash {script}' in setup, script
        assert module in third_party(), module
