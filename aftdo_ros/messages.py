"""numpy <-> ROS message conversions for every topic of :mod:`aftdo_ros.topics`.

All arrays are float64. Times: the core uses seconds (float), messages carry
``builtin_interfaces/Time`` (integer nanoseconds). A tick stamp is
``round(t * 1e9)`` ns; the inverse used by the nodes is :func:`tick_time`, which
recovers the control-tick time exactly as the offline simulator computes it.

Frames: pose and linear quantities of world-frame vectors use ``odom`` (ENU);
``nav_msgs/Odometry`` twist is in ``base_link`` (FLU): ``twist.linear`` is
the body-frame velocity ``R^T v`` and ``twist.angular`` the body rate ``w``.
The world velocity round trip ``R (R^T v)`` is exact to a few ulp (1e-15
relative), every other field is copied bit for bit.
"""
import json
import math
import struct
from typing import Optional, Sequence, Tuple

import numpy as np

from aftdo_ros import topics
from aftdo_ros.core import rotation

from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, PoseStamped, QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String


# --------------------------------------------------------------------------- time

def stamp_ns(t: float) -> int:
    """Return the integer nanoseconds of time ``t`` (s), rounded to nearest."""
    return int(round(float(t) * 1e9))


def to_time(t_ns: int) -> Time:
    """Return a ``builtin_interfaces/Time`` for ``t_ns`` nanoseconds (>= 0)."""
    t_ns = int(t_ns)
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def set_stamp(stamp: Time, t_ns: int) -> None:
    """Set a message's ``builtin_interfaces/Time`` field in place to ``t_ns`` nanoseconds.

    What :func:`to_time` gives, without building a Time (the builders below
    fill the header their message already has).
    """
    stamp.sec, stamp.nanosec = divmod(int(t_ns), 1_000_000_000)


def from_time(stamp: Time) -> int:
    """Return the nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def tick_index(t_ns: int, control_period_s: float) -> int:
    """Return the control-tick index k of a stamp (ns): the nearest ``t_ns / Tc``."""
    return int(round(int(t_ns) * 1e-9 / control_period_s))


def tick_stamp(k: int, control_period_s: float) -> int:
    """Return the stamp (ns) of control tick k: ``stamp_ns(k * Tc)`` (as the offline bags)."""
    return stamp_ns(tick_time(k, control_period_s))


def tick_time(k: int, control_period_s: float) -> float:
    """Return ``t_k`` (s) as the plant stage computes it: ``k * Tc``.

    Parameters
    ----------
    k : int
        Control-tick index.
    control_period_s : float
        ``Tc`` in seconds.
    """
    return k * control_period_s


def clock(t_ns: int) -> Clock:
    """Return a ``rosgraph_msgs/Clock`` at ``t_ns``."""
    msg = Clock()
    set_stamp(msg.clock, t_ns)
    return msg


def _check(arr, n: int, what: str) -> np.ndarray:
    a = np.asarray(arr, dtype=np.float64).reshape(-1)
    if a.shape != (n,):
        raise ValueError(f'{what}: expected {n} values, got shape {np.shape(arr)}')
    return a


# ------------------------------------------------------------------------- odom

def odometry(state: Sequence[float], t_ns: int,
             frame_id: str = topics.FRAME_WORLD,
             child_frame_id: str = topics.FRAME_BODY) -> Odometry:
    """Return ``nav_msgs/Odometry`` of a 13-state (``x[:13]`` or ``y``).

    Parameters
    ----------
    state : array_like, shape (>=13,)
        ``[p (3) world m, v (3) world m/s, q (4) body->world xyzw, w (3) body rad/s, ...]``;
        entries past 13 are ignored.
    t_ns : int
        Stamp, ns.
    """
    s = np.asarray(state, dtype=np.float64).reshape(-1)
    if s.shape[0] < 13:
        raise ValueError(f'state: expected at least 13 values, got {s.shape[0]}')
    msg = Odometry()
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    f = _odometry_fields(s)
    pose = msg.pose.pose
    pos = pose.position
    pos.x, pos.y, pos.z = f[0], f[1], f[2]
    ori = pose.orientation
    ori.x, ori.y, ori.z, ori.w = f[3], f[4], f[5], f[6]
    twist = msg.twist.twist
    lin = twist.linear
    lin.x, lin.y, lin.z = f[7], f[8], f[9]
    ang = twist.angular
    ang.x, ang.y, ang.z = f[10], f[11], f[12]
    return msg


def _odometry_fields(s: np.ndarray) -> list:
    """The 13 doubles of an Odometry in message order: position, orientation, body
    velocity ``R^T v``, body rate (Python floats, computed once for both builders)."""
    if s.shape[0] < 13:
        raise ValueError(f'state: expected at least 13 values, got {s.shape[0]}')
    x = s[:13].tolist()
    v_body = (rotation.quat_to_rot(s[6:10]).T @ s[3:6]).tolist()
    return x[0:3] + x[6:10] + v_body + x[10:13]


def state_from_odometry(msg: Odometry) -> np.ndarray:
    """Return the 13-state ``[p, v (world), q xyzw, w (body)]`` of an Odometry message."""
    p = msg.pose.pose.position
    o = msg.pose.pose.orientation
    lin = msg.twist.twist.linear
    ang = msg.twist.twist.angular
    q = np.array([o.x, o.y, o.z, o.w])
    v = rotation.quat_to_rot(q) @ np.array([lin.x, lin.y, lin.z])
    return np.array([p.x, p.y, p.z, v[0], v[1], v[2], q[0], q[1], q[2], q[3],
                     ang.x, ang.y, ang.z], dtype=np.float64)


# ----------------------------------------------------------------- disturbance

def accel(d: Sequence[float], t_ns: int, frame_id: str = topics.FRAME_WORLD) -> AccelStamped:
    """Return ``geometry_msgs/AccelStamped`` of a lumped disturbance ``d`` (6,).

    ``accel.linear`` = ``d[:3]`` (world, m/s^2), ``accel.angular`` = ``d[3:]``
    (Euler-angle accelerations, rad/s^2).
    """
    d = _check(d, 6, 'd')
    msg = AccelStamped()
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    a = msg.accel
    v = d.tolist()
    lin, ang = a.linear, a.angular
    lin.x, lin.y, lin.z = v[0], v[1], v[2]
    ang.x, ang.y, ang.z = v[3], v[4], v[5]
    return msg


def disturbance_from_accel(msg: AccelStamped) -> np.ndarray:
    """Return ``d`` (6,) of an AccelStamped message."""
    a = msg.accel
    return np.array([a.linear.x, a.linear.y, a.linear.z,
                     a.angular.x, a.angular.y, a.angular.z], dtype=np.float64)


# ------------------------------------------------------------------- motors

def joint_state(omega: Sequence[float], t_ns: int,
                frame_id: str = topics.FRAME_BODY) -> JointState:
    """Return ``sensor_msgs/JointState`` with ``velocity`` = rotor speeds (4,) rad/s."""
    w = _check(omega, 4, 'rotor speeds')
    msg = JointState()
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    msg.name = list(topics.MOTOR_NAMES)
    msg.velocity = w.tolist()
    return msg


def effectiveness_state(lam: Sequence[float], t_ns: int,
                        frame_id: str = topics.FRAME_BODY) -> JointState:
    """Return ``sensor_msgs/JointState`` with ``position`` = per-motor *thrust*
    effectiveness (4,) (1 = healthy, 0 = lost) and ``velocity`` = speed
    effectiveness ``sqrt(max(lambda, 0))``, motor1..motor4."""
    lam = _check(lam, 4, 'effectiveness')
    msg = JointState()
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    msg.name = list(topics.MOTOR_NAMES)
    vals = lam.tolist()
    msg.position = vals
    msg.velocity = [math.sqrt(max(v, 0.0)) for v in vals]   # IEEE sqrt: as np.sqrt
    return msg


def speeds_from_joint_state(msg: JointState) -> np.ndarray:
    """Return the rotor speeds (4,) rad/s of a JointState, ordered motor1..motor4.

    Raises
    ------
    ValueError
        If the message does not carry exactly the four motors.
    """
    vel = list(msg.velocity)
    names = list(msg.name)
    if len(vel) != 4:
        raise ValueError(f'JointState velocity: expected 4 values, got {len(vel)}')
    if names and names != list(topics.MOTOR_NAMES):
        if sorted(names) != sorted(topics.MOTOR_NAMES):
            raise ValueError(f'JointState names: expected motor1..motor4, got {names}')
        return np.array([vel[names.index(n)] for n in topics.MOTOR_NAMES], dtype=np.float64)
    return np.array(vel, dtype=np.float64)


# --------------------------------------------------------------- setpoints

def reference(p_ref: Sequence[float], yaw_ref: float, t_ns: int,
              frame_id: str = topics.FRAME_WORLD) -> PoseStamped:
    """Return ``geometry_msgs/PoseStamped``: position reference (m, world), yaw as a quaternion."""
    p = _check(p_ref, 3, 'p_ref')
    msg = PoseStamped()
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    pos = msg.pose.position
    pos.x, pos.y, pos.z = p.tolist()
    o = msg.pose.orientation
    q = np.asarray(rotation.euler_to_quat([0.0, 0.0, float(yaw_ref)]), dtype=np.float64)
    o.x, o.y, o.z, o.w = q.tolist()
    return msg


def reference_from_pose(msg: PoseStamped) -> Tuple[np.ndarray, float]:
    """Return ``(p_ref (3,), yaw_ref)`` of a PoseStamped (yaw in (-pi, pi])."""
    p = msg.pose.position
    o = msg.pose.orientation
    yaw = float(rotation.quat_yaw([o.x, o.y, o.z, o.w]))
    return np.array([p.x, p.y, p.z], dtype=np.float64), yaw


def quaternion(q: Sequence[float], t_ns: int,
               frame_id: str = topics.FRAME_WORLD) -> QuaternionStamped:
    """Return ``geometry_msgs/QuaternionStamped`` of ``q`` (4,) xyzw, body->world."""
    q = _check(q, 4, 'q_d')
    msg = QuaternionStamped()
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    o = msg.quaternion
    o.x, o.y, o.z, o.w = q.tolist()
    return msg


def quaternion_from_msg(msg: QuaternionStamped) -> np.ndarray:
    """Return ``q`` (4,) xyzw of a QuaternionStamped."""
    o = msg.quaternion
    return np.array([o.x, o.y, o.z, o.w], dtype=np.float64)


def vector3(v: Sequence[float], t_ns: int, frame_id: str) -> Vector3Stamped:
    """Return ``geometry_msgs/Vector3Stamped`` of ``v`` (3,) in ``frame_id``."""
    v = _check(v, 3, 'vector')
    msg = Vector3Stamped()
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    vec = msg.vector
    vec.x, vec.y, vec.z = v.tolist()
    return msg


def vector_from_msg(msg: Vector3Stamped) -> np.ndarray:
    """Return the (3,) vector of a Vector3Stamped."""
    return np.array([msg.vector.x, msg.vector.y, msg.vector.z], dtype=np.float64)


def thrust(f: float, t_ns: int) -> Vector3Stamped:
    """Return the thrust setpoint: Vector3Stamped in ``base_link`` with ``z`` = thrust, N."""
    return vector3([0.0, 0.0, float(f)], t_ns, topics.FRAME_BODY)


def thrust_from_msg(msg: Vector3Stamped) -> float:
    """Return the collective thrust (N) of a thrust setpoint message."""
    return float(msg.vector.z)


def wind(w: Sequence[float], t_ns: int) -> Vector3Stamped:
    """Return the wind velocity (3,) m/s, world frame, as Vector3Stamped in ``odom``."""
    return vector3(w, t_ns, topics.FRAME_WORLD)


# ----------------------------------------------------- serialized (CDR) builders
#
# The ``*_cdr`` builders return the serialized message (``bytes``, what
# ``rclpy.serialization.serialize_message`` gives for the message the
# builder of the same name builds), for ``Publisher.publish`` to send as
# it is: no Python message is built and none converted field by field in
# ``publish``. Each is a template of the message type serialized once with
# its constant fields (frame ids, joint names, array lengths), whose stamp
# and doubles are written in place at the offsets of the template.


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
    stamp : str or None
        Dotted path of the ``builtin_interfaces/Time`` field (None: none).

    The offsets are found by serializing the message with a distinct
    sentinel in each field, so they follow the serializer's own layout
    (alignment, string lengths).
    """

    def __init__(self, msg, fields: Sequence[str], stamp: Optional[str] = 'header.stamp') -> None:
        import struct
        from rclpy.serialization import serialize_message
        sentinels = [float.fromhex(f'0x1.{i + 1:02x}5a3c96e1d7bp+{700 + i}')
                     for i in range(len(fields))]
        for path, v in zip(fields, sentinels):
            _set_path(msg, path, v)
        sec, nsec = 0x5A3C96E1, 0x3A1D7B55
        if stamp is not None:
            t = _get_path(msg, stamp)
            t.sec, t.nanosec = sec, nsec
        data = bytes(serialize_message(msg))
        offsets = [_find_once(data, struct.pack('<d', v), path)
                   for path, v in zip(fields, sentinels)]
        self.stamp_offset = None
        if stamp is not None:
            self.stamp_offset = _find_once(data, struct.pack('<iI', sec, nsec), stamp)
        self.template = data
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
        if self.stamp_offset is not None:
            self._stamp.pack_into(buf, self.stamp_offset, *divmod(int(t_ns), 1_000_000_000))
        for i, j, off, st in self._runs:
            st.pack_into(buf, off, *values[i:j])
        return bytes(buf)


def _get_path(msg, path: str):
    for part in path.split('.'):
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


def _odometry_template(frame_id: str, child_frame_id: str) -> CdrTemplate:
    msg = Odometry()
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    fields = ([f'pose.pose.position.{a}' for a in _XYZ]
              + [f'pose.pose.orientation.{a}' for a in _XYZ + ('w',)]
              + [f'twist.twist.linear.{a}' for a in _XYZ]
              + [f'twist.twist.angular.{a}' for a in _XYZ])
    return CdrTemplate(msg, fields)


def odometry_cdr(state: Sequence[float], t_ns: int, frame_id: str = topics.FRAME_WORLD,
                 child_frame_id: str = topics.FRAME_BODY) -> bytes:
    """:func:`odometry`, serialized (see the section comment)."""
    s = np.asarray(state, dtype=np.float64).reshape(-1)
    tpl = _template(('odom', frame_id, child_frame_id),
                    lambda: _odometry_template(frame_id, child_frame_id))
    return tpl.encode(t_ns, _odometry_fields(s))


def _joint_template(frame_id: str, position: bool) -> CdrTemplate:
    msg = JointState()
    msg.header.frame_id = frame_id
    msg.name = list(topics.MOTOR_NAMES)
    msg.velocity = [0.0] * 4
    fields = [f'velocity[{i}]' for i in range(4)]
    if position:
        msg.position = [0.0] * 4
        fields = [f'position[{i}]' for i in range(4)] + fields
    return CdrTemplate(msg, fields)


def joint_state_cdr(omega: Sequence[float], t_ns: int,
                    frame_id: str = topics.FRAME_BODY) -> bytes:
    """:func:`joint_state`, serialized."""
    w = _check(omega, 4, 'rotor speeds')
    tpl = _template(('joint', frame_id), lambda: _joint_template(frame_id, False))
    return tpl.encode(t_ns, w.tolist())


def effectiveness_state_cdr(lam: Sequence[float], t_ns: int,
                            frame_id: str = topics.FRAME_BODY) -> bytes:
    """:func:`effectiveness_state`, serialized."""
    vals = _check(lam, 4, 'effectiveness').tolist()
    tpl = _template(('effectiveness', frame_id), lambda: _joint_template(frame_id, True))
    return tpl.encode(t_ns, vals + [math.sqrt(max(v, 0.0)) for v in vals])


def accel_cdr(d: Sequence[float], t_ns: int, frame_id: str = topics.FRAME_WORLD) -> bytes:
    """:func:`accel`, serialized."""
    v = _check(d, 6, 'd').tolist()

    def make():
        msg = AccelStamped()
        msg.header.frame_id = frame_id
        return CdrTemplate(msg, [f'accel.linear.{a}' for a in _XYZ]
                           + [f'accel.angular.{a}' for a in _XYZ])
    return _template(('accel', frame_id), make).encode(t_ns, v)


def vector3_cdr(v: Sequence[float], t_ns: int, frame_id: str) -> bytes:
    """:func:`vector3`, serialized."""
    vals = _check(v, 3, 'vector').tolist()

    def make():
        msg = Vector3Stamped()
        msg.header.frame_id = frame_id
        return CdrTemplate(msg, [f'vector.{a}' for a in _XYZ])
    return _template(('vector3', frame_id), make).encode(t_ns, vals)


def thrust_cdr(f: float, t_ns: int) -> bytes:
    """:func:`thrust`, serialized."""
    return vector3_cdr([0.0, 0.0, float(f)], t_ns, topics.FRAME_BODY)


def wind_cdr(w: Sequence[float], t_ns: int) -> bytes:
    """:func:`wind`, serialized."""
    return vector3_cdr(w, t_ns, topics.FRAME_WORLD)


def quaternion_cdr(q: Sequence[float], t_ns: int, frame_id: str = topics.FRAME_WORLD) -> bytes:
    """:func:`quaternion`, serialized."""
    vals = _check(q, 4, 'q_d').tolist()

    def make():
        msg = QuaternionStamped()
        msg.header.frame_id = frame_id
        return CdrTemplate(msg, [f'quaternion.{a}' for a in _XYZ + ('w',)])
    return _template(('quaternion', frame_id), make).encode(t_ns, vals)


def clock_cdr(t_ns: int) -> bytes:
    """:func:`clock`, serialized."""
    return _template(('clock',), lambda: CdrTemplate(Clock(), [], stamp='clock')).encode(
        t_ns, [])


# ------------------------------------------------------------ fast readers
#
# ``rclpy.serialization.deserialize_message`` of a nav_msgs/Odometry takes
# about ten times as long as building one (measured 250 us against 25 us:
# its two double[36] covariances): a node that subscribes to odometry takes
# it raw (serialized) and :func:`odometry_from_cdr` builds the message
# from the bytes.

_POSE_DOUBLES = struct.Struct('<43d')    # position 3, orientation 4, covariance 36
_TWIST_DOUBLES = struct.Struct('<42d')   # linear 3, angular 3, covariance 36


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
        from rclpy.serialization import deserialize_message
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


#: message type name -> name of the function here that reads its serialized bytes
#: (the graph nodes take these subscriptions raw: ``GraphNode.subscribe``)
FAST_READERS = {'nav_msgs/msg/Odometry': 'odometry_from_cdr'}


# ------------------------------------------------------------------ JSON

def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f'not JSON serializable: {type(obj).__name__}')


def json_string(obj) -> String:
    """Return ``std_msgs/String`` holding ``obj`` as compact JSON (numpy values allowed)."""
    return String(data=json.dumps(obj, default=_json_default, separators=(',', ':'),
                                  allow_nan=False))


def json_from_string(msg: String):
    """Return the parsed JSON of a String message (``ValueError`` if malformed)."""
    return json.loads(msg.data)


def all_finite(*arrays: Optional[np.ndarray]) -> bool:
    """Return True when every given array (None ignored) holds only finite values."""
    return all(a is None or bool(np.all(np.isfinite(a))) for a in arrays)
