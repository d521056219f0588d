"""What a graph run is asked to do: :class:`GraphConfig`, checked before any process starts.

Used by :mod:`aftdo_ros.launcher` (``aftdo run``), the whole-graph tests and
``aftdo bench graph``.
"""
from dataclasses import dataclass, field
from typing import Dict, List, Optional

from aftdo_ros import affinity, outside
from aftdo_ros.core import paths
from aftdo_ros.core.checks import finite_real, integer
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.registry import check_controller, check_estimator, check_observer, MODES
from aftdo_ros.utils import DOMAIN_ID_MAX


@dataclass
class GraphConfig:
    """What to run.

    Attributes
    ----------
    scenario : str
        Scenario name or path.
    controller, observer : str
        Controller family and observer, names of ``core.registry`` (checked there).
    mode : str
        ``lockstep`` or ``realtime``.
    out : str
        Output folder (bag, logs, stats).
    seed : int or None
        Seed override.
    duration : float or None
        Duration override, s of sim time.
    noise_scale : float or None
        Scale of the scenario's sensor noise (0 = off; None = the scenario's).
    model : str or None
        ``'exact'``: the controllers' model is the plant (None/'scenario': as written).
    estimator : str or None
        ``'shared'`` or ``'none'``: the state estimator (None: the scenario's).
    domain_id : int or None
        ROS_DOMAIN_ID (None: a fresh one).
    record : bool
        Start recorder_node (bag in ``out/bag``).
    namespace : str
        Vehicle namespace ('' = root).
    params : dict
        Extra parameters per node name: ``{'sim_node': {'hold_s': 1.0}}``.
    env : dict
        Extra environment variables of every process.
    extra_subscribers : list of str
        Topic names of subscribers outside the graph (a test probe): tick 0
        waits until each is matched too (one entry per subscriber).
    force : bool
        Replace the run already in ``out`` (bag, logs, stats, launch.json);
        without it such a folder is refused before anything starts.
    respawn : bool
        Restart a graph node that dies mid-flight (as ``respawn=True`` in ROS
        launch; at most 3 times per node; not sim_node, not the recorder).
    without : list of str
        Graph nodes not started (:data:`aftdo_ros.outside.REPLACEABLE`): outside
        nodes replace them (docs/contract.md); tick 0 waits for their markers.
    outside_nodes : int or None
        Outside nodes tick 0 waits for (None: 1 when ``without`` is given).
    controller_name : str
        Controller name in ``run/info`` ('': the family, or ``external`` when
        both controller nodes are outside).
    compose : bool
        The five graph nodes in one process, ``graph_container`` (its log and
        exit code under that name; :mod:`aftdo_ros.nodes.container`).
    cpu_pin : str or None
        CPU placement, ``auto`` or ``off`` (None: ``AFTDO_CPU_PIN`` of ``env``,
        else of the environment, else ``auto``: a composed graph with the
        recorder gets one core, the recorder the others; :mod:`aftdo_ros.affinity`).
    """

    scenario: str
    controller: str = 'aftdo'
    observer: str = 'default'
    mode: str = 'lockstep'
    out: str = 'run'
    seed: Optional[int] = None
    duration: Optional[float] = None
    noise_scale: Optional[float] = None
    model: Optional[str] = None
    estimator: Optional[str] = None
    domain_id: Optional[int] = None
    record: bool = True
    namespace: str = ''
    params: Dict[str, dict] = field(default_factory=dict)
    env: Dict[str, str] = field(default_factory=dict)
    extra_subscribers: List[str] = field(default_factory=list)
    respawn: bool = False
    force: bool = False
    without: List[str] = field(default_factory=list)
    outside_nodes: Optional[int] = None
    controller_name: str = ''
    compose: bool = False
    cpu_pin: Optional[str] = None

    def validate(self) -> None:
        """Raise ConfigError naming the first bad field."""
        if self.mode not in MODES:
            raise ConfigError(f'mode: {self.mode!r} is not one of lockstep, realtime')
        try:
            affinity.policy(self.cpu_pin or self.env.get(affinity.PIN_ENV))
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        # lazy: the scenario loader brings numpy/numba; `aftdo run --help` and the launch
        # file import this module without them
        from aftdo_ros.core.scenario import load_scenario
        check_controller(self.controller)
        self.observer = check_observer(self.observer, self.controller)
        if self.domain_id is not None:
            integer(self.domain_id, 'domain_id', 0, DOMAIN_ID_MAX)
        if self.seed is not None:
            integer(self.seed, 'seed', 0)
        if self.duration is not None:
            finite_real(self.duration, 'duration', 0.0, strict=True)
        if self.noise_scale is not None:
            finite_real(self.noise_scale, 'noise_scale', 0.0)
        self.without = list(outside.parse_without(self.without))
        outside.outside_count(tuple(self.without), self.outside_nodes)
        if self.model not in (None, '', 'scenario', 'exact'):
            raise ConfigError(f"model: {self.model!r} is not 'scenario' or 'exact'")
        if self.estimator not in (None, ''):
            check_estimator(self.estimator)
        # the scenario itself, with the overrides, before any process starts
        load_scenario(str(paths.resolve('scenarios', self.scenario)), seed=self.seed,
                      duration=self.duration)
