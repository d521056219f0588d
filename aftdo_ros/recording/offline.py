"""The one offline bag writer: runs as bags with the graph's topics, types and stamps.

:class:`OfflineBagRecorder` is the ``sink`` of the offline simulator
(``core.simulator``), and :func:`write_bag` feeds it a :class:`RunData`'s
ticks (``RunData.records()``: a run loaded from a bag, or built in Python for
tests and exports). It receives one ``TickRecord`` per control tick, converts
each field with :mod:`aftdo_ros.messages`, serializes it to CDR with
``rclpy.serialization.serialize_message`` and writes it through
``recording.bag.BagWriter`` with the offered QoS of :mod:`aftdo_ros.topics`.
Log time = publish time = stamp = ``t_k`` (ns). Topic names are resolved in
``namespace`` (default ``/``: ``/sim/odom``), as the recorder node sees them.

Topic per field (docs/internals.md): ``state`` -> ``sim/odom`` +
``sim/rotor_speed``; ``d_true`` -> ``sim/disturbance_true``; ``y`` ->
``sensors/odom``; ``d_hat`` -> ``observer/disturbance`` (absent when None);
``pos_ref``/``yaw_ref``, ``q_d``, ``thrust_sp`` -> ``control/reference``,
``control/attitude_setpoint``, ``control/thrust_setpoint`` (position ticks
only); ``motor_cmd`` -> ``control/motor_cmd``; ``motor_applied`` ->
``sim/motor_cmd``; ``wind`` -> ``disturbance/wind``; ``fault_active`` ->
``fault/active`` (ticks where it changed); ``info`` -> ``run/info`` once.
Like the recorder node, it also writes ``/tf`` (:mod:`aftdo_ros.recording.tf`)
after each odometry message: ``odom -> base_link`` from ``state``, ``odom ->
base_link_measured`` from ``y`` (frames prefixed with the namespace).
"""
import math
from pathlib import Path
import shutil
from typing import Iterable, Optional

from aftdo_ros import messages as m
from aftdo_ros import topics
from aftdo_ros.core.run import RunData
from aftdo_ros.recording import qos as qosmod
from aftdo_ros.recording import tf as tfmod
from aftdo_ros.recording.bag import BagWriter, DEFAULT_CHUNK_SIZE, DEFAULT_COMPRESSION, bag_files
from aftdo_ros.recording.cdr import serialize as serialize_message  # exact-length CDR

# Topics an offline run writes (no /clock, no fault/command, no fault/status).
OFFLINE_TOPICS = (topics.RUN_INFO, topics.SIM_ODOM, topics.SIM_DISTURBANCE_TRUE,
                  topics.SIM_ROTOR_SPEED, topics.SENSORS_ODOM, topics.OBSERVER_DISTURBANCE,
                  topics.CONTROL_REFERENCE, topics.CONTROL_ATTITUDE_SETPOINT,
                  topics.CONTROL_THRUST_SETPOINT, topics.CONTROL_MOTOR_CMD,
                  topics.SIM_MOTOR_CMD, topics.DISTURBANCE_WIND, topics.FAULT_ACTIVE,
                  topics.OBSERVER_EFFECTIVENESS, topics.FAULT_ISOLATION, topics.CONTROL_MODE,
                  topics.SIM_LOSS_OF_CONTROL)


def resolve_name(name: str, namespace: str = '/') -> str:
    """Return the fully qualified name of a (relative) topic in ``namespace``."""
    if name.startswith('/'):
        return name
    ns = '/' + namespace.strip('/')
    return (ns.rstrip('/') + '/' + name) if ns != '/' else '/' + name


def offered_qos_yaml(topic: topics.Topic) -> str:
    """Return the rosbag2 ``offered_qos_profiles`` YAML of the graph's publisher of ``topic``."""
    return qosmod.profiles_to_yaml([topics.qos_profile(topic)])


class OfflineBagRecorder:
    """Sink of the offline simulator that writes the graph's topics to a bag folder.

    Parameters
    ----------
    folder : str or os.PathLike
        Bag folder to create (must not already hold a bag).
    info : dict
        The ``run/info`` JSON (scenario, preset, controller, observer, seed, rates...),
        written once at the first tick's time.
    namespace : str
        Namespace the topic names are resolved in.
    compression : str
        Chunk compression passed to ``BagWriter``.
    chunk_size : int
        Uncompressed chunk size, bytes (a chunk is closed at the end of a tick).
    omit_topics : iterable of str
        Relative topic names not to write (tests of missing-topic errors).
    topic_ticks : dict, optional
        ``{relative topic: n}``: write that topic on ticks ``k < n`` only (a
        node that died at tick n).
    """

    def __init__(self, folder, info: Optional[dict] = None, namespace: str = '/',
                 compression: str = DEFAULT_COMPRESSION,
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 omit_topics: Iterable[str] = (), topic_ticks: Optional[dict] = None) -> None:
        # chunks hold whole ticks: a crash loses whole ticks only (BagWriter.group_chunks)
        self._bag = BagWriter(folder, compression=compression, flush_period=None,
                              group_chunks=True, chunk_size=chunk_size)
        self._omit = set(omit_topics)
        self._until = dict(topic_ticks or {})
        self._info = dict(info or {})
        self._names = {}
        for t in OFFLINE_TOPICS:
            full = resolve_name(t.name, namespace)
            self._names[t.name] = full
            self._bag.add_topic(full, t.type_name, offered_qos_yaml(t))
        self._bag.add_topic(tfmod.TF_TOPIC, tfmod.TF_TYPE, tfmod.tf_qos_yaml())
        self._tf_frames = {t.name: tfmod.split_odometry_topic(self._names[t.name])
                           for t in (topics.SIM_ODOM, topics.SENSORS_ODOM)}
        self._info_written = False
        # sensors/odom carries the covariance of the run's sensor noise (as the injector's)
        self._meas_cov = m.odometry_covariance(self._info.get('noise'))
        self.ticks = 0

    @property
    def folder(self) -> str:
        """The bag folder."""
        return self._bag.folder

    def _write(self, topic: topics.Topic, msg, t_ns: int) -> None:
        if topic.name in self._omit or self.ticks >= self._until.get(topic.name, math.inf):
            return
        self._bag.write(self._names[topic.name], serialize_message(msg), t_ns, t_ns)

    def write_json(self, topic: topics.Topic, doc: dict, t: float) -> None:
        """Write one JSON ``String`` message (e.g. ``sim/loss_of_control``) at ``t`` (s)."""
        self._write(topic, m.json_string(doc), m.stamp_ns(t))

    def split(self) -> None:
        """Start the next ``.mcap`` file of the bag (at a tick boundary)."""
        self._bag.split()

    def _write_tf(self, topic: topics.Topic, x, t_ns: int) -> None:
        prefix, child = self._tf_frames[topic.name]
        self._bag.write(tfmod.TF_TOPIC, tfmod.tf_from_pose(t_ns, prefix, child, x[0:3], x[6:10]),
                        t_ns, t_ns)

    def tick(self, rec) -> None:
        """Write the messages of one ``TickRecord`` (stamp ``rec.t``)."""
        t_ns = m.stamp_ns(rec.t)
        if not self._info_written:
            self._write(topics.RUN_INFO, m.json_string(self._info), t_ns)
            self._info_written = True
        self._write(topics.SIM_ODOM, m.odometry(rec.state, t_ns), t_ns)
        self._write_tf(topics.SIM_ODOM, rec.state, t_ns)
        self._write(topics.SIM_ROTOR_SPEED, m.joint_state(rec.state[13:17], t_ns), t_ns)
        self._write(topics.SIM_DISTURBANCE_TRUE, m.accel(rec.d_true, t_ns), t_ns)
        if rec.fault_active is not None:
            self._write(topics.FAULT_ACTIVE, m.json_string(rec.fault_active), t_ns)
        self._write(topics.SENSORS_ODOM, m.odometry(rec.y, t_ns, covariance=self._meas_cov),
                    t_ns)
        self._write_tf(topics.SENSORS_ODOM, rec.y, t_ns)
        if rec.d_hat is not None:
            if getattr(rec, 'isolation', None) is not None:
                self._write(topics.FAULT_ISOLATION, m.json_string(rec.isolation), t_ns)
            if getattr(rec, 'effectiveness', None) is not None:
                self._write(topics.OBSERVER_EFFECTIVENESS,
                            m.effectiveness_state(rec.effectiveness, t_ns), t_ns)
            self._write(topics.OBSERVER_DISTURBANCE, m.accel(rec.d_hat, t_ns), t_ns)
        if getattr(rec, 'mode_event', None) is not None:
            self._write(topics.CONTROL_MODE, m.json_string(rec.mode_event), t_ns)
        if rec.position_tick:
            self._write(topics.CONTROL_REFERENCE, m.reference(rec.pos_ref, rec.yaw_ref, t_ns),
                        t_ns)
            if rec.q_d is not None:
                self._write(topics.CONTROL_ATTITUDE_SETPOINT, m.quaternion(rec.q_d, t_ns), t_ns)
            if rec.thrust_sp is not None:
                self._write(topics.CONTROL_THRUST_SETPOINT, m.thrust(rec.thrust_sp, t_ns), t_ns)
        self._write(topics.CONTROL_MOTOR_CMD, m.joint_state(rec.motor_cmd, t_ns), t_ns)
        if rec.motor_applied is not None:
            self._write(topics.SIM_MOTOR_CMD, m.joint_state(rec.motor_applied, t_ns), t_ns)
        if rec.wind is not None:   # last message of a tick (chunks end on it)
            self._write(topics.DISTURBANCE_WIND, m.wind(rec.wind, t_ns), t_ns)
        self._bag.end_group()
        self.ticks += 1

    def close(self) -> None:
        """Finish the bag (idempotent)."""
        self._bag.close()

    def __enter__(self) -> 'OfflineBagRecorder':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_bag(path, run: RunData, *, namespace: str = '', position_every: int = 5,
              omit_topics: Iterable[str] = (), split_ticks: Optional[int] = None,
              folder: bool = True, chunk_size: int = DEFAULT_CHUNK_SIZE,
              topic_ticks: Optional[dict] = None,
              loss_of_control: Optional[dict] = None) -> Path:
    """Write ``run`` (its ``records()``) through :class:`OfflineBagRecorder`; return the path.

    Parameters
    ----------
    path : str or Path
        Bag folder to create (``folder=True``) or ``.mcap`` file (``folder=False``).
    run : RunData
        The run (``d_hat`` None: no ``observer/disturbance`` topic).
    namespace : str
        Vehicle namespace of the topics (``'/uav2'``: ``/uav2/sim/odom``).
    position_every : int
        Control ticks per position tick, for a run without ``position_tick``.
    omit_topics, topic_ticks, chunk_size
        As :class:`OfflineBagRecorder`.
    split_ticks : int, optional
        Start a new ``.mcap`` file every this many ticks (folder bags only).
    folder : bool
        Folder bag with metadata.yaml, or one bare ``.mcap`` file.
    loss_of_control : dict, optional
        ``{"time_s": s, "reason": str}``, written on ``sim/loss_of_control`` at
        the first tick at or after ``time_s`` (as sim_node publishes it).
    """
    path = Path(path)
    target = path if folder else path.with_name(path.name + '.bag')
    rec = OfflineBagRecorder(str(target), info=run.info, namespace=namespace or '/',
                             chunk_size=chunk_size, omit_topics=omit_topics,
                             topic_ticks=topic_ticks)
    loss_due = loss_of_control is not None
    with rec:
        for k, tick in enumerate(run.records(position_every=position_every)):
            if folder and split_ticks and k and k % split_ticks == 0:
                rec.split()
            if loss_due and tick.t >= float(loss_of_control['time_s']) - 1e-12:
                rec.write_json(topics.SIM_LOSS_OF_CONTROL, loss_of_control, tick.t)
                loss_due = False
            rec.tick(tick)
    if not folder:
        (mcap,) = bag_files(target)
        shutil.move(str(mcap), str(path))
        shutil.rmtree(target)
    return path
