"""Live frames of a graph node: ``/tf``, ``/tf_static``, ``robot_description``, ``joint_states``.

:class:`VehicleFrames` (sim_node) publishes the vehicle model once (the URDF
of :mod:`aftdo_ros.vehicle_model` on ``robot_description`` and its fixed
joints on ``/tf_static``, both transient local), per tick ``odom ->
base_link`` from the true state on ``/tf`` and, on position ticks, the four
rotor joints (``arm_i -> rotor_i`` in the same ``/tf`` message, angle
integrated from ``sim/rotor_speed`` every tick) and ``joint_states``.
:class:`MeasuredFrame` (fault_injector_node) publishes ``odom ->
base_link_measured`` from each ``sensors/odom``. Frames
carry the node's namespace as a prefix (``uav2/odom``). Where ``tf2_msgs``
cannot be imported (a pip-wheel venv without ``scripts/build_tf2_msgs.sh``)
the ``/tf`` topics are not created, the node logs it once, and the recorder
derives ``/tf`` from the odometry for the bag (:mod:`aftdo_ros.recording.tf`).
"""
from typing import Dict, Optional, Sequence, Tuple

from geometry_msgs.msg import TransformStamped
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from aftdo_ros import messages as m
from aftdo_ros import serialized as sz
from aftdo_ros import topics as tp
from aftdo_ros import vehicle_model as vm
from aftdo_ros.core.plant.rotors import rotor_positions

try:    # an optional interface: without tf2_msgs the node publishes no /tf
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None


def tf_available() -> bool:
    """True when the ``tf2_msgs`` Python interface can be imported."""
    return TFMessage is not None


def frame_prefix(namespace: str) -> str:
    """Return the frame prefix of a namespace: ``'/'`` -> ``''``, ``'/uav2'`` -> ``'uav2/'``."""
    ns = str(namespace).strip('/')
    return ns + '/' if ns else ''


def transform(parent: str, child: str, t_ns: int, xyz, quat):
    """Return a ``geometry_msgs/TransformStamped`` (translation m, rotation ``[x, y, z, w]``)."""
    tr = TransformStamped()
    tr.header.stamp = m.to_time(t_ns)
    tr.header.frame_id = parent
    tr.child_frame_id = child
    v = tr.transform.translation
    v.x, v.y, v.z = float(xyz[0]), float(xyz[1]), float(xyz[2])
    q = tr.transform.rotation
    q.x, q.y, q.z, q.w = float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])
    return tr


_TF_TEMPLATES: Dict[tuple, sz.CdrTemplate] = {}


def tf_cdr(frames: Sequence[Tuple[str, str]], t_ns: int, values: Sequence[float]) -> bytes:
    """Return the serialized ``tf2_msgs/TFMessage`` of the transforms ``frames``.

    ``frames``: ``[(parent, child), ...]``; ``values``: per transform its
    translation ``x, y, z`` (m) and rotation ``x, y, z, w``, 7 doubles each;
    every transform stamped ``t_ns``. The bytes of ``serialize_message`` of
    the TFMessage of :func:`transform` (every field bit for bit,
    test_graph_speed.py), written into a template per ``frames``
    (:class:`aftdo_ros.serialized.CdrTemplate`).
    """
    key = tuple(frames)
    tpl = _TF_TEMPLATES.get(key)
    if tpl is None:
        n = len(key)
        msg = TFMessage(transforms=[transform(p, c, 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
                                    for p, c in key])
        fields = [f'transforms[{i}].transform.{part}.{a}' for i in range(n)
                  for part, axes in (('translation', 'xyz'), ('rotation', 'xyzw'))
                  for a in axes]
        tpl = _TF_TEMPLATES[key] = sz.CdrTemplate(
            msg, fields, stamp=tuple(f'transforms[{i}].header.stamp' for i in range(n)))
    return tpl.encode(t_ns, values)


class MeasuredFrame:
    """``odom -> base_link_measured`` on ``/tf`` from the measured state (one node's part)."""

    def __init__(self, node) -> None:
        self.node = node
        self.prefix = frame_prefix(node.get_namespace())
        self.enabled = tf_available()
        if self.enabled:
            node.publisher(tp.TF)
        else:
            node.get_logger().warning('tf2_msgs cannot be imported: no live /tf (the recorder '
                                      'derives it for the bag); scripts/build_tf2_msgs.sh '
                                      'builds it')

    def publish(self, y: np.ndarray, t_ns: int) -> None:
        """Publish the measured pose ``y[0:3]`` (m, odom), ``y[6:10]`` (xyzw) stamped ``t_ns``."""
        if not self.enabled:
            return
        frames = ((self.prefix + tp.FRAME_WORLD, self.prefix + tp.FRAME_BODY_MEASURED),)
        vals = [float(v) for v in y[0:3]] + [float(v) for v in y[6:10]]
        self.node.publish(tp.TF, tf_cdr(frames, t_ns, vals), t_ns)


class VehicleFrames:
    """The vehicle model and its true pose on the graph (sim_node's part)."""

    def __init__(self, node, params, tc: float) -> None:
        self.node = node
        self.tc = float(tc)
        self.prefix = frame_prefix(node.get_namespace())
        self.rotors = rotor_positions(params)
        self.spin = np.asarray(params.spin_array, dtype=float)
        self.theta = np.zeros(4)
        self.urdf = vm.quadrotor_urdf(self.rotors, params.mass, params.inertia_array,
                                      prefix=self.prefix)
        self.joints = vm.rotor_offsets(self.rotors, self.prefix)
        self.enabled = tf_available()
        node.publisher(tp.ROBOT_DESCRIPTION)
        node.publisher(tp.JOINT_STATES)
        if self.enabled:
            node.publisher(tp.TF)
            node.publisher(tp.TF_STATIC)
        else:
            node.get_logger().warning('tf2_msgs cannot be imported: no live /tf, /tf_static '
                                      '(the recorder derives /tf for the bag); '
                                      'scripts/build_tf2_msgs.sh builds it')
        self._static_sent = False

    def publish_model(self, t_ns: int) -> None:
        """Publish ``robot_description`` and ``/tf_static`` (once, transient local)."""
        self.node.publish(tp.ROBOT_DESCRIPTION, String(data=self.urdf))
        if self.enabled and not self._static_sent:
            trs = [transform(p, c, t_ns, xyz, q)
                   for p, c, xyz, q in vm.static_transforms(self.rotors, self.prefix)]
            self.node.publish(tp.TF_STATIC, TFMessage(transforms=trs))
        self._static_sent = True

    def publish_tick(self, x: np.ndarray, t_ns: int, joints: bool = True,
                     dt: Optional[float] = None) -> None:
        """Publish tick ``t_ns``'s true pose (and rotor joints); advance the rotor angles.

        Parameters
        ----------
        x : (17,) array
            Plant state: ``x[0:3]`` position m (odom), ``x[6:10]`` attitude
            body -> odom (xyzw), ``x[13:17]`` rotor speeds rad/s.
        t_ns : int
            Stamp of the tick, ns.
        joints : bool
            Also publish the rotor joints (``joint_states`` and ``arm_i ->
            rotor_i`` in the same ``/tf`` message): on position ticks, 50 Hz,
            enough for a viewer and a fifth of the messages to record.
        dt : float, optional
            Time since the previous tick, s (default one control period).
        """
        omega = np.asarray(x[13:17], dtype=float)
        if joints:
            js = JointState()
            js.header.stamp = m.to_time(t_ns)
            js.name = list(vm.ROTOR_JOINTS)
            js.position = [float(a) for a in self.theta]
            js.velocity = [float(s * w) for s, w in zip(self.spin, omega)]
            self.node.publish(tp.JOINT_STATES, js, t_ns)
        if self.enabled:
            p = self.prefix
            frames = [(p + tp.FRAME_WORLD, p + tp.FRAME_BODY)]
            vals = [float(v) for v in x[0:3]] + [float(v) for v in x[6:10]]
            if joints:
                for (parent, child, xyz, yaw0), a in zip(self.joints, self.theta):
                    frames.append((parent, child))
                    vals += [float(v) for v in xyz]
                    vals += [float(v) for v in vm.yaw_quaternion(yaw0 + a)]
            self.node.publish(tp.TF, tf_cdr(frames, t_ns, vals), t_ns)
        self.theta = vm.advance_rotor_angles(self.theta, omega, self.spin,
                                             self.tc if dt is None else dt)
