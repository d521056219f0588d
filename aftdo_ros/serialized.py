"""Serialized (CDR) messages for the graph's streams: built into templates, read raw.

The ``*_cdr`` builders return the serialized message (``bytes``, what
``rclpy.serialization.serialize_message`` gives for the message the builder
of the same name in :mod:`aftdo_ros.messages` builds: every field bit for
bit, test_graph_speed.py), for ``Publisher.publish`` to send as it is: no
Python message is built and none converted field by field in ``publish``.
Each is a :class:`CdrTemplate`: the message type serialized once with its
constant fields (frame ids, joint names, array lengths), whose stamp and
doubles are written in place at the offsets of the template. Measured side
by side in one process: an Odometry built and published as a message 91 us,
written into its template and published 6 us.

``rclpy.serialization.deserialize_message`` of a nav_msgs/Odometry takes
about ten times as long as building one (250 us against 25 us on an idle
moment: its two double[36] covariances): the graph nodes take odometry raw
(:data:`FAST_READERS`, ``GraphNode.subscribe``) and :func:`odometry_view_from_cdr`
reads the bytes into a view with the message's attributes (:func:`odometry_from_cdr`
builds the message itself).
"""
import array
import math
import struct
import types
from typing import Optional, Sequence

import numpy as np

from aftdo_ros import topics
from aftdo_ros.messages import _check, _odometry_fields
from geometry_msgs.msg import AccelStamped, QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState


class CdrTemplate:
    """A serialized message whose stamp and doubles are rewritten per message.

    Parameters
    ----------
    msg : ROS message
        The message with its constant fields set (frame ids, names, sequence
        lengths); its double fields named by ``fields`` are overwritten here.
    fields : sequence of str
        Dotted paths of the double fields, in the order of :meth:`encode`'s
        values (``'pose.pose.position.x'``; ``'velocity[2]'`` for an array
        element).
    stamp : str, tuple of str or None
        Dotted path of the ``builtin_interfaces/Time`` field (None: none; a
        tuple: several, all set to the one stamp: the transforms of a TFMessage).
    trailing_words : int or None
        When the message ends after ``fields[-1]``: the 4-byte words after it
        (JointState: 1, the empty ``effort`` length); None: the message ends
        with doubles (or its serialized size is a multiple of 8), nothing to cut.
        ``serialize_message`` pads its payload
        to a multiple of 8 bytes, which ``publish`` does not (a JointState is
        128 bytes on the wire, 132 from ``serialize_message``) and strict readers
        (rosbags) refuse: the template ends where the message ends.

    The offsets are found by serializing the message with a distinct
    sentinel in each field, so they follow the serializer's own layout
    (alignment, string lengths).
    """

    def __init__(self, msg, fields: Sequence[str], stamp: Optional[str] = 'header.stamp',
                 trailing_words: Optional[int] = None) -> None:
        sentinels = [float.fromhex(f'0x1.{i + 1:02x}5a3c96e1d7bp+{700 + i}')
                     for i in range(len(fields))]
        for path, v in zip(fields, sentinels):
            _set_path(msg, path, v)
        stamps = () if stamp is None else (stamp,) if isinstance(stamp, str) else tuple(stamp)
        sec, nsec = 0x5A3C96E1, 0x3A1D7B55
        for i, path in enumerate(stamps):
            t = _get_path(msg, path)
            t.sec, t.nanosec = sec + i, nsec
        data = bytes(serialize_message(msg))
        offsets = [_find_once(data, struct.pack('<d', v), path)
                   for path, v in zip(fields, sentinels)]
        self.stamp_offsets = [_find_once(data, struct.pack('<iI', sec + i, nsec), path)
                              for i, path in enumerate(stamps)]
        end = (len(data) if trailing_words is None
               else offsets[-1] + 8 + 4 * trailing_words)
        if end > len(data):
            raise RuntimeError('CdrTemplate: the message ends past its serialized bytes')
        self.template = data[:end]
        # runs of consecutive doubles, each packed by one struct call
        self._runs = []
        i = 0
        while i < len(offsets):
            j = i + 1
            while j < len(offsets) and offsets[j] == offsets[j - 1] + 8:
                j += 1
            self._runs.append((i, j, offsets[i], struct.Struct(f'<{j - i}d')))
            i = j
        self._stamp = struct.Struct('<iI')

    def encode(self, t_ns: Optional[int], values: Sequence[float]) -> bytes:
        """Return the serialized message with stamp ``t_ns`` (ns) and the doubles ``values``."""
        buf = bytearray(self.template)
        if self.stamp_offsets:
            sec_nsec = divmod(int(t_ns), 1_000_000_000)
            for off in self.stamp_offsets:
                self._stamp.pack_into(buf, off, *sec_nsec)
        for i, j, off, st in self._runs:
            st.pack_into(buf, off, *values[i:j])
        return bytes(buf)


def _get_path(msg, path: str):
    for part in path.split('.'):
        if part.endswith(']'):
            name, idx = part[:-1].split('[')
            msg = getattr(msg, name)[int(idx)]
        else:
            msg = getattr(msg, part)
    return msg


def _set_path(msg, path: str, value: float) -> None:
    head, _, last = path.rpartition('.')
    obj = _get_path(msg, head) if head else msg
    if last.endswith(']'):
        name, idx = last[:-1].split('[')
        getattr(obj, name)[int(idx)] = value
    else:
        setattr(obj, last, value)


def _find_once(data: bytes, needle: bytes, what: str) -> int:
    off = data.find(needle)
    if off < 0 or data.find(needle, off + 1) >= 0:
        raise RuntimeError(f'CdrTemplate: field {what} not found once in the serialized message')
    return off


_TEMPLATES: dict = {}


def _template(key: tuple, make) -> CdrTemplate:
    tpl = _TEMPLATES.get(key)
    if tpl is None:
        tpl = _TEMPLATES[key] = make()
    return tpl


_XYZ = ('x', 'y', 'z')
#: the doubles of an Odometry's pose and twist, in message order
_POSE_FIELDS = ([f'pose.pose.position.{a}' for a in _XYZ]
                + [f'pose.pose.orientation.{a}' for a in _XYZ + ('w',)])
_TWIST_FIELDS = ([f'twist.twist.linear.{a}' for a in _XYZ]
                 + [f'twist.twist.angular.{a}' for a in _XYZ])


def _odometry_template(frame_id: str, child_frame_id: str, covariance) -> CdrTemplate:
    msg = Odometry()
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    if covariance is not None:      # constant per publisher: part of the template
        msg.pose.covariance = [float(c) for c in covariance[0]]
        msg.twist.covariance = [float(c) for c in covariance[1]]
    return CdrTemplate(msg, _POSE_FIELDS + _TWIST_FIELDS)


def odometry_cdr(state: Sequence[float], t_ns: int, frame_id: str = topics.FRAME_WORLD,
                 child_frame_id: str = topics.FRAME_BODY, covariance=None) -> bytes:
    """:func:`aftdo_ros.messages.odometry`, serialized (``covariance``: (pose, twist), 36
    values each, constant per publisher: one template per value)."""
    s = np.asarray(state, dtype=np.float64).reshape(-1)
    cov = None if covariance is None else (tuple(map(float, covariance[0])),
                                           tuple(map(float, covariance[1])))
    tpl = _template(('odom', frame_id, child_frame_id, cov),
                    lambda: _odometry_template(frame_id, child_frame_id, cov))
    return tpl.encode(t_ns, _odometry_fields(s))


def _estimate_template(frame_id: str, child_frame_id: str) -> CdrTemplate:
    msg = Odometry()
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    # message order: pose (position, orientation, covariance), twist (linear, angular,
    # covariance): two runs of doubles, each packed by one struct call
    return CdrTemplate(msg, _POSE_FIELDS + [f'pose.covariance[{i}]' for i in range(36)]
                       + _TWIST_FIELDS + [f'twist.covariance[{i}]' for i in range(36)])


def odometry_estimate_cdr(state: Sequence[float], t_ns: int,
                          frame_id: str = topics.FRAME_WORLD,
                          child_frame_id: str = topics.FRAME_BODY, covariance=None) -> bytes:
    """:func:`aftdo_ros.messages.odometry` with a covariance that changes per message (a
    filter's estimate), serialized: the 2 x 36 covariance doubles are fields of the
    template, not constants (``covariance``: (pose, twist), 36 values each, row-major;
    None: zeros). :func:`odometry_cdr` keeps one template per constant covariance."""
    s = np.asarray(state, dtype=np.float64).reshape(-1)
    f = _odometry_fields(s)
    if covariance is None:
        pose = twist = [0.0] * 36
    else:
        pose = np.asarray(covariance[0], dtype=np.float64).reshape(-1).tolist()
        twist = np.asarray(covariance[1], dtype=np.float64).reshape(-1).tolist()
        if len(pose) != 36 or len(twist) != 36:
            raise ValueError(f'covariance: expected 36 + 36 values, got {len(pose)} + '
                             f'{len(twist)}')
    tpl = _template(('estimate', frame_id, child_frame_id),
                    lambda: _estimate_template(frame_id, child_frame_id))
    return tpl.encode(t_ns, f[:7] + pose + f[7:] + twist)


def _joint_template(frame_id: str, position: bool) -> CdrTemplate:
    msg = JointState()
    msg.header.frame_id = frame_id
    msg.name = list(topics.MOTOR_NAMES)
    msg.velocity = [0.0] * 4
    fields = [f'velocity[{i}]' for i in range(4)]
    if position:
        msg.position = [0.0] * 4
        fields = [f'position[{i}]' for i in range(4)] + fields
    return CdrTemplate(msg, fields, trailing_words=1)     # then the empty effort


def joint_state_cdr(omega: Sequence[float], t_ns: int,
                    frame_id: str = topics.FRAME_BODY) -> bytes:
    """:func:`aftdo_ros.messages.joint_state`, serialized."""
    w = _check(omega, 4, 'rotor speeds')
    tpl = _template(('joint', frame_id), lambda: _joint_template(frame_id, False))
    return tpl.encode(t_ns, w.tolist())


def effectiveness_state_cdr(lam: Sequence[float], t_ns: int,
                            frame_id: str = topics.FRAME_BODY) -> bytes:
    """:func:`aftdo_ros.messages.effectiveness_state`, serialized."""
    vals = _check(lam, 4, 'effectiveness').tolist()
    tpl = _template(('effectiveness', frame_id), lambda: _joint_template(frame_id, True))
    return tpl.encode(t_ns, vals + [math.sqrt(max(v, 0.0)) for v in vals])


def accel_cdr(d: Sequence[float], t_ns: int, frame_id: str = topics.FRAME_WORLD) -> bytes:
    """:func:`aftdo_ros.messages.accel`, serialized."""
    v = _check(d, 6, 'd').tolist()

    def make():
        msg = AccelStamped()
        msg.header.frame_id = frame_id
        return CdrTemplate(msg, [f'accel.linear.{a}' for a in _XYZ]
                           + [f'accel.angular.{a}' for a in _XYZ])
    return _template(('accel', frame_id), make).encode(t_ns, v)


def vector3_cdr(v: Sequence[float], t_ns: int, frame_id: str) -> bytes:
    """:func:`aftdo_ros.messages.vector3`, serialized."""
    vals = _check(v, 3, 'vector').tolist()

    def make():
        msg = Vector3Stamped()
        msg.header.frame_id = frame_id
        return CdrTemplate(msg, [f'vector.{a}' for a in _XYZ])
    return _template(('vector3', frame_id), make).encode(t_ns, vals)


def thrust_cdr(f: float, t_ns: int) -> bytes:
    """:func:`aftdo_ros.messages.thrust`, serialized."""
    return vector3_cdr([0.0, 0.0, float(f)], t_ns, topics.FRAME_BODY)


def wind_cdr(w: Sequence[float], t_ns: int) -> bytes:
    """:func:`aftdo_ros.messages.wind`, serialized."""
    return vector3_cdr(w, t_ns, topics.FRAME_WORLD)


def quaternion_cdr(q: Sequence[float], t_ns: int, frame_id: str = topics.FRAME_WORLD) -> bytes:
    """:func:`aftdo_ros.messages.quaternion`, serialized."""
    vals = _check(q, 4, 'q_d').tolist()

    def make():
        msg = QuaternionStamped()
        msg.header.frame_id = frame_id
        return CdrTemplate(msg, [f'quaternion.{a}' for a in _XYZ + ('w',)])
    return _template(('quaternion', frame_id), make).encode(t_ns, vals)


def clock_cdr(t_ns: int) -> bytes:
    """:func:`aftdo_ros.messages.clock`, serialized."""
    return _template(('clock',), lambda: CdrTemplate(Clock(), [], stamp='clock')).encode(
        t_ns, [])


# ------------------------------------------------------------ fast readers

_POSE_DOUBLES = struct.Struct('<43d')    # position 3, orientation 4, covariance 36
_TWIST_DOUBLES = struct.Struct('<42d')   # linear 3, angular 3, covariance 36
_STAMP = struct.Struct('<iI')             # builtin_interfaces/Time: sec, nanosec
_View = types.SimpleNamespace             # a read-only view's nodes (odometry_view_from_cdr)


def _cdr_string(data: bytes, off: int) -> tuple:
    """Return ``(text, offset after it)`` of the CDR string at payload offset ``off``."""
    off = (off + 3) & ~3
    (n,) = struct.unpack_from('<I', data, 4 + off)
    start = 4 + off + 4
    return data[start:start + n - 1].decode('utf-8'), off + 4 + n


def odometry_from_cdr(data: bytes) -> Odometry:
    """Return the ``nav_msgs/Odometry`` of serialized (CDR) bytes.

    Every field as ``deserialize_message`` gives it, bit for bit
    (test_graph_speed.py). Bytes that are not little-endian plain CDR
    (encapsulation other than ``00 01``) go to ``deserialize_message``.
    """
    data = bytes(data)
    if data[:2] != b'\x00\x01':
        return deserialize_message(data, Odometry)
    msg = Odometry()
    stamp = msg.header.stamp
    stamp.sec, stamp.nanosec = struct.unpack_from('<iI', data, 4)
    msg.header.frame_id, off = _cdr_string(data, 8)
    msg.child_frame_id, off = _cdr_string(data, off)
    off = 4 + ((off + 7) & ~7)
    p = _POSE_DOUBLES.unpack_from(data, off)
    t = _TWIST_DOUBLES.unpack_from(data, off + _POSE_DOUBLES.size)
    pose, twist = msg.pose.pose, msg.twist.twist
    pos, ori, lin, ang = pose.position, pose.orientation, twist.linear, twist.angular
    pos.x, pos.y, pos.z = p[0], p[1], p[2]
    ori.x, ori.y, ori.z, ori.w = p[3], p[4], p[5], p[6]
    msg.pose.covariance = np.array(p[7:])
    lin.x, lin.y, lin.z = t[0], t[1], t[2]
    ang.x, ang.y, ang.z = t[3], t[4], t[5]
    msg.twist.covariance = np.array(t[6:])
    return msg


def odometry_view_from_cdr(data: bytes):
    """Return a read-only view of serialized (CDR) ``nav_msgs/Odometry`` bytes.

    The view has the message's attributes (``header.stamp.sec``,
    ``header.stamp.nanosec``, ``header.frame_id``, ``child_frame_id``,
    ``pose.pose.position.x`` ..., ``pose.covariance``, ``twist.twist.linear``
    ..., ``twist.covariance`` (36,) ndarray), each equal to the field of
    ``deserialize_message`` bit for bit (test_graph_speed.py), in plain
    namespaces instead of message objects: no message constructor and no
    type-checking field setter runs (:func:`odometry_from_cdr` builds the
    message, several times slower). What a graph node reads of an odometry
    (:func:`aftdo_ros.messages.state_from_odometry`, ``from_time`` of its
    stamp) reads the view the same way. Bytes that are not little-endian
    plain CDR go to ``deserialize_message`` (a message).
    """
    data = bytes(data)
    if data[:2] != b'\x00\x01':
        return deserialize_message(data, Odometry)
    sec, nanosec = _STAMP.unpack_from(data, 4)
    frame_id, off = _cdr_string(data, 8)
    child_frame_id, off = _cdr_string(data, off)
    off = 4 + ((off + 7) & ~7)
    p = _POSE_DOUBLES.unpack_from(data, off)
    t = _TWIST_DOUBLES.unpack_from(data, off + _POSE_DOUBLES.size)
    header = _View(stamp=_View(sec=sec, nanosec=nanosec), frame_id=frame_id)
    pose = _View(pose=_View(position=_View(x=p[0], y=p[1], z=p[2]),
                            orientation=_View(x=p[3], y=p[4], z=p[5], w=p[6])),
                 covariance=np.array(p[7:]))
    twist = _View(twist=_View(linear=_View(x=t[0], y=t[1], z=t[2]),
                              angular=_View(x=t[3], y=t[4], z=t[5])),
                  covariance=np.array(t[6:]))
    return _View(header=header, child_frame_id=child_frame_id, pose=pose, twist=twist)


def _header_view(data: bytes) -> tuple:
    """Return ``(std_msgs/Header view, payload offset after it)`` of CDR ``data``."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    frame_id, off = _cdr_string(data, 8)
    return _View(stamp=_View(sec=sec, nanosec=nanosec), frame_id=frame_id), off


def _doubles(data: bytes, off: int, n: int) -> tuple:
    """Return ``(n doubles, payload offset after them)`` from payload offset ``off``
    (aligned to 8 first; a message ends with at least the doubles it declares)."""
    off = (off + 7) & ~7
    return struct.unpack_from(f'<{n}d', data, 4 + off), off + 8 * n


def _double_sequence(data: bytes, off: int) -> tuple:
    """Return ``(array('d'), payload offset after it)`` of the CDR sequence<double> at ``off``.

    An empty sequence is its length alone (no alignment of its first element).
    """
    off = (off + 3) & ~3
    (n,) = struct.unpack_from('<I', data, 4 + off)
    off += 4
    if n == 0:
        return array.array('d'), off
    vals, off = _doubles(data, off, n)
    return array.array('d', vals), off


def joint_state_view_from_cdr(data: bytes):
    """Return a read-only view of serialized (CDR) ``sensor_msgs/JointState`` bytes.

    Attributes as the message's (``header.stamp``, ``header.frame_id``,
    ``name`` list of str, ``position``, ``velocity``, ``effort`` as
    ``array('d')``), each equal to ``deserialize_message``'s field bit for bit
    (test_graph_speed.py); see :func:`odometry_view_from_cdr`. Bytes that are
    not little-endian plain CDR go to ``deserialize_message`` (a message).
    """
    data = bytes(data)
    if data[:2] != b'\x00\x01':
        return deserialize_message(data, JointState)
    header, off = _header_view(data)
    off = (off + 3) & ~3
    (n,) = struct.unpack_from('<I', data, 4 + off)
    off += 4
    names = []
    for _i in range(n):
        name, off = _cdr_string(data, off)
        names.append(name)
    position, off = _double_sequence(data, off)
    velocity, off = _double_sequence(data, off)
    effort, off = _double_sequence(data, off)
    return _View(header=header, name=names, position=position, velocity=velocity,
                 effort=effort)


def accel_view_from_cdr(data: bytes):
    """Return a read-only view of serialized (CDR) ``geometry_msgs/AccelStamped`` bytes.

    ``header`` and ``accel.linear``/``accel.angular`` (``x``, ``y``, ``z``), as
    :func:`joint_state_view_from_cdr`.
    """
    data = bytes(data)
    if data[:2] != b'\x00\x01':
        return deserialize_message(data, AccelStamped)
    header, off = _header_view(data)
    a, _off = _doubles(data, off, 6)
    return _View(header=header, accel=_View(linear=_View(x=a[0], y=a[1], z=a[2]),
                                            angular=_View(x=a[3], y=a[4], z=a[5])))


def vector3_view_from_cdr(data: bytes):
    """Return a read-only view of serialized (CDR) ``geometry_msgs/Vector3Stamped`` bytes.

    ``header`` and ``vector`` (``x``, ``y``, ``z``), as :func:`joint_state_view_from_cdr`.
    """
    data = bytes(data)
    if data[:2] != b'\x00\x01':
        return deserialize_message(data, Vector3Stamped)
    header, off = _header_view(data)
    v, _off = _doubles(data, off, 3)
    return _View(header=header, vector=_View(x=v[0], y=v[1], z=v[2]))


#: message type name -> name of the function here that reads its serialized bytes
#: (the graph nodes take these subscriptions raw: ``GraphNode.subscribe``)
FAST_READERS = {'nav_msgs/msg/Odometry': 'odometry_view_from_cdr',
                'sensor_msgs/msg/JointState': 'joint_state_view_from_cdr',
                'geometry_msgs/msg/AccelStamped': 'accel_view_from_cdr',
                'geometry_msgs/msg/Vector3Stamped': 'vector3_view_from_cdr'}
