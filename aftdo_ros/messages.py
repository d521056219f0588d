"""numpy <-> ROS message conversions for every topic of :mod:`aftdo_ros.topics`.

All arrays are float64. Times: the core uses seconds (float), messages carry
``builtin_interfaces/Time`` (integer nanoseconds). A tick stamp is
``round(t * 1e9)`` ns; the inverse used by the nodes is :func:`tick_time`, which
recovers the control-tick time exactly as the offline simulator computes it.

Frames: pose and linear quantities of world-frame vectors use ``odom`` (ENU);
``nav_msgs/Odometry`` twist is in ``base_link`` (FLU): ``twist.linear`` is
the body-frame velocity ``R^T v`` and ``twist.angular`` the body rate ``w``.
Every field is copied bit for bit except the world velocity: its round trip
``R (R^T v)`` (``core.rotation.to_body_xyz`` / ``to_world_xyz``) differs from
``v`` by a few ulp (1e-15 relative). The offline loops apply the same round
trip on the same wires (``core.stages.odometry_wire``), so a lockstep graph
and ``aftdo sim`` compute on the same bits.
"""
import json
import math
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

#: noise groups of a run's ``noise`` description and the covariance blocks they fill
_COV_GROUPS = (('position', 'attitude'), ('velocity', 'body_rate'))


def odometry_covariance(noise: Optional[dict]) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    """Return the pose and twist covariances of a measured odometry (36 each, row-major).

    Diagonal, from the run's sensor-noise description (``Scenario.describe_noise()``:
    ``{'scale': K, 'sigma': {'position': m, 'velocity': m/s, 'attitude': rad,
    'body_rate': rad/s}}``, 1 sigma, scaled by K). Pose (frame ``odom``): x y z in
    m^2, then rotations about x y z in rad^2. Twist (frame ``base_link``): linear
    in (m/s)^2, angular in (rad/s)^2. The noise is isotropic per group (the same
    sigma on each axis; attitude a body-frame rotation, velocity in the world
    frame), so the blocks are the same in either frame. None or a disabled
    description: all zeros (no noise: exact).
    """
    cov = ([0.0] * 36, [0.0] * 36)
    if not noise or not noise.get('enabled', True):
        return tuple(cov[0]), tuple(cov[1])
    scale = float(noise.get('scale', 1.0))
    sigma = noise.get('sigma', noise)
    for block, (lin, ang) in zip(cov, _COV_GROUPS):
        for i in range(3):
            block[7 * i] = (scale * float(sigma.get(lin, 0.0))) ** 2
            block[7 * (i + 3)] = (scale * float(sigma.get(ang, 0.0))) ** 2
    return tuple(cov[0]), tuple(cov[1])


def odometry(state: Sequence[float], t_ns: int,
             frame_id: str = topics.FRAME_WORLD,
             child_frame_id: str = topics.FRAME_BODY,
             covariance: Optional[Tuple[Sequence[float], Sequence[float]]] = None) -> Odometry:
    """Return ``nav_msgs/Odometry`` of a 13-state (``x[:13]`` or ``y``).

    Parameters
    ----------
    state : array_like, shape (>=13,)
        ``[p (3) world m, v (3) world m/s, q (4) body->world xyzw, w (3) body rad/s, ...]``;
        entries past 13 are ignored.
    t_ns : int
        Stamp, ns.
    covariance : (pose, twist), optional
        36 values each (:func:`odometry_covariance`); default zeros (the true
        state of ``sim/odom`` is exact).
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
    if covariance is not None:
        msg.pose.covariance = [float(c) for c in covariance[0]]
        msg.twist.covariance = [float(c) for c in covariance[1]]
    return msg


def _odometry_fields(s: np.ndarray) -> list:
    """The 13 doubles of an Odometry in message order: position, orientation, body
    velocity ``R^T v``, body rate (Python floats, computed once for both builders)."""
    if s.shape[0] < 13:
        raise ValueError(f'state: expected at least 13 values, got {s.shape[0]}')
    x = s[:13].tolist()
    v_body = list(rotation.to_body_xyz_py(*x[6:10], *x[3:6]))
    return x[0:3] + x[6:10] + v_body + x[10:13]


def state_from_odometry(msg: Odometry) -> np.ndarray:
    """Return the 13-state ``[p, v (world), q xyzw, w (body)]`` of an Odometry message."""
    p = msg.pose.pose.position
    o = msg.pose.pose.orientation
    lin = msg.twist.twist.linear
    ang = msg.twist.twist.angular
    v = rotation.to_world_xyz_py(o.x, o.y, o.z, o.w, lin.x, lin.y, lin.z)
    return np.array([p.x, p.y, p.z, v[0], v[1], v[2], o.x, o.y, o.z, o.w,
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
