"""The message builders of :mod:`aftdo_ros.messages` as they were before they were made
faster: the baseline of ``aftdo bench graph --profile --ablate``.

Field by field, each float converted on its own, each stamp a new
``builtin_interfaces/Time``. Same messages, bit for bit (test_messages.py);
:func:`install` puts them in place of the current builders (and the
``thrust``/``wind`` wrappers then use them too).
"""
from typing import Sequence

import numpy as np

from aftdo_ros import messages, serialized, topics
from aftdo_ros.core import rotation
from aftdo_ros.messages import _check
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, PoseStamped, QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

#: the builders replaced by :func:`install`
BUILDERS = ('to_time', 'clock', 'odometry', 'accel', 'joint_state', 'effectiveness_state',
            'reference', 'quaternion', 'vector3')


def to_time(t_ns: int) -> Time:
    """Return a ``builtin_interfaces/Time`` for ``t_ns`` nanoseconds (>= 0)."""
    t_ns = int(t_ns)
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def clock(t_ns: int) -> Clock:
    """Return a ``rosgraph_msgs/Clock`` at ``t_ns``."""
    return Clock(clock=to_time(t_ns))


def odometry(state: Sequence[float], t_ns: int,
             frame_id: str = topics.FRAME_WORLD,
             child_frame_id: str = topics.FRAME_BODY, covariance=None) -> Odometry:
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
    msg.header.stamp = to_time(t_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    pos = msg.pose.pose.position
    pos.x, pos.y, pos.z = float(s[0]), float(s[1]), float(s[2])
    ori = msg.pose.pose.orientation
    ori.x, ori.y, ori.z, ori.w = float(s[6]), float(s[7]), float(s[8]), float(s[9])
    v_body = rotation.quat_to_rot(s[6:10]).T @ s[3:6]
    lin = msg.twist.twist.linear
    lin.x, lin.y, lin.z = float(v_body[0]), float(v_body[1]), float(v_body[2])
    ang = msg.twist.twist.angular
    ang.x, ang.y, ang.z = float(s[10]), float(s[11]), float(s[12])
    if covariance is not None:
        msg.pose.covariance = [float(c) for c in covariance[0]]
        msg.twist.covariance = [float(c) for c in covariance[1]]
    return msg


def accel(d: Sequence[float], t_ns: int, frame_id: str = topics.FRAME_WORLD) -> AccelStamped:
    """Return ``geometry_msgs/AccelStamped`` of a lumped disturbance ``d`` (6,).

    ``accel.linear`` = ``d[:3]`` (world, m/s^2), ``accel.angular`` = ``d[3:]``
    (Euler-angle accelerations, rad/s^2).
    """
    d = _check(d, 6, 'd')
    msg = AccelStamped()
    msg.header.stamp = to_time(t_ns)
    msg.header.frame_id = frame_id
    a = msg.accel
    a.linear.x, a.linear.y, a.linear.z = float(d[0]), float(d[1]), float(d[2])
    a.angular.x, a.angular.y, a.angular.z = float(d[3]), float(d[4]), float(d[5])
    return msg


def joint_state(omega: Sequence[float], t_ns: int,
                frame_id: str = topics.FRAME_BODY) -> JointState:
    """Return ``sensor_msgs/JointState`` with ``velocity`` = rotor speeds (4,) rad/s."""
    w = _check(omega, 4, 'rotor speeds')
    msg = JointState()
    msg.header.stamp = to_time(t_ns)
    msg.header.frame_id = frame_id
    msg.name = list(topics.MOTOR_NAMES)
    msg.velocity = [float(v) for v in w]
    return msg


def effectiveness_state(lam: Sequence[float], t_ns: int,
                        frame_id: str = topics.FRAME_BODY) -> JointState:
    """Return ``sensor_msgs/JointState`` with ``position`` = per-motor *thrust*
    effectiveness (4,) (1 = healthy, 0 = lost) and ``velocity`` = speed
    effectiveness ``sqrt(max(lambda, 0))``, motor1..motor4."""
    lam = _check(lam, 4, 'effectiveness')
    msg = JointState()
    msg.header.stamp = to_time(t_ns)
    msg.header.frame_id = frame_id
    msg.name = list(topics.MOTOR_NAMES)
    msg.position = [float(v) for v in lam]
    msg.velocity = [float(np.sqrt(max(v, 0.0))) for v in lam]
    return msg


def reference(p_ref: Sequence[float], yaw_ref: float, t_ns: int,
              frame_id: str = topics.FRAME_WORLD) -> PoseStamped:
    """Return ``geometry_msgs/PoseStamped``: position reference (m, world), yaw as a quaternion."""
    p = _check(p_ref, 3, 'p_ref')
    msg = PoseStamped()
    msg.header.stamp = to_time(t_ns)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in p)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in rotation.euler_to_quat([0.0, 0.0, float(yaw_ref)]))
    return msg


def quaternion(q: Sequence[float], t_ns: int,
               frame_id: str = topics.FRAME_WORLD) -> QuaternionStamped:
    """Return ``geometry_msgs/QuaternionStamped`` of ``q`` (4,) xyzw, body->world."""
    q = _check(q, 4, 'q_d')
    msg = QuaternionStamped()
    msg.header.stamp = to_time(t_ns)
    msg.header.frame_id = frame_id
    o = msg.quaternion
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return msg


def vector3(v: Sequence[float], t_ns: int, frame_id: str) -> Vector3Stamped:
    """Return ``geometry_msgs/Vector3Stamped`` of ``v`` (3,) in ``frame_id``."""
    v = _check(v, 3, 'vector')
    msg = Vector3Stamped()
    msg.header.stamp = to_time(t_ns)
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = (float(a) for a in v)
    return msg


#: serialized builder -> the message builder it stands for (same bytes once published)
SERIALIZED = {'odometry_cdr': 'odometry', 'odometry_estimate_cdr': 'odometry',
              'joint_state_cdr': 'joint_state',
              'effectiveness_state_cdr': 'effectiveness_state', 'accel_cdr': 'accel',
              'vector3_cdr': 'vector3', 'thrust_cdr': 'thrust', 'wind_cdr': 'wind',
              'quaternion_cdr': 'quaternion', 'clock_cdr': 'clock'}


def install(which: str = 'messages') -> None:
    """Put a baseline in place in :mod:`aftdo_ros.messages` and :mod:`aftdo_ros.serialized`.

    ``'cdr'``: the serialized builders (``odometry_cdr`` ...) build the
    message object instead (``publish`` converts it); ``'messages'``: that,
    and the message builders are the field-by-field ones of this module.
    """
    current = {name: getattr(messages, name) for name in BUILDERS + ('thrust', 'wind')}
    if which == 'messages':
        for name in BUILDERS:
            setattr(messages, name, globals()[name])
        current.update({name: globals()[name] for name in BUILDERS})
    for ser, name in SERIALIZED.items():
        # thrust/wind look vector3 up in the module at call time: the baseline one
        setattr(serialized, ser, current[name])
