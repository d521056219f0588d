"""Test session set-up: DDS on loopback, private ROS domains, graph tests on one worker.

Domains: the session's ``ROS_DOMAIN_ID`` (random when unset) is the base. Under
pytest-xdist (``AFTDO_TEST_WORKERS=2 scripts/test.sh``) each worker keeps to its own
share of the domains 5..95, those with ``(domain - 5) % workers == worker``
(``graph_util.worker_domains``), for its in-process nodes and for every graph run
(``graph_util.fresh_domain``), so two workers' nodes never see each other.

Graph tests (marker ``graph``: every test of a ``test_graph_*.py`` file, every
``realtime`` test, and the tests marked ``graph`` elsewhere: they start a whole node
graph, the launcher's node processes) run one after the other on one worker: under
xdist (``--dist loadfile``) they form one work unit (:func:`pytest_xdist_make_scheduler`),
and every other test file is a unit of its own (its module fixtures run once, on one
worker). So two graphs of the suite never run at the same time, module fixtures'
graphs included, and the other workers run the unit tests meanwhile.

Realtime tests (marker ``realtime``: the test judges a realtime run's timing, and
its graph needs most of the two cores) run with no other test at the same time:
each test holds a lock shared with the other workers' tests, and a realtime test
holds it alone; a realtime test that waits for the lock stops the other workers
from starting new tests (:func:`pytest_runtest_protocol`).
"""
from collections import Counter
import contextlib
import fcntl
import os
import random
import shutil
import tempfile
from pathlib import Path

import pytest

from graph_util import DOMAINS, worker_domains

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('MPLBACKEND', 'Agg')


def _session_domain() -> int:
    """This process's first domain: the session's base, or the worker's nearest to it."""
    mine = worker_domains()
    if 'AFTDO_TEST_DOMAIN_BASE' not in os.environ:
        base = os.environ.get('ROS_DOMAIN_ID')
        if base is None:
            base = str(random.Random(os.getpid()).randint(DOMAINS[0], DOMAINS[-1]))
        os.environ['AFTDO_TEST_DOMAIN_BASE'] = base
    base = int(os.environ['AFTDO_TEST_DOMAIN_BASE'])
    return min(mine, key=lambda d: (abs(d - base), d))


os.environ['ROS_DOMAIN_ID'] = str(_session_domain())


@pytest.fixture(scope='module')
def ctx():
    """An rclpy context of its own for a module's in-process nodes (node_util.make_node)."""
    import rclpy   # here, not at the top: most test modules never load rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


_locks = {}


def pytest_configure(config):
    """Under xdist, in the controller: the folder of the workers' locks (env, inherited)."""
    controller = getattr(config, 'workerinput', None) is None
    if controller and config.getoption('numprocesses', None):
        _locks['folder'] = tempfile.mkdtemp(prefix='aftdo-test-locks-')
        os.environ['AFTDO_TEST_LOCKS'] = _locks['folder']


def pytest_unconfigure(config):
    """The controller removes the lock folder once the workers are gone."""
    folder = _locks.pop('folder', None)
    if folder:
        shutil.rmtree(folder, ignore_errors=True)


def _lock_dir(config) -> Path:
    """The folder of the locks the workers of one xdist run share (None without xdist)."""
    if getattr(config, 'workerinput', None) is None or 'AFTDO_TEST_LOCKS' not in os.environ:
        return None
    return Path(os.environ['AFTDO_TEST_LOCKS'])


@contextlib.contextmanager
def _flock(path: Path, mode: int):
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, mode)
        yield
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_protocol(item, nextitem):
    """Under xdist: a ``realtime`` test runs (set-up to teardown) with no other test.

    Two locks in the run's shared folder: ``run`` (shared by ordinary tests,
    exclusive for a realtime one) and ``gate``, a turnstile every test passes
    before it takes ``run``; a realtime test holds the gate while it waits for
    ``run``, so the other workers finish their current test and then wait. Outermost
    wrapper (``tryfirst``): the wait is not counted in the test's timeout.
    """
    folder = _lock_dir(item.config)
    if folder is None:
        yield
        return
    realtime = item.get_closest_marker('realtime') is not None
    gate, run = folder / 'gate', folder / 'run'
    if realtime:
        with _flock(gate, fcntl.LOCK_EX), _flock(run, fcntl.LOCK_EX):
            yield
        return
    with _flock(gate, fcntl.LOCK_EX):
        pass
    with _flock(run, fcntl.LOCK_SH):
        yield


#: the xdist work unit of every graph test (module docstring)
GRAPH_GROUP = 'graph'


def is_graph_test(item) -> bool:
    """True for a test that starts a node graph (module docstring: marker ``graph``)."""
    return (item.path.name.startswith('test_graph_')
            or item.get_closest_marker('graph') is not None
            or item.get_closest_marker('realtime') is not None)


def _graph_ids_file(config) -> Path:
    """Where the workers write the node ids of the graph tests for the scheduler."""
    folder = _lock_dir(config) or Path(os.environ['AFTDO_TEST_LOCKS'])
    return folder / 'graph-tests.txt'


@pytest.hookimpl(wrapper=True)
def pytest_collection_modifyitems(config, items):
    """Under xdist: the graph tests first, then the files, longest first; graph ids written.

    The scheduler (:func:`pytest_xdist_make_scheduler`) hands out work units in this
    order, each worker one, then more only when it has at most two tests left: the
    graph unit goes to the first worker, the files follow, those with the most
    ``slow`` tests (then the most tests) first, so no long file is handed out last.
    In the graph unit the realtime tests come last: the lockstep graphs run beside the
    other worker's files, and a realtime test, which waits until the other worker's
    current test has ended, mostly finds that worker done. Otherwise the collection
    order stays (a module's other tests stay together, its module fixtures run once).
    Each worker writes the graph tests' node ids (the same list) for the scheduler.
    """
    result = yield
    if getattr(config, 'workerinput', None) is None or _lock_dir(config) is None:
        return result
    graph = {id(item) for item in items if is_graph_test(item)}
    slow = Counter(str(item.path) for item in items
                   if id(item) not in graph and item.get_closest_marker('slow'))
    count = Counter(str(item.path) for item in items if id(item) not in graph)
    realtime = {id(item) for item in items if item.get_closest_marker('realtime')}
    items.sort(key=lambda item: (0, int(id(item) in realtime), 0) if id(item) in graph else
               (1, -slow[str(item.path)], -count[str(item.path)]))
    path = _graph_ids_file(config)
    tmp = path.with_name(f'{path.name}.{os.getpid()}')
    tmp.write_text(''.join(item.nodeid + '\n' for item in items if id(item) in graph))
    os.replace(tmp, path)
    return result


def pytest_xdist_make_scheduler(config, log):
    """Under ``--dist loadfile``: each test file one work unit, all graph tests one unit.

    The graph unit runs on one worker, so no two graph tests (module fixtures' graphs
    included) ever run at the same time; the other workers run the files meanwhile.
    """
    if config.getvalue('dist') != 'loadfile':
        return None
    from xdist.scheduler import LoadScopeScheduling

    class GraphUnitScheduling(LoadScopeScheduling):
        """LoadScope with the scope of a test: ``graph`` or its file."""

        graph_ids = None

        def _split_scope(self, nodeid: str) -> str:
            if self.graph_ids is None:
                self.graph_ids = set(_graph_ids_file(config).read_text().split('\n'))
            return GRAPH_GROUP if nodeid in self.graph_ids else nodeid.split('::', 1)[0]

    return GraphUnitScheduling(config, log)
