"""Parameters of the graph nodes: descriptors, the common declarations, validation.

* :class:`WholeNumberDoubles`: a double parameter also takes a whole number.
* :func:`desc`: a ``ParameterDescriptor`` with its range.
* :func:`declare_common`: the parameters every graph node has (scenario,
  mode, controller, observer, seed, duration, ..., the timeouts and the
  readiness handshake), each with its descriptor.
* :func:`choice`, :func:`load_scenario_parameter`: read and check them.
* :func:`refuse_change`: the on-set check of runtime changes (finite doubles,
  per-parameter validators).
"""
import math
import os
from typing import Callable, Dict, Optional

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.parameter import Parameter

from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.paths import resolve
from aftdo_ros.core.registry import CONTROLLERS, DEFAULT_ESTIMATOR, OBSERVER_CHOICES
from aftdo_ros.core.scenario import load_scenario

EXECUTORS = ('events', 'single')
#: values of the nodes' ``observer`` parameter: a registry choice or ``default``
OBSERVER_PARAM_VALUES = ('default',) + OBSERVER_CHOICES
DEFAULT_SCENARIO = 'paper_b'   # what a bare `ros2 run aftdo_ros sim_node` flies (launch default)


class WholeNumberDoubles:
    """Node mixin: a double parameter also takes a whole number (``-p duration:=3``).

    ROS 2 types a command-line or YAML value ``3`` as INTEGER, and a parameter
    declared with a double default then refuses it ("expecting type 'DOUBLE'").
    Declaring one with a float default converts an INTEGER override to DOUBLE
    first, and a pre-set callback does the same for runtime changes
    (``ros2 param set /sim_node hold_s 1``), so the declared type and its
    ``floating_point_range`` stay as they are.
    """

    def declare_parameter(self, name, value=None, descriptor=None, ignore_override=False):
        """Declare ``name``; an INTEGER override of a float default becomes a double."""
        if isinstance(value, float):
            overrides = getattr(self, '_parameter_overrides', None)
            over = overrides.get(name) if overrides is not None else None
            if over is not None and over.type_ == Parameter.Type.INTEGER:
                overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(over.value))
        if not getattr(self, '_whole_numbers_hooked', False):
            self._whole_numbers_hooked = True
            self.add_pre_set_parameters_callback(self._integers_to_doubles)
        return super().declare_parameter(name, value, descriptor, ignore_override)

    def _integers_to_doubles(self, params):
        out = []
        for p in params:
            if (p.type_ == Parameter.Type.INTEGER and self.has_parameter(p.name)
                    and self.get_parameter(p.name).type_ == Parameter.Type.DOUBLE):
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        return out


def desc(description: str, *, read_only: bool = False, fmin: Optional[float] = None,
         fmax: Optional[float] = None, imin: Optional[int] = None,
         imax: Optional[int] = None) -> ParameterDescriptor:
    """Return a ``ParameterDescriptor``: ``description``, read-only flag, a double range
    ``[fmin, fmax]`` or an integer range ``[imin, imax]``."""
    d = ParameterDescriptor(description=description, read_only=read_only)
    if fmin is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(fmin),
                                                     to_value=float(fmax), step=0.0)]
    if imin is not None:
        d.integer_range = [IntegerRange(from_value=int(imin), to_value=int(imax), step=1)]
    return d


def declare_common(node) -> None:
    """Declare the parameters every graph node has on ``node`` (see :class:`GraphNode`).

    Read-only unless noted in their descriptions; the values are read by the
    node (:func:`choice`, :func:`load_scenario_parameter`, ``get_parameter``).
    """

    node.declare_parameter('scenario', DEFAULT_SCENARIO, desc(
        'scenario YAML: a file path or a name in config/scenarios', read_only=True))
    node.declare_parameter('mode', 'lockstep', desc(
        'lockstep (plant waits for each tick\'s commands, /clock published) or realtime '
        '(wall-clock timer)', read_only=True))
    node.declare_parameter('controller', 'aftdo', desc(
        f'controller family: {"|".join(CONTROLLERS)}', read_only=True))
    node.declare_parameter('observer', 'default', desc(
        f'disturbance observer: {"|".join(OBSERVER_PARAM_VALUES)} (default: the family\'s)',
        read_only=True))
    node.declare_parameter('seed', -1, desc(
        'random seed of the run (-1 = the scenario\'s seed)', read_only=True,
        imin=-1, imax=2 ** 31 - 1))
    node.declare_parameter('duration', 0.0, desc(
        'run duration, s of sim time (<= 0: the scenario\'s)', read_only=True,
        fmin=-1.0, fmax=1e6))
    node.declare_parameter('noise_scale', -1.0, desc(
        'scale of the scenario\'s sensor noise sigmas (0 = no noise; < 0 = the '
        'scenario\'s)', read_only=True, fmin=-1.0, fmax=1e3))
    node.declare_parameter('model', 'scenario', desc(
        'nominal model of the controllers: scenario (its model: section) or exact '
        '(the plant itself)', read_only=True))
    node.declare_parameter('estimator', '', desc(
        'state estimator: shared (the controllers and the observer read estimator/odom) '
        'or none (sensors/odom, the ablation); empty: the scenario\'s, else '
        f'{DEFAULT_ESTIMATOR}', read_only=True))
    node.declare_parameter('executor', os.environ.get('AFTDO_EXECUTOR', 'events'), desc(
        'executor: events (rclpy.experimental.EventsExecutor) or single '
        '(SingleThreadedExecutor)', read_only=True))
    node.declare_parameter('stats_file', '', desc(
        'path of a JSON file the node writes its publish/receive counts to at '
        'shutdown (empty: none)', read_only=True))
    node.declare_parameter('input_timeout_s', 2.0, desc(
        'lockstep: wall-clock seconds to wait for a required input of the current tick '
        'before proceeding with the last one (logged)', fmin=0.01, fmax=60.0))
    node.declare_parameter('start_timeout_s', 30.0, desc(
        'wall-clock seconds tick 0 waits for its inputs (lockstep: any input of tick 0, '
        'then as after input_timeout_s; realtime: sim_node before it starts the clock): '
        'the start-up bound, for the nodes\' first callbacks, which a loaded machine runs '
        'far slower than later ticks', read_only=True, fmin=0.01, fmax=600.0))
    node.declare_parameter('optional_timeout_s', 1.0, desc(
        'lockstep: wall-clock seconds to wait for the disturbance estimate of the current '
        'tick before running without compensation (logged)', fmin=0.0, fmax=60.0))
    node.declare_parameter('stale_periods', 10, desc(
        'realtime: an input whose stamp lags the current tick by more than this many '
        'control periods is stale', imin=1, imax=10000))
    node.declare_parameter('realtime_depth', 1, desc(
        'realtime: history depth (messages) of the stream subscriptions, so a consumer '
        'that falls behind skips to the newest inputs (lockstep: the table depth)',
        read_only=True, imin=1, imax=10000))
    node.declare_parameter('sensor_qos', 'auto', desc(
        'reliability of the stream inputs (sensors/odom, commands, setpoints): auto '
        '(lockstep reliable, every tick counts; realtime best_effort, the newest input '
        'counts: a reliable input that lost a packet delivers nothing newer until the '
        'repair, measured 1.0-1.2 s), reliable, or best_effort (also takes best-effort '
        'sources: PX4, MAVROS, Aerostack2 odometry)', read_only=True))
    node.declare_parameter('expect_recorder', False, desc(
        'readiness handshake: the run records, so every publisher waits for the '
        'recorder\'s subscription too', read_only=True))
    node.declare_parameter('extra_subscribers', '', desc(
        'readiness handshake: comma-separated topic names, one more expected subscriber '
        'per occurrence (e.g. a test probe), waited for before tick 0', read_only=True))
    node.declare_parameter('absent_nodes', '', desc(
        'readiness handshake: comma-separated graph nodes the run leaves out (outside '
        'nodes replace them, docs/contract.md): their subscriptions are not waited for',
        read_only=True))


def choice(node, name: str, allowed) -> str:
    """Return parameter ``name`` of ``node`` as a string; ConfigError unless ``allowed``."""
    value = str(node.get_parameter(name).value)
    if value not in allowed:
        raise ConfigError(f'parameter {name}: {value!r} is not one of {", ".join(allowed)}')
    return value


def refuse_change(params, validators: Dict[str, Callable]) -> Optional[SetParametersResult]:
    """Return the refusal of a runtime change of ``params``, or None when every value is fine.

    A double must be finite; a parameter with a validator ``check(value) ->
    reason | None`` must pass it.
    """
    for p in params:
        if p.type_ in (ParameterType.PARAMETER_DOUBLE,) and not math.isfinite(p.value):
            return SetParametersResult(successful=False,
                                       reason=f'{p.name}: {p.value} is not finite')
        check = validators.get(p.name)
        if check is not None:
            reason = check(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=f'{p.name}: {reason}')
    return None


def load_scenario_parameter(node):
    """Load the ``scenario`` parameter of ``node`` with its seed/duration/noise/model overrides."""
    path = str(node.get_parameter('scenario').value)
    if not path:
        raise ConfigError('parameter scenario: empty (give a scenario name or path)')
    seed = int(node.get_parameter('seed').value)
    duration = float(node.get_parameter('duration').value)
    noise_scale = float(node.get_parameter('noise_scale').value)
    model = str(node.get_parameter('model').value)
    estimator = str(node.get_parameter('estimator').value) or None
    # the estimator goes to load_scenario, which picks the gains files tuned for it
    sc = load_scenario(str(resolve('scenarios', path)), seed=None if seed < 0 else seed,
                       duration=None if duration <= 0 else duration, estimator=estimator)
    return sc.with_benchmark(noise_scale=None if noise_scale < 0 else noise_scale,
                             model=model, estimator=estimator)
