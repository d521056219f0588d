"""The one registry of names: controllers, observers, time modes and graph nodes.

Everything that lists or validates one of these names (the pipeline, the
scenario loader, the controller laws, the nodes' parameters, the launcher,
the launch file and the CLI choices) takes it from here, and a name given by
a user is checked at one door, :func:`check_controller` / :func:`check_observer`.
Pure Python: the launch file and the CLI import it without numpy or rclpy costs.
"""

from aftdo_ros.core.errors import ConfigError

#: Controller families (``core.controllers.laws``): AFTDO-FTC, SMC with the
#: paper's eta = 0.1, SMC with a robust fixed eta, linear ADRC, PID (triple pole).
CONTROLLERS = ('aftdo', 'smc', 'smc_robust', 'adrc', 'pid')

#: Disturbance observers (``core.observers``).
OBSERVERS = ('aftdo', 'ndo', 'eso')

#: Observer names a run accepts: an observer, or ``none`` (no estimate).
OBSERVER_CHOICES = ('none',) + OBSERVERS

#: The observer each controller family runs with by default.
DEFAULT_OBSERVER = {'aftdo': 'aftdo', 'smc': 'none', 'smc_robust': 'none', 'adrc': 'eso',
                    'pid': 'none'}

#: State estimators a run accepts (``core.estimation``, docs/estimation.md): ``shared``
#: (one estimate for every controller family and the observer) or ``none`` (the raw
#: measurement); ``DEFAULT_ESTIMATOR`` when the scenario and the command line say nothing.
ESTIMATORS = ('none', 'shared')
DEFAULT_ESTIMATOR = 'none'

#: Time modes of the node graph: ``lockstep`` (sim_node publishes ``/clock`` and
#: advances only on complete inputs) and ``realtime`` (steady wall-clock ticks).
MODES = ('lockstep', 'realtime')

#: The nodes of one vehicle's control graph, in start order.
GRAPH_NODES = ('sim_node', 'fault_injector_node', 'estimator_node', 'observer_node',
               'position_node', 'attitude_node')

#: The node that runs only in a graph with the shared estimator.
ESTIMATOR_NODE = 'estimator_node'


def graph_nodes(estimator: str = DEFAULT_ESTIMATOR) -> tuple:
    """The graph nodes of a run with ``estimator`` (``shared``: all of
    :data:`GRAPH_NODES`; ``none``: without :data:`ESTIMATOR_NODE`), in start order."""
    return tuple(n for n in GRAPH_NODES if estimator == 'shared' or n != ESTIMATOR_NODE)


#: The recorder node (optional in a graph run).
RECORDER_NODE = 'recorder_node'

#: Layout of a graph run's output folder (``aftdo run`` and the launch file):
#: ``OUT/bag`` the recording, ``OUT/logs/<node>.log``, ``OUT/stats/<node>.json``.
BAG_DIR = 'bag'
LOGS_DIR = 'logs'
STATS_DIR = 'stats'


def check_controller(name, where: str = 'controller') -> str:
    """Return ``name`` if it is a controller family, else a ConfigError naming ``where``."""
    if name not in CONTROLLERS:
        raise ConfigError(f'{where}: unknown controller {name!r} '
                          f'(one of: {", ".join(CONTROLLERS)})')
    return name


def check_observer(name, controller: str | None = None, where: str = 'observer') -> str:
    """Return an observer choice; ``None``/``''``/``'default'`` -> ``controller``'s default.

    Raises ConfigError naming ``where`` for a name outside :data:`OBSERVER_CHOICES`.
    """
    if name in (None, '', 'default'):
        return DEFAULT_OBSERVER[check_controller(controller or 'aftdo')]
    if name not in OBSERVER_CHOICES:
        raise ConfigError(f'{where}: unknown observer {name!r} '
                          f'(one of: {", ".join(OBSERVER_CHOICES)})')
    return name


def check_estimator(name, where: str = 'estimator') -> str:
    """Return a state-estimator name of :data:`ESTIMATORS` (None/'' -> the default).

    Raises ConfigError naming ``where`` for any other name.
    """
    if name in (None, ''):
        return DEFAULT_ESTIMATOR
    if name not in ESTIMATORS:
        raise ConfigError(f'{where}: unknown estimator {name!r} '
                          f'(one of: {", ".join(ESTIMATORS)})')
    return str(name)


assert set(DEFAULT_OBSERVER) == set(CONTROLLERS)
assert set(DEFAULT_OBSERVER.values()) <= set(OBSERVER_CHOICES)
