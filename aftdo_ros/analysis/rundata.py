"""One run's recorded signals, aligned on the control ticks, and the bag loader.

``RunData`` is what every metric and figure works on. It is built either from a
bag (:func:`load_run`, reading the MCAP file(s) with ``mcap`` + ``mcap_ros2``
only, no rclpy) or directly from the offline simulator's tick records
(:meth:`RunData.from_records`), so ``aftdo sim --json`` and ``aftdo analyze`` on
the bag of the same run compute the same numbers.

Alignment (bags): the tick grid is the header stamps of ``sim/odom`` (one per
control tick, ``t_k``). Every other topic is sampled on that grid by zero-order
hold on its header stamps: tick ``k`` takes the last message stamped
``<= t_k`` (exact stamp match in lockstep runs; the latest earlier sample in
real-time runs or for the 50 Hz ``control/reference``). Ticks before a topic's
first message take its first message (back-fill), except ``d_hat`` which stays
NaN there (no estimate yet). The grid runs to the plant's last state: ticks
stamped after the last message of a plant topic (:data:`PLANT_TOPICS`; a
recording cut inside a tick) are dropped, but when a controller-side per-tick
topic ends earlier (more than :data:`INPUT_END_TICKS` ticks: the node that
produces it died) the ticks after it stay,
with that topic held at its last value, so a crash that follows a dead node
is in the run; ``info['_inputs_ended']`` gives ``{topic: last stamp, s}`` of
each such topic. The plant's loss-of-control event (``sim/loss_of_control``)
is ``info['_loss_of_control_event']``.

Times: ``t`` is sim time from 0. Real-time graph bags stamp on the ROS clock
(``run/info`` ``stamp_epoch_ns`` + ``t_k``); the epoch is subtracted.

Conventions: SI units, world frame ENU (z up), ZYX Euler angles
``[roll, pitch, yaw]`` in rad, quaternions ``[x, y, z, w]``, times in s.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np

from aftdo_ros import topics as tp
from aftdo_ros.core.rotation import quat_to_euler, quat_to_rot, quat_unit
from aftdo_ros.core.run import RunData
from aftdo_ros.recording.bag import bag_files

__all__ = ['BagContentError', 'load_run', 'REQUIRED_TOPICS', 'OPTIONAL_TOPICS']


def _names(*keys: str) -> tuple:
    """Relative names of the topics ``topics.<KEY>`` (the one table of names)."""
    return tuple(getattr(tp, k).name for k in keys)


#: Topics (relative names) without which a bag cannot be analysed.
REQUIRED_TOPICS = _names('SIM_ODOM', 'SIM_DISTURBANCE_TRUE', 'SIM_ROTOR_SPEED', 'SENSORS_ODOM',
                         'CONTROL_REFERENCE', 'CONTROL_MOTOR_CMD')
#: Required topics published on every control tick (the end of a cut bag is trimmed to them).
PER_TICK_TOPICS = _names('SIM_ODOM', 'SIM_DISTURBANCE_TRUE', 'SIM_ROTOR_SPEED', 'SENSORS_ODOM',
                         'CONTROL_MOTOR_CMD')
#: Per-tick topics of the plant itself: the tick grid ends at their last common tick.
PLANT_TOPICS = _names('SIM_ODOM', 'SIM_DISTURBANCE_TRUE', 'SIM_ROTOR_SPEED')
#: JSON String topics without a header: their time is the log time.
UNSTAMPED_TOPICS = _names('FAULT_ACTIVE', 'RUN_INFO', 'SIM_LOSS_OF_CONTROL', 'FAULT_ISOLATION',
                          'CONTROL_MODE')
#: A controller-side per-tick topic that ends more than this many ticks before the
#: plant's last state counts as ended (``info['_inputs_ended']``).
INPUT_END_TICKS = 10
#: Topics that may be absent (no estimator, older bags, no faults published).
OPTIONAL_TOPICS = _names('OBSERVER_DISTURBANCE', 'CONTROL_ATTITUDE_SETPOINT',
                         'CONTROL_THRUST_SETPOINT', 'SIM_MOTOR_CMD', 'DISTURBANCE_WIND',
                         'FAULT_ACTIVE', 'RUN_INFO', 'SIM_LOSS_OF_CONTROL',
                         'OBSERVER_EFFECTIVENESS', 'FAULT_ISOLATION', 'CONTROL_MODE')


class BagContentError(ValueError):
    """A bag cannot be analysed: a required topic is missing, or it holds no ticks."""


# ---------------------------------------------------------------------------
# Bag reading

def _stamp(msg: Any) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def _match(topic: str, wanted: str, namespace: Optional[str]) -> bool:
    name = topic.lstrip('/')
    if namespace is not None:
        ns = namespace.strip('/')
        return name == (f'{ns}/{wanted}' if ns else wanted)
    return name == wanted or name.endswith('/' + wanted)


def _read_messages(files: list, namespace: Optional[str]) -> tuple:
    """Decode every wanted topic of the bag: {wanted: [(stamp_ns or log_ns, msg)]}.

    Each file is read with the indexed reader; a file whose summary is damaged
    (a crash) is read again from the start with the streaming reader, keeping
    every message before the damage.
    """

    wanted = REQUIRED_TOPICS + OPTIONAL_TOPICS
    out = {w: [] for w in wanted}
    seen_topics = set()
    truncated = []

    def collect(reader, sink):
        # Decode only the wanted topics (graph bags also hold /clock, fault/status...).
        # One factory per file: it caches decoders by schema id, which is per file.
        factory = DecoderFactory()
        decoders = {}   # channel id -> (wanted name, decoder) or None
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            entry = decoders.get(channel.id, False)
            if entry is False:
                seen_topics.add(channel.topic)
                name = next((w for w in wanted if _match(channel.topic, w, namespace)), None)
                entry = None
                if name is not None:
                    dec = factory.decoder_for(channel.message_encoding, schema)
                    if dec is None:
                        raise BagContentError(
                            f'{channel.topic}: no decoder for message encoding '
                            f'{channel.message_encoding!r} / schema '
                            f'{getattr(schema, "name", None)!r}')
                    entry = (name, dec)
                decoders[channel.id] = entry
            if entry is None:
                continue
            name, dec = entry
            msg = dec(message.data)
            sink[name].append((message.log_time if name in UNSTAMPED_TOPICS
                               else _stamp(msg), msg))

    for fp in files:
        part = {w: [] for w in wanted}
        try:
            with open(fp, 'rb') as f:
                collect(make_reader(f), part)
        except Exception as first:  # noqa: BLE001 - damaged summary: stream from the start
            part = {w: [] for w in wanted}
            try:
                with open(fp, 'rb') as f:
                    collect(NonSeekingReader(f, validate_crcs=False), part)
            except Exception as exc:  # noqa: BLE001 - keep what was read before the damage
                truncated.append(f'{fp.name}: {exc}')
            if not any(part.values()):
                raise BagContentError(f'cannot read {fp}: {first}') from first
        for w in wanted:
            out[w].extend(part[w])
    return out, seen_topics, truncated


def _hold(stamps: np.ndarray, values: np.ndarray, grid: np.ndarray,
          backfill: bool = True) -> np.ndarray:
    """Zero-order hold of (stamps, values) on grid (all int ns); see module docstring."""
    order = np.argsort(stamps, kind='stable')
    stamps = stamps[order]
    values = values[order]
    idx = np.searchsorted(stamps, grid, side='right') - 1
    before = idx < 0
    out = values[np.maximum(idx, 0)].astype(float)
    if np.any(before) and not backfill:
        out[before] = np.nan
    return out


def _series(items: list, fn) -> tuple:
    stamps = np.array([s for s, _ in items], dtype=np.int64)
    values = np.array([fn(m) for _, m in items], dtype=float)
    return stamps, values


def _odom_pose(m: Any) -> list:
    p = m.pose.pose.position
    q = m.pose.pose.orientation
    v = m.twist.twist.linear
    w = m.twist.twist.angular
    return [p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z]


def _accel(m: Any) -> list:
    a = m.accel
    return [a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y, a.angular.z]


def _joint(m: Any) -> list:
    vel = list(m.velocity)
    names = list(m.name)
    if len(names) == len(vel) and all(f'motor{i}' in names for i in range(1, 5)):
        return [vel[names.index(f'motor{i}')] for i in range(1, 5)]
    if len(vel) != 4:
        raise BagContentError(f'JointState with {len(vel)} velocities, expected 4 motors')
    return vel


def _pose_ref(m: Any) -> list:
    p = m.pose.position
    q = m.pose.orientation
    return [p.x, p.y, p.z, q.x, q.y, q.z, q.w]


def _quat(m: Any) -> list:
    q = m.quaternion
    return [q.x, q.y, q.z, q.w]


def _json(items: list, topic: str) -> list:
    out = []
    for log_ns, m in items:
        try:
            doc = json.loads(m.data)
        except (TypeError, ValueError) as exc:
            raise BagContentError(f'{topic}: message is not JSON: {exc}') from exc
        if isinstance(doc, dict):
            out.append((log_ns, doc))
    return out


def load_run(bag_path: 'str | Path', namespace: Optional[str] = None) -> RunData:
    """Read a bag and return its signals aligned on the control ticks.

    Parameters
    ----------
    bag_path : str or Path
        A bag folder (``metadata.yaml`` + ``<name>_0.mcap``, or a split bag with
        several files), or a bare ``.mcap`` file, written by ``aftdo sim
        --out``, ``aftdo run`` or recovered with ``aftdo bag recover``. A file
        truncated by a crash is read up to the damage.
    namespace : str, optional
        Vehicle namespace (``'/uav2'``); by default topics are matched by their
        relative name with any namespace (the bag must then hold one vehicle).

    Returns
    -------
    RunData

    Raises
    ------
    FileNotFoundError
        If the bag does not exist.
    BagContentError
        (a ``ValueError``) If a required topic (:data:`REQUIRED_TOPICS`) is
        missing or empty; the message names it.
    """
    files = bag_files(bag_path)
    raw, seen, truncated = _read_messages(files, namespace)
    if namespace is None:
        for w in REQUIRED_TOPICS:
            hits = sorted(tp for tp in seen if _match(tp, w, None))
            if len(hits) > 1:
                raise BagContentError(
                    f'bag {str(bag_path)!r} holds several vehicles ({", ".join(hits)}): '
                    f'choose one with namespace= (--namespace)')
    for topic in REQUIRED_TOPICS:
        if not raw[topic]:
            raise BagContentError(
                f'bag {str(bag_path)!r}: required topic {topic!r} is missing or empty '
                f'(topics present: {", ".join(sorted(seen)) or "none"})')

    st_odom, odom = _series(raw[tp.SIM_ODOM.name], _odom_pose)
    order = np.argsort(st_odom, kind='stable')
    st_odom, odom = st_odom[order], odom[order]
    keep = np.concatenate([[True], np.diff(st_odom) > 0])  # one row per tick stamp
    # A cut recording (crash of the recorder, recovery) may end inside a tick: drop trailing
    # ticks stamped after the last message of a plant topic. Controller-side topics that
    # end earlier (their node died) are held, so the run goes on to the plant's last state.
    last = min(max(s for s, _ in raw[w]) for w in PLANT_TOPICS)
    keep &= st_odom <= last
    if not np.any(keep):
        raise BagContentError(f'bag {str(bag_path)!r}: no control tick has every plant '
                              f'topic ({", ".join(PLANT_TOPICS)})')
    grid, odom = st_odom[keep], odom[keep]
    ended = {}
    tick_ns = (grid[-1] - grid[0]) / max(1, grid.size - 1)
    infos = _json(raw[tp.RUN_INFO.name], tp.RUN_INFO.name)
    # realtime bags: stamps are on the ROS clock (stamp_epoch_ns + t_k); lockstep: t_k
    epoch = int(dict(infos[-1][1]).get('stamp_epoch_ns', 0) or 0) if infos else 0
    for w in PER_TICK_TOPICS:
        end = max(s for s, _ in raw[w])
        if end < grid[-1] - INPUT_END_TICKS * tick_ns:
            ended[w] = (end - epoch) / 1e9
    t = (grid - epoch) / 1e9 if epoch else grid / 1e9

    q_true = quat_unit(odom[:, 3:7])
    vel_world = np.einsum('nij,nj->ni', quat_to_rot(q_true), odom[:, 7:10])

    def hold(topic, fn, backfill=True):
        s, v = _series(raw[topic], fn)
        return _hold(s, v, grid, backfill)

    meas = hold(tp.SENSORS_ODOM.name, _odom_pose)
    ref = hold(tp.CONTROL_REFERENCE.name, _pose_ref)
    d_true = hold(tp.SIM_DISTURBANCE_TRUE.name, _accel)
    d_hat = (hold(tp.OBSERVER_DISTURBANCE.name, _accel, backfill=False)
             if raw[tp.OBSERVER_DISTURBANCE.name] else None)
    motor_cmd = hold(tp.CONTROL_MOTOR_CMD.name, _joint)
    rotor = hold(tp.SIM_ROTOR_SPEED.name, _joint)
    euler_des = (quat_to_euler(hold(tp.CONTROL_ATTITUDE_SETPOINT.name, _quat))
                 if raw[tp.CONTROL_ATTITUDE_SETPOINT.name] else None)
    thrust = (hold(tp.CONTROL_THRUST_SETPOINT.name, lambda m: m.vector.z)
              if raw[tp.CONTROL_THRUST_SETPOINT.name] else None)
    applied = hold(tp.SIM_MOTOR_CMD.name, _joint) if raw[tp.SIM_MOTOR_CMD.name] else None
    wind = (hold(tp.DISTURBANCE_WIND.name, lambda m: [m.vector.x, m.vector.y, m.vector.z])
            if raw[tp.DISTURBANCE_WIND.name] else None)

    # motor loss: effectiveness estimates (JointState position), decisions and switches
    effectiveness = (hold(tp.OBSERVER_EFFECTIVENESS.name, lambda m: list(m.position),
                          backfill=False)
                     if raw[tp.OBSERVER_EFFECTIVENESS.name] else None)
    isolation_events = [doc for _ns, doc in _json(raw[tp.FAULT_ISOLATION.name],
                                                  tp.FAULT_ISOLATION.name)]
    mode_events = [doc for _ns, doc in _json(raw[tp.CONTROL_MODE.name], tp.CONTROL_MODE.name)]
    state = np.column_stack([odom[:, 0:3], vel_world, q_true, odom[:, 10:13], rotor])

    events = []
    for log_ns, doc in _json(raw[tp.FAULT_ACTIVE.name], tp.FAULT_ACTIVE.name):
        doc = dict(doc)
        doc.setdefault('t', log_ns / 1e9)
        events.append(doc)
    info = {}
    if infos:
        info = dict(infos[-1][1])
    if truncated:
        info['_truncated'] = truncated
    if ended:
        info['_inputs_ended'] = ended
    losses = _json(raw[tp.SIM_LOSS_OF_CONTROL.name], tp.SIM_LOSS_OF_CONTROL.name)
    if losses:
        info['_loss_of_control_event'] = dict(losses[0][1])

    return RunData(
        t=t, pos_true=odom[:, 0:3], vel_true=vel_world,
        euler_true=quat_to_euler(odom[:, 3:7]),
        pos_meas=meas[:, 0:3], euler_meas=quat_to_euler(meas[:, 3:7]),
        pos_ref=ref[:, 0:3], d_true=d_true, d_hat=d_hat,
        motor_cmd=motor_cmd, rotor_speed=rotor, fault_events=events, info=info,
        yaw_ref=quat_to_euler(ref[:, 3:7])[:, 2], euler_des=euler_des,
        thrust_sp=thrust, motor_applied=applied, wind=wind, source=str(bag_path),
        state=state, effectiveness=effectiveness, isolation_events=isolation_events,
        mode_events=mode_events)
