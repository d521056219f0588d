"""Every topic of the node graph: name, type, unit, frame, rate and QoS, in one table.

Names are relative (except ``/clock``), so remapping the namespace
(``--ros-args -r __ns:=/uav2``) moves a whole vehicle. Nodes, the recorder,
the offline bag exporter and the documentation all read this module; nothing
else spells a topic name.

QoS classes
-----------
``stream``
    Sensor-rate streams (250 Hz and 50 Hz): RELIABLE, KEEP_LAST depth 1000,
    VOLATILE. Reliable with a deep history so that the recorder, a Python
    process that may stall for tens of milliseconds, loses nothing
    (docs/recording.md#channels-and-qos: depth 10 lost 3 % of a 1 kHz stream, depth 1000 none).
``latched``
    Fault state and run description (``fault/active``, ``run/info``) and
    ``/diagnostics``: RELIABLE, KEEP_LAST depth 100, TRANSIENT_LOCAL, so a late
    subscriber (recorder, analysis tool) still gets every change so far (the
    recorder subscribes to ``/diagnostics`` when it discovers it, which is not
    part of the readiness handshake: with volatile durability the first reports
    of a node would be missing from a bag).
``command``
    User commands and replies (``fault/command``, ``fault/status``):
    RELIABLE, KEEP_LAST depth 1000, VOLATILE (deep enough that a burst of
    commands, and of their replies, is not cut by the history).
``clock``
    ``/clock``: RELIABLE, KEEP_LAST depth 1000, VOLATILE offered; rclpy's own
    time source subscribes best effort, which a reliable offer satisfies.
``status``
    ``/tf``: RELIABLE, KEEP_LAST depth 1000, VOLATILE: tf2_ros' dynamic
    broadcaster's profile but ten times deeper, so a recorder that falls 0.2 s
    (100 messages of two publishers at 250 Hz) behind a lockstep graph loses
    no transform (a loaded run lost 2 of 4500 at depth 100); tf2 listeners'
    depth-100 requests match it.

Global topics: ``/clock``, ``/tf``, ``/tf_static`` and ``/diagnostics`` are
absolute (one per graph, as every ROS 2 tool expects them); under a namespace
the frames in ``/tf`` carry it as a prefix (``uav2/odom``) and every
diagnostic status names its node with the namespace.

Frames (REP 103, REP 105): ``odom`` is the world frame, ENU (x east, y north,
z up); ``base_link`` the body, FLU (x forward, y left, z up). ``/tf`` carries
the true pose (``odom -> base_link``, sim_node) and the measured one
(``odom -> base_link_measured``, fault_injector_node), ``/tf_static`` and
``robot_description`` the vehicle model (:mod:`aftdo_ros.vehicle_model`).
The ``tf2_msgs`` interface has no pip wheel: ``scripts/build_tf2_msgs.sh``
builds it into the venv; where it cannot be imported, nothing publishes
``/tf`` and the recorder derives it from the odometry for the bag.

Input QoS: the consumers' stream subscriptions take the ``sensor_qos``
parameter: ``auto`` (default: ``reliable``, the table, in lockstep, where
every tick counts; ``best_effort`` in realtime, where only the newest input
counts and a reliable input that lost a packet delivers nothing newer until
the repair), or one of :data:`SENSOR_QOS`: ``reliable``, or ``best_effort``,
which also receives from best-effort publishers (PX4, MAVROS, Aerostack2
odometry). Publishers always offer the table's QoS, so the recorder's
reliable subscriptions still get every message.

Transport
---------
The graph's processes carry every topic over UDP on loopback
(:data:`FASTDDS_PROFILE_XML`, given by the launcher as Fast DDS' default
profile), not over shared memory. With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
rmw_fastrtps replaces Fast DDS' built-in transports by its own shared memory and
UDPv4 ones (``FASTDDS_BUILTIN_TRANSPORTS`` has no effect then), and Fast DDS
prefers shared memory between processes of one host. A process SIGKILLed while
its shared-memory port is matched leaves the port behind, and a live writer
matched to one of its readers blocks in ``publish()`` for the port's health check
(``healthy_check_timeout_ms``, 1 s), once or twice: longer than the plant holds a
command (docs/nodes.md#a-dead-node). The profile sets every participant's default
unicast locator to UDPv4 ``127.0.0.1``, so a process with it offers no
shared-memory locator and its peers send it user data over UDP (discovery runs
over UDP already); a process without it (a test's probe) is still reached over
shared memory.

The same profile sets every data writer's NACK suppression duration to 20 ms
(:data:`NACK_SUPPRESSION_NS`; Fast DDS' default is 0). After each send to a
remote reader a writer arms a timer of that duration (the sample is
"underway" until it fires, and a NACK for it is ignored meanwhile); with 0 the
timer fires at once, so every message sent over UDP woke the sending process's
Fast DDS event thread, which on the composed graph's pinned core preempted the
container's thread once per message (about 23 500 times a second in a
lockstep run with the recorder). An armed timer is not armed again, so at
20 ms a writer wakes that thread at most 50 times a second. The price: a NACK
for a sample sent less than 20 ms ago is ignored, and the reader asks again
only after the writer's next heartbeat, so the repair of a lost datagram can
wait longer than 20 ms (docs/nodes.md, the graph speed section).

Readiness handshake
-------------------
``run/ready`` is never published: a graph node creates a subscription on it
once every one of its publishers is matched by the subscribers the run expects
(:func:`graph_subscribers` + the recorder + extra subscribers such as a test
probe) and each of its stream inputs has a matched publisher; ``sim_node``
starts tick 0 when it has discovered all of these marker subscriptions and its
own publishers are matched the same way.
"""
from dataclasses import dataclass
import hashlib
import importlib
import os
import tempfile
from typing import Dict, Iterator, List, Optional, Tuple

# Rate keys: the nominal rate of a topic, resolved against the scenario's rates.
RATE_CONTROL = 'control'     # once per control tick (default 250 Hz)
RATE_POSITION = 'position'   # once per position tick (default 50 Hz)
RATE_EVENT = 'event'         # on change / on command
RATE_ONCE = 'once'           # once per run (transient local)
RATE_ODOMETRY = 'odometry'   # once per recorded odometry message (2 per control tick)
RATE_DIAGNOSTICS = 'diagnostics'  # 1 Hz per node (wall clock)

DIAGNOSTICS_HZ = 1.0
SENSOR_QOS = ('reliable', 'best_effort')
RATE_NEVER = 'never'         # never published: a marker endpoint (run/ready)

QOS_STREAM = 'stream'
QOS_LATCHED = 'latched'
QOS_COMMAND = 'command'
QOS_CLOCK = 'clock'
QOS_STATUS = 'status'

FRAME_WORLD = 'odom'
FRAME_BODY = 'base_link'
# Child frame of the measured state in /tf (true state: FRAME_BODY), REP 105 names.
FRAME_BODY_MEASURED = 'base_link_measured'

MOTOR_NAMES = ('motor1', 'motor2', 'motor3', 'motor4')


@dataclass(frozen=True)
class Topic:
    """One topic of the graph.

    Attributes
    ----------
    key : str
        Python identifier used in code (``topics.SIM_ODOM.name``).
    name : str
        Topic name, relative unless it starts with ``/``.
    type_name : str
        ``pkg/msg/Type``.
    unit : str
        Units of the payload.
    frame : str
        ``header.frame_id`` (and ``child_frame_id`` after a ``->``), or ``-``.
    rate : str
        One of ``control``, ``position``, ``event``, ``once``, ``never``.
    qos : str
        QoS class: ``stream``, ``latched``, ``command`` or ``clock``.
    source : str
        Publishing node (or ``user``).
    sinks : tuple of str
        Subscribing nodes.
    content : str
        One-line description.
    live : bool
        False for a topic that only exists in bags (written by the recorder).
    """

    key: str
    name: str
    type_name: str
    unit: str
    frame: str
    rate: str
    qos: str
    source: str
    sinks: Tuple[str, ...]
    content: str
    live: bool = True


TOPICS: Tuple[Topic, ...] = (
    Topic('CLOCK', '/clock', 'rosgraph_msgs/msg/Clock', 's', '-', RATE_CONTROL, QOS_CLOCK,
          'sim_node', ('all (use_sim_time)',), 'sim time t_k (lockstep mode only)'),
    Topic('RUN_INFO', 'run/info', 'std_msgs/msg/String', '-', '-', RATE_ONCE, QOS_LATCHED,
          'sim_node', ('recorder_node',),
          'JSON: scenario, preset, controller, observer, seed, rates, vehicle limits'),
    Topic('SIM_LOSS_OF_CONTROL', 'sim/loss_of_control', 'std_msgs/msg/String', 's', '-',
          RATE_EVENT, QOS_LATCHED, 'sim_node', ('recorder_node',),
          'JSON {"time_s": s, "reason": str}: the plant\'s loss of control (once)'),
    Topic('SIM_ODOM', 'sim/odom', 'nav_msgs/msg/Odometry', 'm, m/s, rad/s', 'odom -> base_link',
          RATE_CONTROL, QOS_STREAM, 'sim_node', ('fault_injector_node', 'recorder_node'),
          'true state; pose in odom, twist in base_link'),
    Topic('SIM_DISTURBANCE_TRUE', 'sim/disturbance_true', 'geometry_msgs/msg/AccelStamped',
          'm/s^2, rad/s^2', 'odom', RATE_CONTROL, QOS_STREAM, 'sim_node', ('recorder_node',),
          'true lumped d: linear world m/s^2, angular Euler-angle rad/s^2'),
    Topic('SIM_ROTOR_SPEED', 'sim/rotor_speed', 'sensor_msgs/msg/JointState', 'rad/s',
          'base_link', RATE_CONTROL, QOS_STREAM, 'sim_node', ('recorder_node',),
          'actual rotor speeds (velocity), motor1..motor4'),
    Topic('SENSORS_ODOM', 'sensors/odom', 'nav_msgs/msg/Odometry', 'm, m/s, rad/s',
          'odom -> base_link', RATE_CONTROL, QOS_STREAM, 'fault_injector_node',
          ('estimator_node', 'observer_node', 'position_node', 'attitude_node',
           'recorder_node'),
          'measured state y (after sensor faults); the controllers\' and the observer\'s '
          'input with estimator none'),
    Topic('ESTIMATOR_ODOM', 'estimator/odom', 'nav_msgs/msg/Odometry', 'm, m/s, rad/s',
          'odom -> base_link', RATE_CONTROL, QOS_STREAM, 'estimator_node',
          ('observer_node', 'position_node', 'attitude_node', 'recorder_node'),
          'shared state estimate with its covariance; the controllers\' and the observer\'s '
          'input with estimator shared'),
    Topic('ESTIMATOR_GYRO_BIAS', 'estimator/gyro_bias', 'geometry_msgs/msg/Vector3Stamped',
          'rad/s', 'base_link', RATE_CONTROL, QOS_STREAM, 'estimator_node', ('recorder_node',),
          'gyro bias estimate of the shared estimator'),
    Topic('OBSERVER_DISTURBANCE', 'observer/disturbance', 'geometry_msgs/msg/AccelStamped',
          'm/s^2, rad/s^2', 'odom', RATE_CONTROL, QOS_STREAM, 'observer_node',
          ('position_node', 'attitude_node', 'recorder_node'), 'estimated lumped d_hat'),
    Topic('OBSERVER_EFFECTIVENESS', 'observer/effectiveness', 'sensor_msgs/msg/JointState',
          '-', 'base_link', RATE_CONTROL, QOS_STREAM, 'observer_node', ('recorder_node',),
          'per-motor effectiveness from d_hat: position = thrust, velocity = speed fraction'),
    Topic('FAULT_ISOLATION', 'fault/isolation', 'std_msgs/msg/String', '-', '-', RATE_EVENT,
          QOS_LATCHED, 'observer_node', ('position_node', 'attitude_node', 'recorder_node'),
          'JSON complete-loss decision {"motor", "effectiveness", "t_detect", ...}, once'),
    Topic('CONTROL_MODE', 'control/mode', 'std_msgs/msg/String', '-', '-', RATE_EVENT,
          QOS_LATCHED, 'attitude_node', ('recorder_node',),
          'JSON fault-tolerant mode switch {"t", "mode", "motors", "recoverable", "reason"}'),
    Topic('CONTROL_REFERENCE', 'control/reference', 'geometry_msgs/msg/PoseStamped', 'm, rad',
          'odom', RATE_POSITION, QOS_STREAM, 'position_node', ('recorder_node',),
          'position reference; orientation = yaw reference'),
    Topic('CONTROL_ATTITUDE_SETPOINT', 'control/attitude_setpoint',
          'geometry_msgs/msg/QuaternionStamped', '-', 'odom', RATE_POSITION, QOS_STREAM,
          'position_node', ('attitude_node', 'recorder_node'),
          'desired attitude q_d (body -> world, xyzw)'),
    Topic('CONTROL_THRUST_SETPOINT', 'control/thrust_setpoint', 'geometry_msgs/msg/Vector3Stamped',
          'N', 'base_link', RATE_POSITION, QOS_STREAM, 'position_node',
          ('attitude_node', 'recorder_node'), 'z = collective thrust along body z'),
    Topic('CONTROL_MOTOR_CMD', 'control/motor_cmd', 'sensor_msgs/msg/JointState', 'rad/s',
          'base_link', RATE_CONTROL, QOS_STREAM, 'attitude_node',
          ('fault_injector_node', 'estimator_node', 'observer_node', 'sim_node',
           'recorder_node'),
          'nominal rotor speed commands (velocity), motor1..motor4'),
    Topic('SIM_MOTOR_CMD', 'sim/motor_cmd', 'sensor_msgs/msg/JointState', 'rad/s', 'base_link',
          RATE_CONTROL, QOS_STREAM, 'fault_injector_node', ('sim_node', 'recorder_node'),
          'rotor speed commands after actuator faults'),
    Topic('DISTURBANCE_WIND', 'disturbance/wind', 'geometry_msgs/msg/Vector3Stamped', 'm/s',
          'odom', RATE_CONTROL, QOS_STREAM, 'fault_injector_node', ('sim_node', 'recorder_node'),
          'wind velocity, world frame'),
    Topic('RUN_READY', 'run/ready', 'std_msgs/msg/String', '-', '-', RATE_NEVER, QOS_COMMAND,
          '-', ('fault_injector_node', 'estimator_node', 'observer_node', 'position_node',
                'attitude_node'),
          'readiness marker, never published: a node subscribes once its endpoints are '
          'matched; sim_node starts tick 0 when all have'),
    Topic('FAULT_COMMAND', 'fault/command', 'std_msgs/msg/String', '-', '-', RATE_EVENT,
          QOS_COMMAND, 'user', ('fault_injector_node', 'recorder_node'),
          'JSON runtime fault command (op add/clear)'),
    Topic('FAULT_ACTIVE', 'fault/active', 'std_msgs/msg/String', '-', '-', RATE_EVENT,
          QOS_LATCHED, 'fault_injector_node', ('recorder_node',),
          'JSON {"t": s, "faults": [...]}, on change'),
    Topic('FAULT_STATUS', 'fault/status', 'std_msgs/msg/String', '-', '-', RATE_EVENT,
          QOS_COMMAND, 'fault_injector_node', ('user', 'recorder_node'),
          'JSON result of each fault command'),
    Topic('CONTROL_GOAL', 'control/goal', 'geometry_msgs/msg/PoseStamped', 'm, rad', 'odom',
          RATE_EVENT, QOS_COMMAND, 'user', ('position_node', 'recorder_node'),
          'position goal (orientation = yaw), the reference from its stamp on (0: now)'),
    Topic('CONTROL_PATH', 'control/path', 'nav_msgs/msg/Path', 'm, rad', 'odom', RATE_EVENT,
          QOS_COMMAND, 'user', ('position_node', 'recorder_node'),
          'trajectory: each pose the reference from its stamp on'),
    Topic('CONTROL_GOAL_STATUS', 'control/goal_status', 'std_msgs/msg/String', '-', '-',
          RATE_EVENT, QOS_COMMAND, 'position_node', ('user', 'recorder_node'),
          'JSON result of each goal and path {"ok", "message", "source", "apply_at_s", ...}'),
    Topic('DIAGNOSTICS', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'Hz, counts',
          '-', RATE_DIAGNOSTICS, QOS_LATCHED, 'every node', ('recorder_node', 'user'),
          'node health: rates vs nominal, rejected and stale inputs, active faults'),
    Topic('TF', '/tf', 'tf2_msgs/msg/TFMessage', 'm, -',
          'odom -> base_link, base_link_measured; arm_i -> rotor_i', RATE_CONTROL, QOS_STATUS,
          'sim_node, fault_injector_node', ('user', 'recorder_node'),
          'vehicle pose per tick: true state (sim_node: odom -> base_link, with the rotor '
          'joints on position ticks) and measured state (fault_injector_node: odom -> '
          'base_link_measured)'),
    Topic('TF_STATIC', '/tf_static', 'tf2_msgs/msg/TFMessage', 'm, -',
          'base_link -> arm_i, rotor_i -> rotor_i_blade', RATE_ONCE, QOS_LATCHED, 'sim_node',
          ('user', 'recorder_node'), 'fixed joints of the vehicle model (one message)'),
    Topic('ROBOT_DESCRIPTION', 'robot_description', 'std_msgs/msg/String', 'm, kg', 'base_link',
          RATE_ONCE, QOS_LATCHED, 'sim_node', ('user', 'recorder_node'),
          'URDF of the quadrotor from the preset (arms, four rotors on continuous joints)'),
    Topic('JOINT_STATES', 'joint_states', 'sensor_msgs/msg/JointState', 'rad, rad/s', '-',
          RATE_POSITION, QOS_STREAM, 'sim_node', ('user', 'recorder_node'),
          'rotor joints rotor_1_joint..rotor_4_joint: integrated angle, speed of sim/rotor_speed'),
)

BY_NAME: Dict[str, Topic] = {t.name: t for t in TOPICS}
BY_KEY: Dict[str, Topic] = {t.key: t for t in TOPICS}

CLOCK = BY_KEY['CLOCK']
RUN_INFO = BY_KEY['RUN_INFO']
SIM_LOSS_OF_CONTROL = BY_KEY['SIM_LOSS_OF_CONTROL']
RUN_READY = BY_KEY['RUN_READY']
SIM_ODOM = BY_KEY['SIM_ODOM']
SIM_DISTURBANCE_TRUE = BY_KEY['SIM_DISTURBANCE_TRUE']
SIM_ROTOR_SPEED = BY_KEY['SIM_ROTOR_SPEED']
SENSORS_ODOM = BY_KEY['SENSORS_ODOM']
ESTIMATOR_ODOM = BY_KEY['ESTIMATOR_ODOM']
ESTIMATOR_GYRO_BIAS = BY_KEY['ESTIMATOR_GYRO_BIAS']
OBSERVER_DISTURBANCE = BY_KEY['OBSERVER_DISTURBANCE']
OBSERVER_EFFECTIVENESS = BY_KEY['OBSERVER_EFFECTIVENESS']
FAULT_ISOLATION = BY_KEY['FAULT_ISOLATION']
CONTROL_MODE = BY_KEY['CONTROL_MODE']
CONTROL_REFERENCE = BY_KEY['CONTROL_REFERENCE']
CONTROL_ATTITUDE_SETPOINT = BY_KEY['CONTROL_ATTITUDE_SETPOINT']
CONTROL_THRUST_SETPOINT = BY_KEY['CONTROL_THRUST_SETPOINT']
CONTROL_MOTOR_CMD = BY_KEY['CONTROL_MOTOR_CMD']
SIM_MOTOR_CMD = BY_KEY['SIM_MOTOR_CMD']
DISTURBANCE_WIND = BY_KEY['DISTURBANCE_WIND']
FAULT_COMMAND = BY_KEY['FAULT_COMMAND']
FAULT_ACTIVE = BY_KEY['FAULT_ACTIVE']
FAULT_STATUS = BY_KEY['FAULT_STATUS']
DIAGNOSTICS = BY_KEY['DIAGNOSTICS']
CONTROL_GOAL = BY_KEY['CONTROL_GOAL']
CONTROL_PATH = BY_KEY['CONTROL_PATH']
CONTROL_GOAL_STATUS = BY_KEY['CONTROL_GOAL_STATUS']
TF = BY_KEY['TF']
TF_STATIC = BY_KEY['TF_STATIC']
ROBOT_DESCRIPTION = BY_KEY['ROBOT_DESCRIPTION']
JOINT_STATES = BY_KEY['JOINT_STATES']

# QoS parameters per class: (reliability, history depth, durability).
QOS_TABLE: Dict[str, Tuple[str, int, str]] = {
    QOS_STREAM: ('reliable', 1000, 'volatile'),
    QOS_LATCHED: ('reliable', 100, 'transient_local'),
    QOS_COMMAND: ('reliable', 1000, 'volatile'),
    QOS_CLOCK: ('reliable', 1000, 'volatile'),
    QOS_STATUS: ('reliable', 1000, 'volatile'),
}


#: Fast DDS XML profile of the graph's processes: every participant's default unicast
#: locator is UDPv4 on 127.0.0.1, so user data goes over UDP loopback, never shared memory;
#: every data writer suppresses NACKs for NACK_SUPPRESSION_NS after a send (one wake-up
#: of the writer's event thread per suppression period instead of one per message sent)
FASTDDS_PROFILE_XML = """<?xml version="1.0" encoding="UTF-8"?>
<!-- aftdo_ros: user data over UDP loopback, not shared memory (aftdo_ros.topics) -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="aftdo_udp_loopback" is_default_profile="true">
      <rtps>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
    <data_writer profile_name="aftdo_writer" is_default_profile="true">
      <times>
        <nackSupressionDuration>
          <sec>0</sec>
          <nanosec>20000000</nanosec>
        </nackSupressionDuration>
      </times>
    </data_writer>
  </profiles>
</dds>
"""
#: the writers' NACK suppression (``nackSupressionDuration`` of FASTDDS_PROFILE_XML), ns
NACK_SUPPRESSION_NS = 20_000_000
#: the environment variable by which Fast DDS (2.x) loads its default XML profiles
FASTDDS_PROFILE_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'


def fastdds_profile_file(folder: Optional[str] = None) -> str:
    """Return the path of a file holding :data:`FASTDDS_PROFILE_XML`, written if missing.

    The file is named by a hash of its content in ``folder`` (default: the
    temporary folder), so every run of one version shares it and a changed
    profile gets a new file; it is written atomically (a reader never sees half).
    """
    digest = hashlib.sha256(FASTDDS_PROFILE_XML.encode()).hexdigest()[:16]
    path = os.path.join(folder or tempfile.gettempdir(), f'aftdo_fastdds_{digest}.xml')
    try:
        with open(path) as fh:
            if fh.read() == FASTDDS_PROFILE_XML:
                return path
    except OSError:
        pass
    fd, tmp = tempfile.mkstemp(prefix='aftdo_fastdds_', suffix='.xml', dir=os.path.dirname(path))
    with os.fdopen(fd, 'w') as fh:
        fh.write(FASTDDS_PROFILE_XML)
    try:
        os.replace(tmp, path)
    except OSError:     # another user's file of that name: this process's own copy
        return tmp
    return path


def get(name: str) -> Topic:
    """Return the :class:`Topic` called ``name`` (``KeyError`` naming it otherwise)."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise KeyError(f'unknown topic {name!r}; known: {", ".join(BY_NAME)}') from None


def names() -> List[str]:
    """Return every topic name, in table order."""
    return [t.name for t in TOPICS]


def recorded() -> Iterator[Topic]:
    """Yield the topics a run records (all of them)."""
    return iter(TOPICS)


#: The node of the shared estimator (it runs only in a graph with ``estimator: shared``).
ESTIMATOR_NODE = 'estimator_node'
#: The nodes that read the run's measurement topic (:func:`measurement_topic`).
MEASUREMENT_READERS = ('observer_node', 'position_node', 'attitude_node')


def measurement_topic(estimator: str = 'none') -> Topic:
    """Return the topic the observer and the controllers read: ``estimator/odom`` for a
    run with the ``shared`` estimator, else ``sensors/odom`` (the raw measurement)."""
    return ESTIMATOR_ODOM if estimator == 'shared' else SENSORS_ODOM


def graph_subscribers(topic: Topic, absent: Tuple[str, ...] = (),
                      estimator: str = 'none') -> int:
    """Return how many graph nodes subscribe to ``topic`` (its ``*_node`` sinks, no recorder).

    ``estimator``: the run's estimator; of ``sensors/odom`` and ``estimator/odom``
    only :func:`measurement_topic` has the :data:`MEASUREMENT_READERS` as
    subscribers. The readiness handshake expects this many matched subscriptions
    on a publisher of ``topic``, plus one for the recorder when the run records and
    one per extra subscriber (``extra_subscribers`` parameter). ``absent``:
    graph nodes the run leaves out (:mod:`aftdo_ros.outside`), not counted.
    """
    unused = (topic in (SENSORS_ODOM, ESTIMATOR_ODOM)
              and topic.name != measurement_topic(estimator).name)
    return sum(1 for s in topic.sinks if s.endswith('_node') and s != 'recorder_node'
               and not (unused and s in MEASUREMENT_READERS)
               and (estimator == 'shared' or s != ESTIMATOR_NODE) and s not in absent)


def ready_markers(estimator: str = 'none') -> int:
    """Return how many ``run/ready`` markers ``sim_node`` waits for: the nodes of
    ``RUN_READY.sinks`` that run with ``estimator`` (``estimator_node`` only with
    ``shared``)."""
    return sum(1 for s in RUN_READY.sinks if estimator == 'shared' or s != ESTIMATOR_NODE)


def nominal_rate_hz(topic: Topic, control_rate_hz: float = 250.0,
                    position_rate_hz: float = 50.0) -> Optional[float]:
    """Return the nominal publish rate of ``topic`` in Hz, or None for event topics.

    Parameters
    ----------
    topic : Topic
    control_rate_hz, position_rate_hz : float
        The scenario's control and position rates, Hz.
    """
    if topic.rate == RATE_CONTROL:
        return float(control_rate_hz)
    if topic.rate == RATE_POSITION:
        return float(position_rate_hz)
    if topic.rate == RATE_ODOMETRY:
        return 2.0 * float(control_rate_hz)
    if topic.rate == RATE_DIAGNOSTICS:
        return DIAGNOSTICS_HZ
    return None


def live() -> Iterator[Topic]:
    """Yield the topics published on the graph (those not marked bag-only)."""
    return (t for t in TOPICS if t.live)


def qos_profile(topic: Topic, reliability: Optional[str] = None):
    """Return the ``rclpy.qos.QoSProfile`` publishers and subscribers of ``topic`` use.

    Parameters
    ----------
    topic : Topic
    reliability : {'reliable', 'best_effort'}, optional
        Override of the table's reliability (a consumer's ``sensor_qos``).
    """
    # rclpy: the table is read without it
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                           ReliabilityPolicy)
    table_reliability, depth, durability = QOS_TABLE[topic.qos]
    if reliability is None:
        reliability = table_reliability
    elif reliability not in SENSOR_QOS:
        raise ValueError(f'reliability: {reliability!r} is not one of {", ".join(SENSOR_QOS)}')
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=(ReliabilityPolicy.RELIABLE if reliability == 'reliable'
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE))


def message_class(topic: Topic):
    """Return the Python message class of ``topic`` (imports the ROS message package)."""
    pkg, _msg, cls = topic.type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), cls)


def _qos_text(topic: Topic) -> str:
    reliability, depth, durability = QOS_TABLE[topic.qos]
    rel = 'reliable' if reliability == 'reliable' else 'best effort'
    dur = 'transient local' if durability == 'transient_local' else 'volatile'
    return f'{rel}, keep last {depth}, {dur}'


def _rate_text(topic: Topic) -> str:
    return {RATE_CONTROL: 'control (250 Hz)', RATE_POSITION: 'position (50 Hz)',
            RATE_EVENT: 'on event', RATE_ONCE: 'once',
            RATE_ODOMETRY: 'per odometry (500 Hz)',
            RATE_DIAGNOSTICS: f'{DIAGNOSTICS_HZ:g} Hz per node',
            RATE_NEVER: 'never (marker)'}[topic.rate]


def markdown_table() -> str:
    """Return the topic table as GitHub Markdown (the README/docs copy is generated from it).

    Returns
    -------
    str
        Header, separator and one row per topic, each line ending in a newline.
    """
    header = ('| topic | type | unit | frame | rate | QoS | from -> to | content |\n'
              '| --- | --- | --- | --- | --- | --- | --- | --- |\n')
    rows = []
    for t in TOPICS:
        rows.append(
            f'| `{t.name}` | {t.type_name} | {t.unit} | {t.frame} | {_rate_text(t)} | '
            f'{_qos_text(t)} | {t.source} -> {", ".join(t.sinks)} | {t.content} |\n')
    return header + ''.join(rows)


TABLE_BEGIN = '<!-- topics.markdown_table() begin -->\n'
TABLE_END = '<!-- topics.markdown_table() end -->\n'


def update_markdown(text: str) -> str:
    """Return ``text`` with the table between the two markers regenerated.

    ``python -c "from aftdo_ros import topics; topics.update_file('docs/nodes.md')"``
    refreshes the documentation after a change of the table.
    """
    i = text.index(TABLE_BEGIN) + len(TABLE_BEGIN)
    j = text.index(TABLE_END, i)
    return text[:i] + markdown_table() + text[j:]


def update_file(path: str) -> None:
    """Regenerate the topic table inside the Markdown file ``path``."""
    with open(path) as fh:
        text = fh.read()
    with open(path, 'w') as fh:
        fh.write(update_markdown(text))
